# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The method table: every predictive-control method the package runs, described in one place.

Each :class:`Method` names what the rest of the package needs to know about a method: whether it
is model-based or DeePC, how its predictor is built from the
identification data (a :class:`~deepc_ros.control.model.DataModel`), its lifted form (the paper's
problem with g a decision variable; None where the condensed form is the method's natural form,
as for ARX), its constant-column ("affine") variant and the OSQP settings of its QP forms.
Configuration validation (:mod:`deepc_ros.control.settings`), the data model, the QP dispatch, the
studies,
the command line (``deepc-ros methods``) and ``scripts/run_demo.sh`` all read this table.

The built-in methods are the paper's four: ARX-MPC (eq. arxBook, eq. refmpc), OP DeePC (Method 1),
BL DeePC (eq. bilevel) and IV DeePC (eq. iv2b), then the rest of the family (:data:`FAMILY`):
regularized DeePC (eq. deepc with lambda ||g||^2), SPC and gamma-DDPC, whose parameters are
ControllerConfig fields named in :attr:`Method.params`. A new method is one :func:`register`
call::

    register(Method("mine", DEEPC, predictor="mypkg.mine:predictor", equation="..."))

How a method looks in tables and figures (its label, colour and the paper's KPIs) is the
studies' concern: :mod:`deepc_ros.studies.presentation`.

Builders are given either as callables or as ``"module:attribute"`` strings that are imported on
first use. A string is an import all the same (the structure test counts it as one): the modules
it names import the base settings (:mod:`deepc_ros.config`), never
:mod:`deepc_ros.control.settings`, which checks method names against this table; so the table
sits below the settings and above the builders, with no import circle.

OSQP settings of the QP forms (the rule):

* The condensed QP (``qp.CondensedQP``, also the offset and robust variants) uses
  ``ControllerConfig.osqp`` as given.
* A lifted form starts from ``ControllerConfig.osqp`` and puts its own tuned values
  (:attr:`LiftedForm.osqp`) in place of the fields left at their
  :class:`~deepc_ros.config.OsqpConfig` defaults; a field set to another value in the config applies
  to the lifted form too. So the default configuration solves the lifted forms with their tuned
  settings, and e.g. ``osqp.max_iter: 50000`` reaches every QP.
* Fields a lifted form cannot take from the config (:attr:`LiftedForm.fixed`, e.g. the lifted BL's
  ``sigma`` and ``eps_dual_inf``) are rejected with the reason: a config with
  ``formulation: lifted`` that sets one of them fails to build (:class:`ConfigError`).
"""
from __future__ import annotations

import dataclasses
import importlib
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable, Dict, Mapping, Optional, Tuple, Union

from deepc_ros.errors import ConfigError

if TYPE_CHECKING:
    import numpy as np

    from deepc_ros.config import OsqpConfig
    from deepc_ros.control.model import DataModel
    from deepc_ros.control.predictor import LinearPredictor

__all__ = [
    "MODEL", "DEEPC", "Builder", "resolve", "LiftedForm", "Method", "register", "unregister",
    "get", "check", "names", "deepc_names", "default_schedule",
    "method_params", "check_lifted_osqp", "BUILTIN", "FAMILY",
]

MODEL = "model"
"""Kind of a model-based method (an identified model inside an MPC: ARX-MPC)."""
DEEPC = "deepc"
"""Kind of a DeePC method (the Hankel data itself predicts)."""
KINDS: Tuple[str, ...] = (MODEL, DEEPC)

Builder = Union[str, Callable[..., Any]]
"""A callable, or a ``"module:attribute"`` string naming one (imported on first use)."""

_resolved: Dict[str, Callable[..., Any]] = {}


def resolve(builder: Builder) -> Callable[..., Any]:
    """The callable a builder names.

    Parameters
    ----------
    builder : str or callable
        A callable (returned as is) or ``"module:attribute"``.

    Returns
    -------
    callable
        The builder, imported on first use and cached.

    Raises
    ------
    ConfigError
        If the string is not of the form ``module:attribute`` or names nothing importable.
    """
    if callable(builder):
        return builder
    if not isinstance(builder, str) or builder.count(":") != 1:
        raise ConfigError(f"builder {builder!r}: expected a callable or a "
                          "'module:attribute' string")
    if builder not in _resolved:
        module, attr = builder.split(":")
        try:
            obj = getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError) as exc:
            raise ConfigError(f"builder {builder!r} cannot be imported: {exc}") from None
        if not callable(obj):
            raise ConfigError(f"builder {builder!r} names a {type(obj).__name__}, not a callable")
        _resolved[builder] = obj
    return _resolved[builder]


@dataclass(frozen=True)
class LiftedForm:
    """A method's lifted QP (the paper's problem with g a decision variable) and its OSQP settings.

    Attributes
    ----------
    builder : Builder
        ``(model, lower, upper, settings, polish_eps=...) -> QP`` (e.g. ``lifted.LiftedOP``).
    equation : str
        The paper's problem this form solves (``"eq. ivorig"``, ``"Method 1"``, ...).
    osqp : mapping of str to Any
        The form's tuned values of :class:`~deepc_ros.config.OsqpConfig` fields; each replaces the
        config's value where that is left at its default (see the module docstring).
    fixed : mapping of str to str
        OsqpConfig fields the form must keep at its own value: field name -> why (a config that
        changes one is rejected with this reason).
    polish_eps : float or None
        Tolerance of the verified polishing fast path (lifted.py), or None: the tight ADMM solve
        only.
    cost : float
        Rough run time per step relative to the others (the Monte-Carlo study runs the long ones
        first).
    """

    builder: Builder
    equation: str
    osqp: Mapping[str, Any] = field(default_factory=dict)
    fixed: Mapping[str, str] = field(default_factory=dict)
    polish_eps: Optional[float] = None
    cost: float = 1.0


@dataclass(frozen=True)
class Method:
    """One predictive-control method: what every part of the package needs to know about it.

    Attributes
    ----------
    name : str
        Short name used in configs, parameters, bags and on the command line (``"iv"``).
    kind : str
        :data:`MODEL` (an identified model inside an MPC) or :data:`DEEPC`.
    predictor : Builder
        ``DataModel -> LinearPredictor``: the condensed predictor y = F p + G u.
    equation : str
        The paper's equations (or section) of the method as its condensed form runs it
        (``"eq. iv2b"``).
    lifted : LiftedForm or None
        The lifted form, or None where the condensed form is the method's natural form (ARX).
    affine : Builder or None
        ``DataModel -> (LinearPredictor, constant)``: the constant-column variant (offset.py), or
        None.
    params : tuple of str
        The :class:`~deepc_ros.control.settings.ControllerConfig` fields that are this method's own
        parameters: a change of one at run time rebuilds this method's QP only
        (``ClosedLoopController.set_method_params``).
    scheduled : bool
        In the default per-day schedule of the demo and the zones (:func:`default_schedule`).

    Raises
    ------
    ConfigError
        If ``name`` is not a lower-case identifier or ``kind`` is not :data:`MODEL` / :data:`DEEPC`.
    """

    name: str
    kind: str
    predictor: Builder
    equation: str
    lifted: Optional[LiftedForm] = None
    affine: Optional[Builder] = None
    params: Tuple[str, ...] = ()
    scheduled: bool = True

    def __post_init__(self) -> None:
        if (not isinstance(self.name, str) or not self.name.isidentifier()
                or self.name != self.name.lower()):
            raise ConfigError(f"method name {self.name!r}: expected a lower-case "
                              "identifier, e.g. 'arx'")
        if self.kind not in KINDS:
            raise ConfigError(f"method {self.name!r}: kind {self.kind!r}, expected one of "
                              f"{', '.join(KINDS)}")

    @property
    def is_deepc(self) -> bool:
        """True for a DeePC method."""
        return self.kind == DEEPC

    def build_predictor(self, model: "DataModel") -> "LinearPredictor":
        """The method's condensed predictor.

        Parameters
        ----------
        model : DataModel
            The identification data and what is derived from it.

        Returns
        -------
        LinearPredictor
            y = F p + G u of this method.
        """
        return resolve(self.predictor)(model)

    def build_affine(self, model: "DataModel") -> Tuple["LinearPredictor", "np.ndarray"]:
        """The constant-column predictor and its constant c (y = F p + G u + c).

        Parameters
        ----------
        model : DataModel
            The identification data.

        Returns
        -------
        (LinearPredictor, numpy.ndarray)
            The predictor without the constant, and the constant (length tf).

        Raises
        ------
        ConfigError
            If the method has no constant-column variant.
        """
        if self.affine is None:
            raise ConfigError(f"method {self.name!r} has no constant-column variant: affine "
                              "must be false")
        return resolve(self.affine)(model)

    def lifted_settings(self, osqp: "OsqpConfig") -> "OsqpConfig":
        """The OSQP settings of the lifted form under a config's ``osqp`` (the module's rule).

        Parameters
        ----------
        osqp : OsqpConfig
            ``ControllerConfig.osqp``.

        Returns
        -------
        OsqpConfig
            The config's settings with the form's tuned values where the config keeps the default.

        Raises
        ------
        ConfigError
            If the method has no lifted form, or the config changes a field the form fixes.
        """
        form = self.lifted
        if form is None:
            raise ConfigError(f"method {self.name!r} has no lifted form (its condensed form is "
                              "its natural form): expected one of "
                              f"{', '.join(n for n in names() if get(n).lifted)}")
        default = type(osqp)()
        changed = {f.name for f in dataclasses.fields(osqp)
                   if getattr(osqp, f.name) != getattr(default, f.name)}
        for key in sorted(changed & set(form.fixed)):
            raise ConfigError(
                f"osqp.{key}={getattr(osqp, key)!r} cannot apply to the lifted {self.name!r} "
                f"({form.equation}): {form.fixed[key]}; expected osqp.{key} left at its default "
                f"{getattr(default, key)!r} (the lifted form uses "
                f"{form.osqp.get(key, getattr(default, key))!r})")
        return dataclasses.replace(osqp, **{k: v for k, v in form.osqp.items() if k not in changed})

    def build_lifted(self, model: "DataModel", lower: "np.ndarray", upper: "np.ndarray",
                     settings: Optional["OsqpConfig"] = None, polish: bool = True) -> Any:
        """The lifted QP of the method.

        Parameters
        ----------
        model : DataModel
            The identification data.
        lower, upper : numpy.ndarray
            Normalised input bounds over the horizon.
        settings : OsqpConfig, optional
            OSQP settings as they are; default :meth:`lifted_settings` of ``model.cfg.osqp``.
        polish : bool
            Take the verified polishing fast path where the form has one.

        Returns
        -------
        QP
            The lifted QP (``solve``, ``set_bounds``).

        Raises
        ------
        ConfigError
            If the method has no lifted form or the config's OSQP settings do not fit it.
        """
        resolved = self.lifted_settings(model.cfg.osqp) if settings is None else settings
        form = self.lifted
        assert form is not None  # lifted_settings raised otherwise
        return resolve(form.builder)(model, lower, upper, resolved,
                                     polish_eps=form.polish_eps if polish else None)


_REGISTRY: Dict[str, Method] = {}


def register(method: Method, replace: bool = False) -> Method:
    """Add a method to the table.

    Parameters
    ----------
    method : Method
        The method.
    replace : bool
        Replace a registered method of the same name instead of refusing it.

    Returns
    -------
    Method
        The method, as registered.

    Raises
    ------
    ConfigError
        If the name is taken (and ``replace`` is false), or ``method`` is not a Method.
    """
    if not isinstance(method, Method):
        raise ConfigError(f"register({method!r}): expected a deepc_ros.control.methods.Method")
    if method.name in _REGISTRY and not replace:
        raise ConfigError(f"method {method.name!r} is already registered: pass replace=True "
                          "to replace it")
    _REGISTRY[method.name] = method
    return method


def unregister(name: str) -> Method:
    """Remove a method from the table (for tests and plug-ins).

    Parameters
    ----------
    name : str
        The method's name.

    Returns
    -------
    Method
        The removed method.

    Raises
    ------
    ConfigError
        If no method of that name is registered.
    """
    get(name)
    return _REGISTRY.pop(name)


def get(name: str) -> Method:
    """The registered method of a name.

    Parameters
    ----------
    name : str
        The method's name.

    Returns
    -------
    Method
        Its table entry.

    Raises
    ------
    ConfigError
        If no method of that name is registered; the message lists the registered ones.
    """
    try:
        return _REGISTRY[name]
    except (KeyError, TypeError):
        raise ConfigError(f"unknown method {name!r}: expected one of "
                          f"{', '.join(_REGISTRY)}") from None


def check(name: str) -> str:
    """``name`` if it is a registered method, else ConfigError naming it and the registered ones.

    Parameters
    ----------
    name : str
        A method name, e.g. from a config or the command line.

    Returns
    -------
    str
        ``name``.

    Raises
    ------
    ConfigError
        If no method of that name is registered; the message lists the registered ones.
    """
    return get(name).name


def names() -> Tuple[str, ...]:
    """The registered methods' names, in registration order (the built-ins first).

    Returns
    -------
    tuple of str
        E.g. ``("arx", "op", "bl", "iv")``.
    """
    return tuple(_REGISTRY)


def deepc_names(among: Optional[Tuple[str, ...]] = None) -> Tuple[str, ...]:
    """The DeePC methods among ``among`` (default: all registered), in that order.

    Parameters
    ----------
    among : tuple of str or None
        Method names; None: every registered method.

    Returns
    -------
    tuple of str
        Those of kind :data:`DEEPC`.

    Raises
    ------
    ConfigError
        If a name of ``among`` is not a registered method.
    """
    return tuple(n for n in (names() if among is None else among) if get(n).is_deepc)


def default_schedule() -> Tuple[str, ...]:
    """The default per-day method schedule of the demo and the zones.

    Every registered method with ``scheduled`` (the paper's four and plug-ins; the family
    methods beyond the paper are run by name).

    Returns
    -------
    tuple of str
        Those of :func:`names` that are scheduled.
    """
    return tuple(n for n, m in _REGISTRY.items() if m.scheduled)


def method_params() -> Tuple[str, ...]:
    """Every ControllerConfig field that is some registered method's own parameter.

    Returns
    -------
    tuple of str
        The union of :attr:`Method.params`, in registration order.
    """
    return tuple(dict.fromkeys(p for m in _REGISTRY.values() for p in m.params))


def check_lifted_osqp(osqp: "OsqpConfig") -> None:
    """Reject OSQP settings that a registered method's lifted form cannot take (the module's rule).

    Parameters
    ----------
    osqp : OsqpConfig
        ``ControllerConfig.osqp`` of a config with ``formulation: lifted`` (the controller may
        switch to any method at run time, so every lifted form is checked).

    Raises
    ------
    ConfigError
        Naming the field, the method and the reason.
    """
    for m in _REGISTRY.values():
        if m.lifted is not None:
            m.lifted_settings(osqp)


# -- the built-in methods: the paper's four
# ----------------------------------------------------------

# Settings of the lifted forms, measured (lifted.py): without scaling eq. ivorig (H-hat H-hat',
# squared conditioning) and eq. bilevel stall at the iteration limit; OP and BL need tighter
# tolerances than the condensed 1e-6 to match it; IV stalls at 1e-7.
_LIFTED_BASE: Dict[str, Any] = {"eps_abs": 1e-7, "eps_rel": 1e-7, "max_iter": 20000,
                                "polish": False, "adaptive_rho": True, "scaling": 10}
_BL_FIXED = {
    "sigma": "the bi-level form (cost 1e-10 on most variables) stalls at some steps unless "
             "OSQP's proximal term sigma is 1e-3 (a proximal term: the optimum is unchanged)",
    "eps_dual_inf": "its near-zero curvature trips OSQP's dual-infeasibility test unless "
                    "eps_dual_inf is ~0 (1e-14)",
}

register(Method(
    "arx", MODEL, predictor="deepc_ros.control.builders:build_arx",
    equation="eq. arxBook, eq. refmpc",
    lifted=None, affine="deepc_ros.control.offset:affine_arx"))
register(Method(
    "op", DEEPC, predictor="deepc_ros.control.builders:build_op",
    equation="Method 1 (projection), condensed",
    affine="deepc_ros.control.offset:affine_op",
    lifted=LiftedForm("deepc_ros.control.lifted:LiftedOP", "Method 1", osqp=_LIFTED_BASE,
                      polish_eps=None,
                      cost=15.0)))
register(Method(
    "bl", DEEPC, predictor="deepc_ros.control.builders:build_bl",
    equation="eq. bilevel, eq. bleps, eq. Kmatrix, condensed",
    affine="deepc_ros.control.offset:affine_bl",
    lifted=LiftedForm("deepc_ros.control.lifted:LiftedBL", "eq. bilevel",
                      osqp=dict(_LIFTED_BASE, eps_abs=1e-8, eps_rel=1e-8, sigma=1e-3,
                                eps_dual_inf=1e-14),
                      fixed=_BL_FIXED, polish_eps=1e-4, cost=25.0)))
register(Method(
    "iv", DEEPC, predictor="deepc_ros.control.builders:build_iv", equation="eq. iv2b",
    affine="deepc_ros.control.offset:affine_iv",
    lifted=LiftedForm("deepc_ros.control.lifted:LiftedIV", "eq. ivorig",
                      osqp=dict(_LIFTED_BASE, eps_abs=1e-6, eps_rel=1e-6), polish_eps=1e-4,
                      cost=4.0)))

BUILTIN: Tuple[str, ...] = names()
"""The built-in methods (the paper's four): the default method set of a study."""

# -- the rest of the DeePC family (deepc_ros/control/family.py), run by name
# ------------------------------------------------------------------------------

register(Method(
    "reg", DEEPC, predictor="deepc_ros.control.builders:build_reg",
    equation="eq. deepc (lambda ||g||^2), condensed",
    lifted=LiftedForm("deepc_ros.control.lifted:LiftedReg", "eq. deepc", osqp=_LIFTED_BASE,
                      polish_eps=None, cost=15.0),
    params=("reg_lam", "reg_lam_cv", "reg_cv_folds", "reg_cv_rule"), scheduled=False))
register(Method(
    "spc", MODEL, predictor="deepc_ros.control.builders:build_spc",
    equation="least-squares multi-step predictor (SPC)",
    lifted=None, scheduled=False))
register(Method(
    "gddpc", DEEPC, predictor="deepc_ros.control.builders:build_gddpc",
    equation="LQ form (Breschi, Chiuso, Formentin 2023), condensed",
    lifted=None,
    params=("gddpc_beta2", "gddpc_beta3"), scheduled=False))

FAMILY: Tuple[str, ...] = tuple(n for n in names() if n not in BUILTIN)
"""The family beyond the paper: regularized DeePC, SPC and gamma-DDPC."""
