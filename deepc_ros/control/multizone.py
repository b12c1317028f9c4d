# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Controllers of a building of coupled zones: centralized, decentralized, distributed, oracle.

Every architecture is a set of *agents*; an agent controls some zones (their heaters and
temperatures) and may measure other zones' temperatures as extra measured inputs:

* ``centralized``: one agent for all zones, one multi-input multi-output predictor (N heaters,
  N temperatures, ambient and solar), one QP over all heaters;
* ``decentralized``: one agent per zone from its own data only (the package's per-zone
  controllers: exactly :class:`~deepc_ros.control.model.DataModel` of the zone);
* ``distributed``: one agent per zone whose predictor has its neighbours' temperatures as
  measured inputs (more channels of w, after Koehler, Berberich, Mueller and Allgoewer,
  "Data-driven distributed MPC of dynamically coupled linear systems", IFAC-PapersOnLine 55(30),
  2022). Their future values come from the neighbours' predicted temperatures (each zone's
  ``planned_output``): in the first round of a step the neighbours' plans of the previous step,
  shifted by one step; with ``rounds`` > 1 the agents solve again with the plans of the round
  before (Jacobi iterations, Venkat, Rawlings et al.; Morosan, Bourdais, Dumur and Buisson,
  Energy and Buildings 42, 2010) until no plan changes by more than ``tolerance`` [K].

The predictor of every agent is built by the method table (:mod:`deepc_ros.control.methods`) from
the
agent's Hankel data, so ARX, OP, BL and IV run in every architecture; the method and the
architecture are parameters. The oracle (:class:`OracleController`) is MPC with the true coupled
model, the true state and perfect forecasts of every disturbance (the internal gains included):
the best any controller could do with these heaters.

All agents' identification data come from one experiment: every heater driven by its own
pseudo-random multi-level signal (seed ``excitation_seed + i - 1`` for zone i, as
:mod:`deepc_ros.ros.zones`), so a neighbour's temperature is persistently exciting and not collinear
with a zone's own input, and every architecture gets the same number of samples.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from deepc_ros.config import ConfigError
from deepc_ros.control import methods
from deepc_ros.control.arx import ArxModel, MimoArxModel, fit_arx, fit_arx_mimo
from deepc_ros.control.hankel import DataBlocks
from deepc_ros.control.identification import (IdentificationData, IdentificationError, Normalizer,
                                              check_persistent_excitation, excitation_signal)
from deepc_ros.control.model import DataModel
from deepc_ros.control.predictor import LinearPredictor
from deepc_ros.control.qp import CondensedQP
from deepc_ros.control.settings import ControllerConfig

__all__ = [
    "ARCHITECTURES", "ORACLE", "ArchitectureConfig", "AgentSpec", "agents_of", "excitations",
    "NeighbourPlans", "sensitivity", "cooperative_predictor", "known_vector", "AgentRound",
    "agent_round",
    "MultiDataModel", "agent_model", "hankel_rows", "CoupledStep", "CoupledController",
    "OracleController",
]

ARCHITECTURES: tuple[str, ...] = ("centralized", "decentralized", "distributed")
ORACLE = "oracle"  # the true-model MPC: not a data-driven method of the method table
PLAN_BYTES_PER_STEP = 8  # a planned temperature crosses the wire as one float64


@dataclass(frozen=True)
class ArchitectureConfig:
    """How the zones' controllers are arranged and how they coordinate.

    Attributes
    ----------
    architecture : str
        ``centralized``, ``decentralized`` or ``distributed``.
    rounds : int
        Distributed: rounds of plan exchange per step, at most (1: one exchange per step, the
        neighbours' previous plans shifted; > 1: Jacobi iterations within the step).
    tolerance : float
        Distributed: the rounds stop once no zone's plan changes by more than this [K].
    cooperative : bool
        Distributed: each agent minimises its own and its neighbours' tracking costs (the
        neighbours' temperatures moved through their predictors' sensitivity to its own
        temperature) instead of its own cost alone.
    damping : float
        Distributed, from the second round: the share of a round's new input plan taken (the
        rest is the round before's; 1: the new plan as it is).

    Raises
    ------
    ConfigError
        On construction, for an unknown architecture, rounds < 1, a tolerance that is not a
        finite number > 0, cooperation outside the distributed architecture or a damping outside
        (0, 1].
    """

    architecture: str = "distributed"
    rounds: int = 1
    tolerance: float = 1e-3
    cooperative: bool = False
    damping: float = 1.0

    def __post_init__(self) -> None:
        if self.architecture not in ARCHITECTURES:
            raise ConfigError(f"unknown architecture {self.architecture!r}: expected one of "
                              f"{', '.join(ARCHITECTURES)}")
        if isinstance(self.rounds, bool) or not isinstance(self.rounds, int) or self.rounds < 1:
            raise ConfigError(f"rounds={self.rounds!r}: expected a whole number >= 1")
        if not (isinstance(self.tolerance, (int, float)) and math.isfinite(self.tolerance)
                and self.tolerance > 0):
            raise ConfigError(f"tolerance={self.tolerance!r}: expected a finite number > 0 K")
        if not isinstance(self.cooperative, bool):
            raise ConfigError(f"cooperative={self.cooperative!r}: expected true or false")
        if self.cooperative and self.architecture != "distributed":
            raise ConfigError(f"cooperative=True with architecture {self.architecture!r}: "
                              "expected architecture 'distributed' (only its agents exchange "
                              "plans)")
        if not (isinstance(self.damping, (int, float)) and not isinstance(self.damping, bool)
                and 0.0 < self.damping <= 1.0):
            raise ConfigError(f"damping={self.damping!r}: expected a share in (0, 1] of the new "
                              "plan taken in each Jacobi round")


@dataclass(frozen=True)
class AgentSpec:
    """One agent: the zones it controls and the zones whose temperatures it measures as inputs.

    Attributes
    ----------
    zones : tuple of int
        Controlled zones (0-based): their heaters are its inputs, their temperatures its outputs.
    coupled : tuple of int
        Zones whose measured temperatures are extra measured inputs of its predictor.
    """

    zones: tuple[int, ...]
    coupled: tuple[int, ...] = ()


def agents_of(architecture: str, neighbours: tuple[tuple[int, ...], ...]) -> tuple[AgentSpec, ...]:
    """The agents of an architecture for a building with these neighbours.

    Parameters
    ----------
    architecture : str
        One of :data:`ARCHITECTURES`.
    neighbours : tuple of tuple of int
        Each zone's neighbours (0-based).

    Returns
    -------
    tuple of AgentSpec
        One agent (centralized) or one per zone.

    Raises
    ------
    ConfigError
        For an unknown architecture.
    """
    n = len(neighbours)
    if architecture == "centralized":
        return (AgentSpec(tuple(range(n))),)
    if architecture == "decentralized":
        return tuple(AgentSpec((i,)) for i in range(n))
    if architecture == "distributed":
        return tuple(AgentSpec((i,), tuple(neighbours[i])) for i in range(n))
    raise ConfigError(f"unknown architecture {architecture!r}: expected one of "
                      f"{', '.join(ARCHITECTURES)}")


def excitations(cfg: ControllerConfig, n: int) -> np.ndarray:
    """The identification experiment: an independent pseudo-random signal per heater.

    Parameters
    ----------
    cfg : ControllerConfig
        ``ident_steps``, the bounds, ``excitation_seed`` (zone i: ``excitation_seed + i - 1``) and
        the hold lengths.
    n : int
        Number of zones.

    Returns
    -------
    numpy.ndarray
        Heating powers [W], shape (ident_steps, n).
    """
    return np.column_stack([excitation_signal(cfg.ident_steps, cfg.u_min, cfg.u_max,
                                              cfg.excitation_seed + i, cfg.excitation_hold_min,
                                              cfg.excitation_hold_max) for i in range(n)])


def hankel_rows(cfg: ControllerConfig, nu: int, nw: int, ny: int) -> int:
    """Rows of H-hat = [Up; Wp; Yp; Uf; Wf] of an agent: the Hankel columns its data must give.

    Parameters
    ----------
    cfg : ControllerConfig
        ``tini`` and ``tf``.
    nu, nw, ny : int
        Input, measured-input and output channels of the agent.

    Returns
    -------
    int
        tini (nu + nw + ny) + tf (nu + nw).
    """
    return cfg.tini * (nu + nw + ny) + cfg.tf * (nu + nw)


class MultiDataModel(DataModel):
    """A :class:`DataModel` of several inputs, measured inputs and outputs (one agent's data).

    The inputs and measured inputs are normalised per channel; the outputs with one common scale
    (the pooled standard deviation of the agent's zones), so that the agent's cost is the sum of
    its zones' squared errors in Kelvin up to one factor, as the building's. eq. bleps takes the
    trace of the output noise covariance: ``eps_g`` is ``ny`` times the one-zone value.

    Parameters
    ----------
    u : numpy.ndarray
        Heating powers [W], shape (T, nu).
    w : numpy.ndarray
        Ambient, solar and coupled zones' temperatures, shape (T, nw).
    y : numpy.ndarray
        Temperatures of the agent's zones [degC], shape (T + 1, ny).
    cfg : ControllerConfig
        Windows, regularisation, pseudo-inverse tolerance.

    Raises
    ------
    IdentificationError
        If the data is too short for the Hankel depth, not persistently exciting, constant or not
        finite.
    """

    def __init__(self, u: np.ndarray, w: np.ndarray, y: np.ndarray,
                 cfg: ControllerConfig) -> None:
        u, w, y = (np.asarray(a, dtype=float) for a in (u, w, y))
        T = u.shape[0]
        if u.ndim != 2 or w.ndim != 2 or y.ndim != 2 or w.shape[0] != T or y.shape[0] != T + 1:
            raise IdentificationError(f"identification data shapes u{u.shape}, w{w.shape}, "
                                      f"y{y.shape}: expected u(T, nu), w(T, nw), y(T+1, ny)")
        for name, x in (("u", u), ("w", w), ("y", y)):
            if not np.all(np.isfinite(x)):
                raise IdentificationError(f"identification signal {name} contains non-finite "
                                          "values")
        nu, nw, ny = u.shape[1], w.shape[1], y.shape[1]
        rows = hankel_rows(cfg, nu, nw, ny)
        if T - cfg.depth + 1 < rows:
            raise IdentificationError(
                f"identification data has {T} samples: expected >= {rows + cfg.depth - 1} (as "
                f"many Hankel columns as the {rows} rows of H-hat for {nu} inputs, {nw} measured "
                f"inputs, {ny} outputs)")
        check_persistent_excitation(u, cfg.depth)
        self.data = None
        self.cfg = replace(cfg, eps_g=cfg.eps_g_value * ny) if ny > 1 else cfg

        def std(x: np.ndarray, name: str) -> np.ndarray:
            s = np.std(x, axis=0)
            if np.any(s <= 0) or not np.all(np.isfinite(s)):
                raise IdentificationError(f"identification signal {name} is constant or not "
                                          f"finite (std {s})")
            return s
        y_pool = float(np.sqrt(np.mean(std(y[:T], "y") ** 2)))
        self.norm = Normalizer(np.mean(u, axis=0), std(u, "u"), np.mean(w, axis=0), std(w, "w"),
                               np.mean(y[:T], axis=0), np.full(ny, y_pool))
        n = self.norm
        self.un, self.wn, self.yn = n.u(u), n.w(w), n.y(y)
        self.nu, self.nw, self.ny = nu, nw, ny
        self.blocks = DataBlocks.from_signals(self.un, self.wn, self.yn[1:], cfg.tini, cfg.tf)
        self._iv_gain = None
        self._arx: ArxModel | MimoArxModel | None = None

    @property
    def arx_model(self) -> ArxModel | MimoArxModel:
        if self._arx is None:
            c = self.cfg
            if self.nu == 1 and self.ny == 1:
                self._arx = fit_arx(self.un[:, 0], self.wn, self.yn[:, 0], c.tini, c.tini)
            else:
                self._arx = fit_arx_mimo(self.un, self.wn, self.yn, c.tini, c.tini)
        return self._arx

    def bounds(self, u_min: float, u_max: float) -> tuple[np.ndarray, np.ndarray]:
        """Normalised input bounds over the horizon, time-major over the input channels.

        Parameters
        ----------
        u_min, u_max : float
            Input bounds [W] of every heater.

        Returns
        -------
        tuple of numpy.ndarray
            (lower, upper), each of shape (tf * nu,).
        """
        lo = np.tile(self.norm.u(np.full(self.nu, u_min)), self.cfg.tf)
        hi = np.tile(self.norm.u(np.full(self.nu, u_max)), self.cfg.tf)
        return lo, hi


def agent_model(spec: AgentSpec, u: np.ndarray, w: np.ndarray, y: np.ndarray,
                cfg: ControllerConfig) -> DataModel:
    """The data model of one agent from the building's identification experiment.

    A one-zone agent without coupled zones gets exactly the package's per-zone
    :class:`DataModel`; any other a :class:`MultiDataModel`.

    Parameters
    ----------
    spec : AgentSpec
        The agent.
    u : numpy.ndarray
        Every heater's power [W], shape (T, N).
    w : numpy.ndarray
        Measured ambient and solar, shape (T, 2).
    y : numpy.ndarray
        Every zone's measured temperature [degC], shape (T + 1, N).
    cfg : ControllerConfig
        The controller settings.

    Returns
    -------
    DataModel
        The agent's data model.
    """
    z, c = list(spec.zones), list(spec.coupled)
    if len(z) == 1 and not c:
        return DataModel(IdentificationData(u[:, z[0]].copy(), w.copy(), y[:, z[0]].copy()), cfg)
    wa = np.hstack([w, y[:-1, c]]) if c else w
    return MultiDataModel(u[:, z], wa, y[:, z], cfg)


@dataclass
class CoupledStep:
    """What the controllers did at one step.

    Attributes
    ----------
    u : numpy.ndarray
        Applied heating power per zone [W].
    rounds : int
        Rounds of plan exchange (1 unless distributed with Jacobi iterations).
    messages : int
        Plans sent from one zone's controller to a neighbour's over the step.
    solve_ms : numpy.ndarray
        Per agent: QP solve time of the step, summed over rounds [ms].
    iterations : int
        OSQP iterations of the step, over agents and rounds.
    fallbacks : int
        Solves of the step that failed (their agent applied its previous plan, shifted).
    y_plan : numpy.ndarray
        Each zone's planned temperatures y_{k+1..k+Tf} [degC], shape (N, Tf).
    """

    u: np.ndarray
    rounds: int
    messages: int
    solve_ms: np.ndarray
    iterations: int
    fallbacks: int
    y_plan: np.ndarray


class NeighbourPlans:
    """A zone's inbox of its neighbours' planned temperatures: what its predictor may use.

    A plan is accepted only from one of the zone's neighbours, of length Tf, finite, and not older
    than the last plan accepted from that neighbour; anything else is counted (by reason) and
    ignored, so the plan of the last good exchange is kept. Nothing that does not come from a
    neighbour reaches the zone's predictor.

    Parameters
    ----------
    zone : int
        The receiving zone (0-based).
    neighbours : tuple of int
        Its neighbours (0-based).
    tf : int
        Plan length (the horizon).

    Attributes
    ----------
    rejected : dict of str to int
        Ignored plans by reason: ``foreign``, ``length``, ``non_finite``, ``old``.
    stale : int
        Views in which a neighbour's latest plan was older than the step before (a late or lost
        exchange: the previous plan, shifted further, is used).
    """

    def __init__(self, zone: int, neighbours: tuple[int, ...], tf: int) -> None:
        self.zone = int(zone)
        self.neighbours = tuple(int(j) for j in neighbours)
        self.tf = int(tf)
        self._plans: dict[int, tuple[int, np.ndarray]] = {}
        self.rejected = {"foreign": 0, "length": 0, "non_finite": 0, "old": 0}
        self.stale = 0

    def offer(self, sender: int, step: int, plan: np.ndarray) -> bool:
        """Take a neighbour's plan y_{step+1..step+Tf} [degC], if it is one the zone may use.

        Parameters
        ----------
        sender : int
            The zone that planned it (0-based).
        step : int
            The step it was planned at.
        plan : numpy.ndarray
            Its planned temperatures, shape (Tf,).

        Returns
        -------
        bool
            True if accepted; False if ignored (and counted in :attr:`rejected`).
        """
        plan = np.asarray(plan, dtype=float)
        if sender not in self.neighbours:
            reason = "foreign"
        elif plan.shape != (self.tf,):
            reason = "length"
        elif not np.all(np.isfinite(plan)):
            reason = "non_finite"
        elif sender in self._plans and step < self._plans[sender][0]:
            reason = "old"
        else:
            self._plans[sender] = (int(step), plan.copy())
            return True
        self.rejected[reason] += 1
        return False

    def latest(self, sender: int) -> int | None:
        """The step of the last plan accepted from ``sender`` (None: none yet).

        Parameters
        ----------
        sender : int
            A neighbour (0-based).

        Returns
        -------
        int or None
            The step it was planned at.
        """
        got = self._plans.get(int(sender))
        return None if got is None else got[0]

    def view(self, step: int, measured: np.ndarray) -> np.ndarray:
        """Each neighbour's temperatures y_{step+1..step+Tf} as the zone knows them at ``step``.

        A plan made at step s is shifted by step - s (its last value held); without any plan the
        neighbour's measured temperature is held.

        Parameters
        ----------
        step : int
            The current step.
        measured : numpy.ndarray
            The neighbours' measured temperatures at ``step``, in the order of ``neighbours``.

        Returns
        -------
        numpy.ndarray
            Shape (Tf, number of neighbours) [degC].
        """
        out = np.empty((self.tf, len(self.neighbours)))
        for c, j in enumerate(self.neighbours):
            if j not in self._plans:
                out[:, c] = measured[c]
                continue
            s, plan = self._plans[j]
            shift = step - s
            if shift > 1:
                self.stale += 1
            if shift <= 0:
                out[:, c] = plan
            elif shift >= self.tf:
                out[:, c] = plan[-1]
            else:
                out[:, c] = np.concatenate((plan[shift:], np.repeat(plan[-1], shift)))
        return out


class _Agent:
    """One agent's model, QP, and last plan (normalised)."""

    def __init__(self, spec: AgentSpec, model: DataModel, method: str,
                 cfg: ControllerConfig) -> None:
        self.spec = spec
        self.model = model
        self.qp = CondensedQP(methods.get(method).build_predictor(model),
                              *model.bounds(cfg.u_min, cfg.u_max), cfg.osqp)
        self.nu = len(spec.zones)
        n = model.norm
        self.lo = np.asarray(n.u(np.full(self.nu, cfg.u_min)), float).ravel()
        self.hi = np.asarray(n.u(np.full(self.nu, cfg.u_max)), float).ravel()
        self.plan_n: np.ndarray | None = None
        self.base = self.qp.predictor  # the agent's own predictor (its planned temperatures)
        # the coupled zones' plans it has received (one-zone agents; distributed architecture)
        self.inbox = NeighbourPlans(spec.zones[0], spec.coupled, cfg.tf) if spec.coupled else None
        self.sens: list[np.ndarray] = []  # cooperative: d y_j / d y_own per neighbour [K/K]

    def scale(self) -> tuple[float, float]:
        """Mean and scale of the agent's (one) output normalisation [degC], [K]."""
        n = self.model.norm
        return float(np.ravel(n.y_mean)[0]), float(np.ravel(n.y_std)[0])


def sensitivity(agent: _Agent, zone: int, cfg: ControllerConfig) -> np.ndarray:
    """How an agent's planned temperature moves with a coupled zone's planned temperature.

    The agent's predictor has the zone's temperature among its measured inputs; the columns of F
    over that input's future values, in physical units, map the zone's plan y_{k+1..k+Tf} to the
    agent's predicted y_{k+1..k+Tf} (the zone's y_k is measured, its y_{k+Tf} is not used).

    Parameters
    ----------
    agent : _Agent
        A one-zone agent with ``zone`` among its coupled zones.
    zone : int
        The coupled zone (0-based).
    cfg : ControllerConfig
        ``tini`` and ``tf``.

    Returns
    -------
    numpy.ndarray
        S, shape (tf, tf) [K/K].
    """
    s = agent.spec
    ch = 2 + s.coupled.index(zone)  # w = [ambient, solar, coupled zones' temperatures]
    nw = 2 + len(s.coupled)
    tini, tf = cfg.tini, cfg.tf
    o_wf = tini * (agent.nu + nw + len(s.zones))
    F = agent.base.F
    n = agent.model.norm
    w_std = float(np.ravel(n.w_std)[ch])
    S = np.zeros((tf, tf))
    for t in range(1, tf):  # the zone's y_{k+t} is entry t-1 of its plan
        S[:, t - 1] = F[:, o_wf + t * nw + ch]
    return S * agent.scale()[1] / w_std


def cooperative_predictor(agent: _Agent, n_neighbours: int) -> LinearPredictor:
    """The agent's predictor extended by its neighbours' tracking errors (cooperative cost).

    Outputs: the agent's y (normalised), then per neighbour j its tracking error e_j =
    S_j y + d_j in the agent's output scale, d_j = (Y_j - R_j) / sigma - S_j y_plan carried as
    extra known entries after p. The cost is the agent's own plus the neighbours' squared errors.

    Parameters
    ----------
    agent : _Agent
        A one-zone agent with its :attr:`_Agent.sens` filled.
    n_neighbours : int
        Its neighbours.

    Returns
    -------
    LinearPredictor
        y_aug = F_aug [p; d] + G_aug u, with the agent's W and regularisation extended.
    """
    b = agent.base
    tf, n_p = b.G.shape[0], b.F.shape[1]
    m = n_neighbours
    F = np.zeros((tf * (1 + m), n_p + tf * m))
    G = np.zeros((tf * (1 + m), b.G.shape[1]))
    F[:tf, :n_p], G[:tf] = b.F, b.G
    for j, S in enumerate(agent.sens):
        rows = slice(tf * (1 + j), tf * (2 + j))
        F[rows, :n_p] = S @ b.F
        F[rows, n_p + tf * j:n_p + tf * (j + 1)] = np.eye(tf)
        G[rows] = S @ b.G
    W = None
    if b.W is not None:
        W = np.eye(tf * (1 + m))
        W[:tf, :tf] = b.W
    reg = [(wt, Ku, np.hstack([Kp, np.zeros((Kp.shape[0], tf * m))])) for wt, Ku, Kp in b.reg]
    return LinearPredictor(b.name, F, G, W=W, reg=reg)


def known_vector(agent: _Agent, cfg: ControllerConfig, hist_u: np.ndarray,
                 hist_w: np.ndarray, hist_y: np.ndarray, forecast: np.ndarray,
                 coupled_f: np.ndarray | None) -> np.ndarray:
    """An agent's known vector p = [u_ini; w_ini; y_ini; w_f] (normalised, time-major).

    Parameters
    ----------
    agent : _Agent
        The agent.
    cfg : ControllerConfig
        ``tini``.
    hist_u, hist_w, hist_y : numpy.ndarray
        The building's history as :meth:`CoupledController.step` takes it (columns: every
        zone; only the agent's own and coupled zones' columns are read).
    forecast : numpy.ndarray
        Ambient and solar for steps k..k+Tf-1, shape (Tf, 2).
    coupled_f : numpy.ndarray or None
        The coupled zones' temperatures for steps k..k+Tf-1, shape (Tf, coupled zones).

    Returns
    -------
    numpy.ndarray
        p of the agent's predictor (eq. deepcPred's known part).
    """
    t, n = cfg.tini, agent.model.norm
    s = agent.spec
    z = list(s.zones)
    w_ini = hist_w[-t:]
    w_f = forecast
    if s.coupled:
        c = list(s.coupled)
        w_ini = np.hstack([w_ini, hist_y[-t - 1:-1, c]])
        w_f = np.hstack([forecast, coupled_f])
    return np.concatenate([np.ravel(n.u(hist_u[-t:, z])), np.ravel(n.w(w_ini)),
                           np.ravel(n.y(hist_y[-t:, z])), np.ravel(n.w(w_f))])


@dataclass
class AgentRound:
    """What one agent's solve of one round gave.

    Attributes
    ----------
    plan_n : numpy.ndarray
        The input plan (normalised), shape (Tf * nu,).
    y_plan : numpy.ndarray
        Planned temperatures of the agent's zones y_{k+1..k+Tf} [degC], shape (Tf, zones).
    u : numpy.ndarray
        Heating power of its zones to apply over step k [W].
    solve_ms : float
        Solve time [ms].
    iterations : int
        OSQP iterations.
    ok : bool
        False if the solve failed (the plan is the previous one shifted, or ``safe_input``).
    status : str
        OSQP's status text.
    """

    plan_n: np.ndarray
    y_plan: np.ndarray
    u: np.ndarray
    solve_ms: float
    iterations: int
    ok: bool
    status: str


def agent_round(a: _Agent, cfg: ControllerConfig, k: int, hist_u: np.ndarray,
                hist_w: np.ndarray, hist_y: np.ndarray, forecast: np.ndarray,
                references: np.ndarray, warm: np.ndarray | None, shifted: np.ndarray | None,
                damping: float = 1.0, plans: np.ndarray | None = None) -> AgentRound:
    """One agent's solve in one round of a step: what every architecture's agents do.

    A distributed agent reads its coupled zones' future temperatures from its inbox
    (:class:`NeighbourPlans`): y_{j,k} measured, then the neighbours' plans for k+1..k+Tf-1.

    Parameters
    ----------
    a : _Agent
        The agent.
    cfg : ControllerConfig
        Windows, bounds, ``safe_input``.
    k : int
        Step.
    hist_u, hist_w, hist_y, forecast : numpy.ndarray
        As :meth:`CoupledController.step` takes them.
    references : numpy.ndarray
        Set points of steps k+1..k+Tf of every zone, shape (Tf, N).
    warm : numpy.ndarray or None
        Warm start (normalised input plan).
    shifted : numpy.ndarray or None
        The agent's previous plan shifted by one step (its fallback).
    damping : float, optional
        The share of the new plan taken (Jacobi rounds after the first).
    plans : numpy.ndarray or None
        Cooperative agents: every zone's planned temperatures of this round, shape (N, Tf).

    Returns
    -------
    AgentRound
        The plan, planned temperatures, the input and the solve's cost.
    """
    tf = cfg.tf
    y_k = hist_y[-1]
    coupled_f = view = None
    if a.inbox is not None:
        # y_{j,k} measured, then the neighbours' plans for k+1..k+Tf-1
        c = list(a.spec.coupled)
        view = a.inbox.view(k, y_k[c])
        coupled_f = np.vstack([y_k[c][None, :], view[:tf - 1]])
    p = known_vector(a, cfg, hist_u, hist_w, hist_y, forecast, coupled_f)
    z = list(a.spec.zones)
    rn = np.asarray(a.model.norm.y(references[:, z]), float).ravel()
    pq, rq = p, rn
    if a.sens:  # cooperative: the neighbours' errors around the plans of this round
        mu, sd = a.scale()
        own = (plans[z[0]] - mu) / sd
        d = [(view[:, c] - references[:, j]) / sd - S @ own
             for c, (j, S) in enumerate(zip(a.spec.coupled, a.sens))]
        pq = np.concatenate([p, *d])
        rq = np.concatenate([rn, np.zeros(tf * len(d))])
    # warm start: the previous step's plan shifted, then the round before's
    sol = a.qp.solve(pq, rq, warm)
    if sol.ok:
        plan_n = np.minimum(np.maximum(sol.u, np.tile(a.lo, tf)), np.tile(a.hi, tf))
        if damping < 1.0 and warm is not None:
            plan_n = damping * plan_n + (1.0 - damping) * warm
        y_plan = a.base.planned_output(p, plan_n, rn)
    else:
        if shifted is not None:
            plan_n = shifted
        else:
            plan_n = np.tile(np.asarray(a.model.norm.u(
                np.full(a.nu, cfg.safe_input)), float).ravel(), tf)
        y_plan = a.base.predict(p, plan_n)
    y_phys = np.asarray(a.model.norm.y_phys(np.asarray(y_plan).reshape(tf, len(z))))
    u_phys = np.asarray(a.model.norm.u_phys(plan_n.reshape(tf, a.nu)[0]))
    return AgentRound(plan_n, y_phys, np.clip(u_phys, cfg.u_min, cfg.u_max),
                      1e3 * sol.solve_s, int(sol.iterations), bool(sol.ok), str(sol.status))


class CoupledController:
    """The controllers of one architecture and method for a coupled building.

    Call :meth:`step` once per closed-loop step with the history the building has produced so far;
    it returns the heating power of every zone and what the controllers did.

    Parameters
    ----------
    method : str
        A method of the method table (ARX, OP, BL, IV, ...).
    arch : ArchitectureConfig
        The architecture and its coordination settings.
    neighbours : tuple of tuple of int
        Each zone's neighbours (0-based).
    cfg : ControllerConfig
        Windows, bounds, OSQP settings (``cfg.method`` is ignored).
    u, w, y : numpy.ndarray
        The identification experiment: heaters (T, N), ambient and solar (T, 2), measured
        temperatures (T + 1, N).

    Raises
    ------
    ConfigError
        For a method that is not registered or a condensed form the method cannot take.
    """

    def __init__(self, method: str, arch: ArchitectureConfig,
                 neighbours: tuple[tuple[int, ...], ...], cfg: ControllerConfig, u: np.ndarray,
                 w: np.ndarray, y: np.ndarray) -> None:
        methods.check(method)
        self.method = method
        self.arch = arch
        self.cfg = cfg
        self.n = len(neighbours)
        self.agents = [_Agent(s, agent_model(s, u, w, y, cfg), method, cfg)
                       for s in agents_of(arch.architecture, neighbours)]
        self._prev_plan: np.ndarray | None = None  # (N, tf) each zone's last planned output
        if arch.cooperative:
            by_zone = {a.spec.zones[0]: a for a in self.agents}
            for a in self.agents:
                a.sens = [sensitivity(by_zone[j], a.spec.zones[0], cfg) for j in a.spec.coupled]
            for a in self.agents:
                a.qp = CondensedQP(cooperative_predictor(a, len(a.spec.coupled)),
                                   *a.model.bounds(cfg.u_min, cfg.u_max), cfg.osqp)

    def hankel_data(self) -> dict[str, int]:
        """The Hankel data the agents need.

        Returns
        -------
        dict of str to int
            ``rows_max``: the largest agent's H-hat rows (the columns, i.e. samples - depth + 1,
            its data must give at least); ``rows_total``: summed over agents; ``agents``.
        """
        rows = [a.model.blocks.hhat.shape[0] for a in self.agents]
        return {"rows_max": int(max(rows)), "rows_total": int(sum(rows)),
                "agents": len(self.agents)}

    def step(self, k: int, hist_u: np.ndarray, hist_w: np.ndarray, hist_y: np.ndarray,
             forecast: np.ndarray, references: np.ndarray) -> CoupledStep:
        """One closed-loop step of every agent (and, distributed, the exchange of plans).

        Parameters
        ----------
        k : int
            Step.
        hist_u : numpy.ndarray
            Applied heating powers of steps before k, shape (>= Tini, N).
        hist_w : numpy.ndarray
            Measured ambient and solar of steps before k, shape (>= Tini, 2).
        hist_y : numpy.ndarray
            Measured temperatures up to and including step k, shape (>= Tini + 1, N).
        forecast : numpy.ndarray
            Ambient and solar for steps k..k+Tf-1, shape (Tf, 2).
        references : numpy.ndarray
            Set points of steps k+1..k+Tf, shape (Tf, N).

        Returns
        -------
        CoupledStep
            The heating powers to apply over step k and what the step cost.
        """
        cfg, arch = self.cfg, self.arch
        tf = cfg.tf
        y_k = hist_y[-1]
        distributed = arch.architecture == "distributed"
        # The neighbours' temperatures over k+1..k+Tf-1: their plans of the step before, shifted.
        if self._prev_plan is None:
            guess = np.repeat(y_k[:, None], tf, axis=1)  # no plan yet: the measurement held
        else:
            guess = np.hstack([self._prev_plan[:, 1:], self._prev_plan[:, -1:]])
        plans = guess
        n_rounds = arch.rounds if distributed else 1
        solve_ms = np.zeros(len(self.agents))
        iters = fallbacks = messages = 0
        u = np.zeros(self.n)
        receivers = [[b for b in self.agents if b.inbox is not None and a.spec.zones[0]
                      in b.spec.coupled] for a in self.agents] if distributed else []
        shifted = [None if a.plan_n is None else np.concatenate((a.plan_n[a.nu:],
                                                                 a.plan_n[-a.nu:]))
                   for a in self.agents]
        round_plans = list(shifted)
        rounds = 0
        for r in range(n_rounds):
            rounds += 1
            new = plans.copy()
            for ai, a in enumerate(self.agents):
                res = agent_round(a, cfg, k, hist_u, hist_w, hist_y, forecast, references,
                                  round_plans[ai], shifted[ai],
                                  arch.damping if r > 0 else 1.0, plans)
                solve_ms[ai] += res.solve_ms
                iters += res.iterations
                fallbacks += 0 if res.ok else 1
                round_plans[ai] = res.plan_n
                z = list(a.spec.zones)
                new[z, :] = res.y_plan.T
                u[z] = res.u
            for a, to in zip(self.agents, receivers):  # each zone sends its plan to its neighbours
                i = a.spec.zones[0]
                messages += sum(b.inbox.offer(i, k, new[i]) for b in to)
            # what a further round would change: the planned temperatures the neighbours use
            change = float(np.max(np.abs(new[:, :tf - 1] - plans[:, :tf - 1])))
            plans = new
            if change < arch.tolerance:  # the plans a further round would start from
                break
        for a, plan_n in zip(self.agents, round_plans):
            a.plan_n = plan_n
        self._prev_plan = plans
        return CoupledStep(u, rounds, messages, solve_ms, iters, fallbacks, plans)


class OracleController:
    """MPC with the true coupled model, the true state and perfect forecasts of w (all three).

    The condensed QP of y = Phi x_k + Gamma u + Psi w_f with the tracking cost of the other
    controllers, the inputs scaled to [-1, 1] for the solver.

    Parameters
    ----------
    Ad, Bd, Ed : numpy.ndarray
        The building's discrete model (:func:`deepc_ros.sim.coupled.coupled_matrices`).
    C : numpy.ndarray
        Output map (the air nodes), shape (N, 3N).
    cfg : ControllerConfig
        Horizon, bounds and OSQP settings.
    """

    def __init__(self, Ad: np.ndarray, Bd: np.ndarray, Ed: np.ndarray, C: np.ndarray,
                 cfg: ControllerConfig) -> None:
        self.cfg = cfg
        tf = cfg.tf
        nx, nu = Bd.shape
        nw = Ed.shape[1]
        ny = C.shape[0]
        self.n = nu
        c0 = 0.5 * (cfg.u_max + cfg.u_min)
        s = 0.5 * (cfg.u_max - cfg.u_min)
        # rows: y_{k+1..k+tf} time-major; p = [x_k; w_{k..k+tf-1}; 1]
        F = np.zeros((tf * ny, nx + tf * nw + 1))
        G = np.zeros((tf * ny, tf * nu))
        Apow = [np.eye(nx)]
        for _ in range(tf):
            Apow.append(Ad @ Apow[-1])
        CB = [C @ Apow[i] @ Bd for i in range(tf)]
        CE = [C @ Apow[i] @ Ed for i in range(tf)]
        for j in range(tf):  # y_{k+1+j}
            rows = slice(j * ny, (j + 1) * ny)
            F[rows, :nx] = C @ Apow[j + 1]
            for i in range(j + 1):  # input of step k+i acts through A^(j-i)
                G[rows, i * nu:(i + 1) * nu] = CB[j - i] * s
                F[rows, nx + i * nw:nx + (i + 1) * nw] = CE[j - i]
                F[rows, -1] += CB[j - i] @ np.full(nu, c0)
        self.c0, self.s = c0, s
        self.qp = CondensedQP(LinearPredictor(ORACLE, F, G), np.full(tf * nu, -1.0),
                              np.full(tf * nu, 1.0), cfg.osqp)
        self._plan: np.ndarray | None = None

    def step(self, x: np.ndarray, w_f: np.ndarray, references: np.ndarray) -> CoupledStep:
        """One step from the true state.

        Parameters
        ----------
        x : numpy.ndarray
            The building's state at step k, shape (3N,).
        w_f : numpy.ndarray
            Ambient, solar and internal gains of steps k..k+Tf-1, shape (Tf, 3).
        references : numpy.ndarray
            Set points of steps k+1..k+Tf, shape (Tf, N).

        Returns
        -------
        CoupledStep
            The heating powers and the solve's cost.
        """
        t0 = time.perf_counter()
        p = np.concatenate([x, np.asarray(w_f, float).ravel(), [1.0]])
        warm = None if self._plan is None else np.concatenate((self._plan[self.n:],
                                                               self._plan[-self.n:]))
        sol = self.qp.solve(p, np.asarray(references, float).ravel(), warm)
        fallback = 0
        if sol.ok:
            plan = np.clip(sol.u, -1.0, 1.0)
        else:
            fallback = 1
            plan = warm if warm is not None else np.zeros(self.qp.n_u)
        self._plan = plan
        u = np.clip(self.c0 + self.s * plan[:self.n], self.cfg.u_min, self.cfg.u_max)
        y_plan = self.qp.predictor.predict(p, plan).reshape(self.cfg.tf, self.n).T
        return CoupledStep(u, 1, 0, np.array([1e3 * (time.perf_counter() - t0)]),
                           sol.iterations, fallback, y_plan)
