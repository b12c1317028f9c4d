# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Controllers: a predictor plus the shared QP, and the closed-loop controller around them.

``ClosedLoopController`` is what both the offline study and the ROS 2
controller node run, so the two are the same system: an identification phase
(the excitation signal of identification.py), then receding-horizon control
with any of the four methods, switchable between steps without a bump (the
input history is shared, every method is built once from the same data and
cached), with a safe fallback whenever a solve does not succeed.
"""
from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field, replace
from typing import Protocol

import numpy as np

from deepc_ros.config import ConfigError, OsqpConfig
from deepc_ros.control import methods
from deepc_ros.control.hankel import known_vector
from deepc_ros.control.identification import IdentificationData, Normalizer, excitation_signal
from deepc_ros.control.model import DataModel
from deepc_ros.control.offset import OffsetQP
from deepc_ros.control.qp import CondensedQP, QPSolution
from deepc_ros.control.reference import setpoint
from deepc_ros.control.robust import RobustBLQP
from deepc_ros.control.settings import ControllerConfig, check_method

__all__ = [
    "QPSolver", "lifted_qp", "offset_qp", "build_qp", "StepStatus", "ClosedLoopController",
]

_REF_BLOCK = 1024  # steps of the set-point schedule computed at a time (setpoint is ~12 us a call)


class QPSolver(Protocol):
    """What the controller needs of a QP form: condensed, lifted, offset or robust."""

    def solve(self, p: np.ndarray, r: np.ndarray, warm_u: np.ndarray | None = None) -> QPSolution:
        """Solve for one step.

        Parameters
        ----------
        p : numpy.ndarray
            Known vector [u_ini; w_ini; y_ini; w_f] (normalised).
        r : numpy.ndarray
            Reference over the horizon (normalised).
        warm_u : numpy.ndarray or None, optional
            Warm start of the inputs.

        Returns
        -------
        QPSolution
            The plan and the solver's status.
        """
        ...

    def set_bounds(self, lower: np.ndarray, upper: np.ndarray) -> None:
        """Change the input bounds.

        Parameters
        ----------
        lower, upper : numpy.ndarray
            Normalised box bounds over the horizon.
        """
        ...


#: Read-only views of the built-in methods' lifted forms under the default config (for the
#: benchmarks): the OSQP settings each form runs with and its polishing tolerance.
LIFTED_OSQP = {m: methods.get(m).lifted_settings(OsqpConfig()) for m in methods.BUILTIN
               if methods.get(m).lifted}
POLISH_EPS = {m: methods.get(m).lifted.polish_eps for m in LIFTED_OSQP}


def lifted_qp(method: str, model: "DataModel", lower: np.ndarray, upper: np.ndarray,
              settings: OsqpConfig | None = None, polish: bool = True) -> "QPSolver":
    """The lifted QP of a method (its LiftedForm in the method table).

    Parameters
    ----------
    method : str
        A registered method with a lifted form.
    model : DataModel
        The identification data.
    lower, upper : numpy.ndarray
        Normalised input bounds over the horizon.
    settings : OsqpConfig, optional
        OSQP settings as they are; default ``model.cfg.osqp`` under the table's rule (the form's
        tuned values where the config keeps OsqpConfig's defaults).
    polish : bool
        Take the verified fast path (the form's polish_eps) where it has one.

    Returns
    -------
    LiftedOP, LiftedIV, LiftedBL or the registered form's QP

    Raises
    ------
    ConfigError
        If the method is unknown, has no lifted form, or the config sets an OSQP field the form
        fixes.
    """
    return methods.get(method).build_lifted(model, lower, upper, settings, polish)


def offset_qp(model: DataModel, method: str, lower: np.ndarray, upper: np.ndarray) -> OffsetQP:
    """The QP of ``method`` with the configured constant column and/or disturbance estimate.

    Parameters
    ----------
    model : DataModel
        The identification data (``cfg.affine``, ``cfg.offset_free``, ``cfg.offset_filter``).
    method : str
        A registered method.
    lower, upper : numpy.ndarray
        Normalised input bounds over the horizon.

    Returns
    -------
    OffsetQP
        The condensed QP with the shift.
    """
    c = model.cfg
    if c.affine:
        base, const = methods.get(method).build_affine(model)
    else:
        base, const = model.predictor(method), None
    return OffsetQP(base, const, lower, upper, c.tini, model.blocks.nw, estimate=c.offset_free,
                    gain=c.offset_filter, settings=c.osqp)


def build_qp(model: DataModel, method: str, formulation: str | None = None,
             u_min: float | None = None, u_max: float | None = None) -> QPSolver:
    """The QP of one method in the configured (or given) formulation.

    Robust BL (non-zero uncertainty set) and the offset-free/affine options have one form each;
    otherwise ``formulation`` picks the condensed (eq. refmpc with the method's predictor) or
    the lifted form (eq. deepc, ivorig, bilevel as written).

    Parameters
    ----------
    model : DataModel
        The identification data.
    method : str
        A registered method.
    formulation : str or None, optional
        "condensed" or "lifted"; None uses ``model.cfg.formulation``.
    u_min, u_max : float or None, optional
        Input bounds [W]; None uses the config's.

    Returns
    -------
    QPSolver
        The QP, set up once.

    Raises
    ------
    ConfigError
        If the method is not registered.
    """
    c = model.cfg
    lo, hi = model.bounds(c.u_min if u_min is None else u_min, c.u_max if u_max is None else u_max)
    formulation = formulation or c.formulation
    if method == "bl" and c.robust_bl:
        # BL with a non-zero uncertainty set has one form.
        return RobustBLQP(model, lo, hi)
    if c.offset_free or c.affine:
        # A constant column and/or the disturbance estimate (condensed forms only).
        return offset_qp(model, method, lo, hi)
    entry = methods.get(method)
    if formulation == "condensed" or entry.lifted is None:
        # No lifted form (ARX: no lifted variables): the
        # condensed form is the method's natural form.
        return CondensedQP(entry.build_predictor(model), lo, hi, c.osqp)
    return lifted_qp(method, model, lo, hi)  # c.osqp under the method table's rule for lifted forms


@dataclass
class StepStatus:
    """What happened at one controller step (published as the status message).

    Attributes
    ----------
    k : int
        Step.
    phase : str
        "identification", "warmup" or "control".
    method : str
        Active method.
    u : float
        Applied heating power [W].
    reference : float
        Set point [degC].
    solve_ms : float
        QP solve time [ms].
    status : str
        Solver status text.
    iterations : int
        Solver iterations.
    fallback : bool
        The solve failed and the previous plan (shifted) was applied.
    safe_input : bool
        ``safe_input`` was applied (too many consecutive fallbacks, or warm-up).
    y_plan, u_plan : numpy.ndarray
        Planned outputs [degC] and inputs [W] over the horizon (empty outside control).
    """

    k: int
    phase: str  # identification | warmup | control
    method: str
    u: float
    reference: float
    solve_ms: float = 0.0
    status: str = ""
    iterations: int = 0
    fallback: bool = False
    safe_input: bool = False
    y_plan: np.ndarray = field(default_factory=lambda: np.zeros(0))
    u_plan: np.ndarray = field(default_factory=lambda: np.zeros(0))


@dataclass(frozen=True)
class _Scale:
    """Normalisation of the known vector and the normalised input bounds of one model."""

    model: DataModel
    bounds: tuple[float, float]
    mean: np.ndarray | None  # None: the model's normaliser is not a Normalizer
    std: np.ndarray | None
    lo: float
    hi: float


class ClosedLoopController:
    """Identification, then receding-horizon control with a switchable method.

    Call ``step(k, y_k, forecast_k)`` once per step with the measurement of step
    k and the disturbance forecast (ambient, solar) for steps k..k+Tf-1; it
    returns the heating power u_k [W] to apply over step k.

    Parameters
    ----------
    cfg : ControllerConfig
        Method, horizons, bounds, identification experiment and fault settings.
    ident : IdentificationData or None, optional
        Identification data to start from (e.g. from a bag); None runs the experiment first.
    """

    def __init__(self, cfg: ControllerConfig, ident: IdentificationData | None = None) -> None:
        self.cfg = cfg
        self.method = cfg.method
        self.u_min, self.u_max = cfg.u_min, cfg.u_max
        self.excitation = excitation_signal(cfg.ident_steps, cfg.u_min, cfg.u_max,
                                            cfg.excitation_seed,
                                            cfg.excitation_hold_min, cfg.excitation_hold_max)
        self._ident_u: list[float] = []
        self._ident_w: list[np.ndarray] = []
        self._ident_y: list[float] = []
        self.model: DataModel | None = None
        self._qps: dict[str, QPSolver] = {}
        self._hist_u: deque[float] = deque(maxlen=cfg.tini)
        self._hist_w: deque[np.ndarray] = deque(maxlen=cfg.tini)
        self._hist_y: deque[float] = deque(maxlen=cfg.tini)
        self._plan_n: np.ndarray | None = None  # last plan, normalised
        self._last_p: np.ndarray | None = None  # known vector and QP of the last control step
        self._last_qp: QPSolver | None = None
        self.steps = 0
        self.fallbacks = 0
        self.consecutive_fallbacks = 0
        self.last: StepStatus | None = None
        self._ref_block: tuple[int, np.ndarray] = (0, np.zeros(0))  # see _references
        self._scale_cache: _Scale | None = None
        if ident is not None:
            self.model = self.build_model(ident)

    def build_model(self, data: IdentificationData) -> DataModel:
        """The data model of the identification data (a subclass may build a variant).

        Parameters
        ----------
        data : IdentificationData
            The identification experiment.

        Returns
        -------
        DataModel
            Built with this controller's config.
        """
        return DataModel(data, self.cfg)

    def set_model(self, model: DataModel) -> None:
        """Control with another data model from the next step on (e.g. one identified anew).

        Every method's QP is built from the new model at its next use; the last plan (the next
        warm start, and the fallback of a failed solve) is carried over in the new model's
        units. The Tini history is kept (it is in physical units).

        Parameters
        ----------
        model : DataModel
            The model to control with.
        """
        if self.model is not None and self._plan_n is not None:
            self._plan_n = model.norm.u(self.model.norm.u_phys(self._plan_n))
        self.model = model
        self._qps = {}
        self._last_p, self._last_qp = None, None

    # -- configuration at run time -------------------------------------------------
    def set_method(self, method: str) -> None:
        """Switch method; takes effect at the next step, the history is kept.

        Parameters
        ----------
        method : str
            A registered method.

        Raises
        ------
        ConfigError
            If the method is not registered, or the config asks for the constant column
            (``affine``) and the method has none; the method is kept.
        """
        self.method = self.check_runnable(method)

    def check_runnable(self, method: str) -> str:
        """``method`` if this controller's config can run it, else ConfigError saying why.

        Parameters
        ----------
        method : str
            A method name.

        Returns
        -------
        str
            ``method``.

        Raises
        ------
        ConfigError
            If the method is not registered, or the config asks for the constant column
            (``affine``) and the method has none.
        """
        method = check_method(method)
        if method not in self.runnable():
            raise ConfigError(f"method {method!r} has no constant-column variant and this "
                              f"controller runs with affine=true: expected one of "
                              f"{', '.join(self.runnable())}")
        return method

    def runnable(self) -> tuple[str, ...]:
        """The registered methods this controller's config can run.

        All of them, except those without a constant-column variant when ``affine`` is set.

        Returns
        -------
        tuple of str
            In registration order.
        """
        return tuple(m for m in methods.names()
                     if not (self.cfg.affine and methods.get(m).affine is None))

    def set_method_params(self, **values: object) -> tuple[str, ...]:
        """Change method parameters (``reg_lam``, ``gddpc_beta2``, ...); effective at the next step.

        The values are validated like the config; on an error nothing changes (the method, its
        parameters and every built QP are kept). Otherwise the QPs of the methods whose
        parameters (:attr:`deepc_ros.control.methods.Method.params`) changed are rebuilt at their
        next
        use; the active method, the history and the last plan are kept.

        Parameters
        ----------
        **values
            ControllerConfig fields that are some method's parameter, and their new values.

        Returns
        -------
        tuple of str
            The methods whose QP is rebuilt.

        Raises
        ------
        ConfigError
            For a field that is no method's parameter, or a value out of its range (the message
            names the parameter and the range).
        """
        known = methods.method_params()
        for name in values:
            if name not in known:
                raise ConfigError(f"{name!r} is not a method parameter: expected one of "
                                  f"{', '.join(known)}")
        cfg = replace(self.cfg, **values)  # validated: ConfigError names the value and its range
        changed = {k for k in values if getattr(cfg, k) != getattr(self.cfg, k)}
        stale = tuple(m for m in methods.names() if changed & set(methods.get(m).params))
        self.cfg = cfg
        if self.model is not None:
            self.model.cfg = replace(self.model.cfg, **{k: getattr(cfg, k) for k in changed})
        for m in stale:
            self._qps.pop(m, None)
        if self._last_qp is not None and self._last_qp not in self._qps.values():
            self._last_p, self._last_qp = None, None
        return stale

    def set_bounds(self, u_min: float, u_max: float) -> None:
        """New input bounds, validated like the config; effective at the next step.

        Parameters
        ----------
        u_min, u_max : float
            Input bounds [W].

        Raises
        ------
        ConfigError
            If the bounds are reversed, outside the hardware range or exclude ``safe_input``.
        """
        # Validate like the config (raises ConfigError with the reason); the safe
        # input is clipped into the new range where it is applied.
        replace(self.cfg, u_min=u_min, u_max=u_max,
                safe_input=float(np.clip(self.cfg.safe_input, u_min, max(u_min, u_max))))
        self.u_min, self.u_max = float(u_min), float(u_max)
        if self.model is not None:
            lo, hi = self.model.bounds(self.u_min, self.u_max)
            for qp in self._qps.values():
                qp.set_bounds(lo, hi)

    @property
    def phase(self) -> str:
        if self.model is None:
            return "identification"
        if len(self._hist_y) < self.cfg.tini or len(self._hist_u) < self.cfg.tini:
            return "warmup"
        return "control"

    def qp(self, method: str) -> QPSolver:
        """The QP of a method, built on first use and cached.

        Parameters
        ----------
        method : str
            A registered method.

        Returns
        -------
        QPSolver
            The method's QP under the current bounds.

        Raises
        ------
        RuntimeError
            Before the identification phase has ended.
        """
        if self.model is None:
            raise RuntimeError("controllers are built after the identification phase")
        if method not in self._qps:
            self._qps[method] = build_qp(self.model, method, u_min=self.u_min, u_max=self.u_max)
        return self._qps[method]

    def prepare(self, names: tuple[str, ...] | None = None) -> None:
        """Build the QPs of ``names`` ahead of their first step.

        Parameters
        ----------
        names : tuple of str or None, optional
            Methods; None means every method the config can run (:meth:`runnable`).
        """
        for m in self.runnable() if names is None else names:
            self.qp(m)

    def preload_history(self, u: np.ndarray, w: np.ndarray, y: np.ndarray) -> None:
        """Set the past Tini samples u, w, y over k-Tini..k-1 from recorded data.

        So the next ``step(k, y_k, forecast_k)`` is a control step (no warm-up) whose u_ini,
        w_ini, y_ini (hankel.py alignment) are the recorded ones.

        Only for an identified controller (built with ``ident=`` or after its experiment); the
        last plan, used to warm-start the next solve, is kept.

        Parameters
        ----------
        u : numpy.ndarray
            Inputs [W], shape (Tini,).
        w : numpy.ndarray
            Disturbances, shape (Tini, 2).
        y : numpy.ndarray
            Measurements [degC], shape (Tini,).

        Raises
        ------
        RuntimeError
            If the controller is not identified.
        ValueError
            If the shapes are not (Tini,), (Tini, 2), (Tini,).
        """
        if self.model is None:
            raise RuntimeError("history can only be preloaded into an identified controller")
        t = self.cfg.tini
        u, w, y = (np.asarray(a, dtype=float) for a in (u, w, y))
        if u.shape != (t,) or w.shape != (t, 2) or y.shape != (t,):
            raise ValueError(f"history shapes u{u.shape}, w{w.shape}, y{y.shape}: expected "
                             f"u({t},), w({t}, 2), y({t},) for Tini={t}")
        self._hist_u.clear()
        self._hist_w.clear()
        self._hist_y.clear()
        self._hist_u.extend(float(v) for v in u)
        self._hist_w.extend(row.copy() for row in w)
        self._hist_y.extend(float(v) for v in y)

    # -- fault handling hooks (deepc_ros/faults.py: FaultGuard) -------------------------
    def predict_held(self, u: float, n: int) -> np.ndarray | None:
        """Outputs y_{k+1..k+n} [degC] predicted at the last step k, the input u [W] held.

        The input is held from step k on; None unless step k was a closed-loop step whose QP has
        a linear predictor (and n <= tf).

        Parameters
        ----------
        u : float
            Held input [W].
        n : int
            Number of predicted steps.

        Returns
        -------
        numpy.ndarray or None
            The n predicted outputs, or None.
        """
        if (self.last is None or self.last.phase != "control" or self._last_p is None
                or self.model is None or not 1 <= n <= self.cfg.tf):
            return None
        pred = getattr(self._last_qp, "predictor", None)
        if pred is None or not hasattr(pred, "predict"):
            return None
        norm = self.model.norm
        try:
            y = norm.y_phys(pred.predict(self._last_p, np.full(self.cfg.tf, float(norm.u(u)))))
        except (ValueError, TypeError):
            return None
        return np.asarray(y, dtype=float)[:n]

    def absorb(self, u: float, w: np.ndarray, y: float) -> None:
        """Record a step whose input this controller did not decide, as ``step`` would have.

        The plant held input u; w and y are measured, or made up by the caller for a step that
        never ran. The step becomes an identification sample or Tini history; the last plan
        moves on by one step, and nothing is predicted from the last control step any more.

        Parameters
        ----------
        u : float
            Input held over the step [W].
        w : numpy.ndarray
            Disturbances (ambient, solar) of the step, shape (2,).
        y : float
            Measurement of the step [degC].
        """
        w = np.asarray(w, dtype=float)
        if self.model is None:
            if len(self._ident_u) < self.cfg.ident_steps:
                self._ident_u.append(float(u))
                self._ident_w.append(w.copy())
                self._ident_y.append(float(y))
                self._record(float(u), w, y)
                return
            data = IdentificationData(np.array(self._ident_u), np.array(self._ident_w),
                                      np.array(self._ident_y + [float(y)]))
            self.model = self.build_model(data)
            self._ident_u, self._ident_w, self._ident_y = [], [], []
        self._hist_y.append(float(y))
        self._hist_u.append(float(u))
        self._hist_w.append(w.copy())
        if self._plan_n is not None:
            self._plan_n = np.concatenate((self._plan_n[1:], self._plan_n[-1:]))
        # The last control step's known vector no longer ends at the newest step (predict_held).
        self._last_p, self._last_qp = None, None

    def reset_history(self) -> None:
        """Forget the Tini history and the last plan (the next Tini steps warm up with safe_input).

        An unfinished identification starts over; an identified model is kept.
        """
        self._hist_u.clear()
        self._hist_w.clear()
        self._hist_y.clear()
        self._plan_n = None
        self._last_p, self._last_qp = None, None
        self.consecutive_fallbacks = 0
        if self.model is None:
            self._ident_u, self._ident_w, self._ident_y = [], [], []

    # -- the step -------------------------------------------------------------------
    def step(self, k: int, y: float, forecast: np.ndarray) -> float:
        """One step: identification sample, warm-up or receding-horizon control.

        Parameters
        ----------
        k : int
            Step index (step 0 is 00:00 of day 0; it sets the reference).
        y : float
            Measured zone temperature y_k [degC].
        forecast : numpy.ndarray
            Disturbance forecast for steps k..k+Tf-1, shape (Tf, 2): ambient [degC], solar [W/m2].

        Returns
        -------
        float
            Heating power u_k [W] to apply over step k.

        Raises
        ------
        ValueError
            If the forecast is not of shape (Tf, 2).
        """
        cfg = self.cfg
        forecast = self._forecast_array(forecast)
        w_k = forecast[0]
        ref = float(self._references(k)[0])
        if self.model is None:
            n = len(self._ident_u)
            if n < cfg.ident_steps:
                u = float(np.clip(self.excitation[n], self.u_min, self.u_max))
                self._ident_u.append(u)
                self._ident_w.append(w_k.copy())
                self._ident_y.append(float(y))
                self._record(u, w_k, y)
                self.last = StepStatus(k, "identification", self.method, u, ref)
                self.steps += 1
                return u
            # First step after the experiment: y_k is the last identification sample.
            data = IdentificationData(np.array(self._ident_u), np.array(self._ident_w),
                                      np.array(self._ident_y + [float(y)]))
            self.model = self.build_model(data)
            self._ident_u, self._ident_w, self._ident_y = [], [], []

        self._hist_y.append(float(y))
        if self.phase == "warmup":
            # Built from recorded data: hold the safe input until Tini samples are known.
            u = float(np.clip(cfg.safe_input, self.u_min, self.u_max))
            self._hist_u.append(u)
            self._hist_w.append(w_k.copy())
            self.last = StepStatus(k, "warmup", self.method, u, ref)
            self.steps += 1
            return u
        u, status = self._control(k, forecast, ref)
        self._hist_u.append(u)
        self._hist_w.append(w_k.copy())
        self.last = status
        self.steps += 1
        return u

    def _forecast_array(self, forecast: np.ndarray) -> np.ndarray:
        """The forecast as a float array, checked to be of shape (Tf, 2)."""
        forecast = np.asarray(forecast, dtype=float)
        if forecast.shape != (self.cfg.tf, 2):
            raise ValueError(f"forecast shape {forecast.shape}: expected ({self.cfg.tf}, 2) "
                             "steps x [ambient, solar]")
        return forecast

    def _references(self, k: int) -> np.ndarray:
        """The set points of steps k..k+Tf, from a block of the schedule computed ahead."""
        k = int(k)
        k0, block = self._ref_block
        i = k - k0
        n = self.cfg.tf + 1
        if i < 0 or i + n > len(block):
            k0, i = k, 0
            block = setpoint(np.arange(k, k + _REF_BLOCK + n), self.cfg.reference)
            self._ref_block = (k0, block)
        return block[i:i + n]

    def _record(self, u: float, w_k: np.ndarray, y: float) -> None:
        self._hist_u.append(u)
        self._hist_w.append(w_k.copy())
        self._hist_y.append(float(y))

    def known(self, forecast: np.ndarray) -> np.ndarray:
        """The known vector p = [u_ini; w_ini; y_ini; w_f], normalised (hankel.py alignment).

        Parameters
        ----------
        forecast : numpy.ndarray
            Disturbance forecast w_f, shape (Tf, 2), physical units.

        Returns
        -------
        numpy.ndarray
            p from the current Tini history and the forecast.

        Raises
        ------
        ValueError
            If the forecast is not of shape (Tf, 2).
        RuntimeError
            Before the identification has ended, or while the history holds fewer than Tini
            steps (warm-up).
        """
        cfg = self.cfg
        forecast = self._forecast_array(forecast)
        if self.model is None:
            raise RuntimeError("the known vector needs the model: the identification has not "
                               "ended")
        held = min(len(self._hist_u), len(self._hist_w), len(self._hist_y))
        if held < cfg.tini:
            raise RuntimeError(f"the history holds {held} of the Tini = {cfg.tini} steps the "
                               "known vector needs (warm-up)")
        return self._known(forecast, self._scale())

    def _known(self, forecast: np.ndarray, scale: _Scale) -> np.ndarray:
        if scale.mean is None:  # a normaliser of another kind: its own methods, part by part
            n = self.model.norm
            return known_vector(n.u(np.array(self._hist_u)), n.w(np.array(self._hist_w)),
                                n.y(np.array(self._hist_y)), n.w(forecast))
        t = self.cfg.tini
        raw = np.empty(scale.mean.shape[0])
        raw[:t] = self._hist_u
        raw[t:3 * t] = np.concatenate(self._hist_w)  # time-major, as known_vector
        raw[3 * t:4 * t] = self._hist_y
        raw[4 * t:] = forecast.ravel()
        # element by element the same arithmetic as Normalizer's u, w and y on each part
        return (raw - scale.mean) / scale.std

    def _scale(self) -> _Scale:
        """The known vector's normalisation and the normalised bounds, per model and bounds."""
        sc = self._scale_cache
        if sc is None or sc.model is not self.model or sc.bounds != (self.u_min, self.u_max):
            n, t, tf = self.model.norm, self.cfg.tini, self.cfg.tf
            mean = std = None
            if type(n) is Normalizer:  # (x - mean) / std per element: one pass over p
                mean = known_vector(np.full(t, n.u_mean), np.tile(n.w_mean, (t, 1)),
                                    np.full(t, n.y_mean), np.tile(n.w_mean, (tf, 1)))
                std = known_vector(np.full(t, n.u_std), np.tile(n.w_std, (t, 1)),
                                   np.full(t, n.y_std), np.tile(n.w_std, (tf, 1)))
            sc = _Scale(self.model, (self.u_min, self.u_max), mean, std,
                        float(n.u(self.u_min)), float(n.u(self.u_max)))
            self._scale_cache = sc
        return sc

    def _control(self, k: int, forecast: np.ndarray, ref: float) -> tuple[float, StepStatus]:
        cfg = self.cfg
        n = self.model.norm
        method = self.method
        qp = self.qp(method)  # built once, outside the timed step
        t0 = time.perf_counter()
        sc = self._scale()
        p = self._known(forecast, sc)  # (step checked the forecast; the history is full)
        r = n.y(self._references(k)[1:])
        # np.r_ costs ~10x
        warm = None if self._plan_n is None else np.concatenate((self._plan_n[1:],
                                                                 self._plan_n[-1:]))
        sol = qp.solve(p, r, warm)
        lo, hi = sc.lo, sc.hi
        safe = False
        if sol.ok:
            plan_n = np.minimum(np.maximum(sol.u, lo), hi)  # np.clip without its dispatch
            y_plan = n.y_phys(sol.y)
            self.consecutive_fallbacks = 0
        else:
            self.fallbacks += 1
            self.consecutive_fallbacks += 1
            if warm is not None and self.consecutive_fallbacks <= cfg.max_consecutive_fallbacks:
                plan_n = np.clip(warm, lo, hi)
            else:
                safe = True
                plan_n = np.full(cfg.tf,
                                 float(n.u(np.clip(cfg.safe_input, self.u_min, self.u_max))))
            pred = getattr(qp, "predictor", None)  # the plan's prediction, where the QP has one
            y_plan = n.y_phys(pred.predict(p, plan_n)) if pred is not None else np.full(cfg.tf,
                                                                                        np.nan)
        self._plan_n = plan_n
        self._last_p, self._last_qp = p, qp
        u_plan = np.minimum(np.maximum(n.u_phys(plan_n), self.u_min), self.u_max)
        u = float(u_plan[0])
        status = StepStatus(k, "control", method, u, ref, solve_ms=1e3 * (time.perf_counter() - t0),
                            status=sol.status, iterations=sol.iterations, fallback=not sol.ok,
                            safe_input=safe, y_plan=y_plan, u_plan=u_plan)
        return u, status
