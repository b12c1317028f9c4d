# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""One zone's distributed controller on its own: what a zone's controller node runs.

The distributed architecture of :mod:`deepc_ros.control.multizone` split into one object per
zone, fed step by step with what that zone's node receives: its own measured temperature, its
neighbours' measured temperatures, the weather forecast and its neighbours' planned
temperatures (each neighbour's ``planned_output``). One exchange per step: at step k the
neighbours' plans of step k-1, shifted by one step, are the forecast of the neighbour
temperatures among the predictor's measured inputs (Koehler, Berberich, Mueller and Allgoewer,
IFAC-PapersOnLine 55(30), 2022); a plan that did not come (late, lost, rejected) leaves the one
before in force, shifted further (:class:`~deepc_ros.control.multizone.NeighbourPlans`).

The arithmetic is :func:`~deepc_ros.control.multizone.agent_round`, the same function the
offline :class:`~deepc_ros.control.multizone.CoupledController` calls for each of its agents,
and the identification is the same experiment (the zone's heater driven by
:func:`~deepc_ros.control.multizone.excitations` with the zone's ``excitation_seed``), so N of
these objects fed what the building shows equal the offline coupled closed loop
(:func:`deepc_ros.sim.coupled_loop.run_controller`) of architecture ``distributed`` with one
round.

The method (a name of the method table) may change between steps (:meth:`set_method`): the
new method's QP is built from the same data model, the received plans and the input plan are
kept.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from deepc_ros.config import ConfigError
from deepc_ros.control import methods
from deepc_ros.control.multizone import (AgentRound, AgentSpec, NeighbourPlans, _Agent,
                                         agent_model, agent_round, excitations)
from deepc_ros.control.reference import setpoint
from deepc_ros.control.settings import ControllerConfig

__all__ = ["EARLY_LIMIT", "PHASE_IDENTIFICATION", "PHASE_CONTROL", "ZoneStep",
           "DistributedZoneController"]

#: Plans of steps this zone has not run yet, kept at most (:meth:`offer_plan`).
EARLY_LIMIT = 256
PHASE_IDENTIFICATION = "identification"
PHASE_CONTROL = "control"


@dataclass
class ZoneStep:
    """What a zone's controller did at step k.

    Attributes
    ----------
    k : int
        Step.
    phase : str
        ``identification`` or ``control``.
    method : str
        The method in force.
    u : float
        Heating power to apply over step k [W].
    reference : float
        Set point in force at step k [degC].
    y_plan : numpy.ndarray
        Planned temperatures y_{k+1..k+Tf} [degC] (empty during identification).
    u_plan : numpy.ndarray
        Planned heating powers u_{k..k+Tf-1} [W] (empty during identification).
    solve_ms : float
        QP solve time [ms] (0 during identification).
    iterations : int
        OSQP iterations.
    status : str
        OSQP's status text (empty during identification).
    fallback : bool
        The solve failed: the previous plan, shifted, was applied.
    late : int
        Neighbours whose plan of step k-1 had not come when step k ran (their older plan, or
        their measured temperature held, was used).
    """

    k: int
    phase: str
    method: str
    u: float
    reference: float
    y_plan: np.ndarray
    u_plan: np.ndarray
    solve_ms: float = 0.0
    iterations: int = 0
    status: str = ""
    fallback: bool = False
    late: int = 0


class DistributedZoneController:
    """The distributed controller of one zone of a coupled building.

    Parameters
    ----------
    zone : int
        The zone (0-based).
    neighbours : tuple of int
        Its neighbours (0-based, as :attr:`deepc_ros.sim.coupled.CoupledConfig.neighbours`).
    n_zones : int
        Zones of the building.
    cfg : ControllerConfig
        The zone's controller: windows, bounds, OSQP, ``ident_steps``, its own
        ``excitation_seed`` and its own ``reference``; ``cfg.method`` is the method at start.

    Raises
    ------
    ConfigError
        For a zone outside 0..n_zones-1, a neighbour that is not another zone of the building,
        a zone without neighbours, or an unknown method.
    """

    def __init__(self, zone: int, neighbours: tuple[int, ...], n_zones: int,
                 cfg: ControllerConfig) -> None:
        n = int(n_zones)
        if not 0 <= int(zone) < n:
            raise ConfigError(f"zone {int(zone) + 1}: expected a zone of 1..{n}")
        nb = tuple(int(j) for j in neighbours)
        for j in nb:
            if not 0 <= j < n or j == int(zone):
                raise ConfigError(f"neighbour zone {j + 1} of zone {int(zone) + 1}: expected "
                                  f"another zone of 1..{n}")
        if not nb:
            raise ConfigError(f"zone {int(zone) + 1} has no neighbour: the distributed "
                              "architecture exchanges plans between neighbours (a zone without "
                              "partitions is decentralized)")
        self.zone, self.neighbours, self.n = int(zone), nb, n
        self.cfg = cfg
        self.method = methods.check(cfg.method)
        self.spec = AgentSpec((self.zone,), nb)
        T, t = cfg.ident_steps, cfg.tini
        self._excitation = excitations(cfg, 1)[:, 0]
        self._U = np.zeros((T, n))
        self._W = np.empty((T, 2))
        self._Y = np.zeros((T + 1, n))
        self._cols = [self.zone, *nb]
        self.inbox = NeighbourPlans(self.zone, nb, cfg.tf)
        self._early: list[tuple[int, int, np.ndarray]] = []  # plans of steps not run yet
        self._agents: dict[str, _Agent] = {}
        self._hu: list[np.ndarray] = []
        self._hw: list[np.ndarray] = []
        self._hy: list[np.ndarray] = []
        self._tini = t
        self.last_k = -1
        self.steps = 0
        self.fallbacks = 0
        self.late = 0  # neighbour plans of the step before that had not come (summed over steps)
        #: Neighbour temperatures that did not come for their step, substituted (:meth:`step`).
        self.substituted = 0
        self.model = None

    # -- state -------------------------------------------------------------------------------
    @property
    def phase(self) -> str:
        """``identification`` until the data model is built, then ``control``."""
        return PHASE_CONTROL if self.model is not None else PHASE_IDENTIFICATION

    @property
    def rejected(self) -> dict[str, int]:
        """Neighbour plans ignored, by reason (``foreign``, ``length``, ``non_finite``, ``old``)."""
        return dict(self.inbox.rejected)

    def _agent(self, method: str) -> _Agent:
        a = self._agents.get(method)
        if a is None:
            a = _Agent(self.spec, self.model, method, self.cfg)
            a.inbox = self.inbox  # one inbox whatever the method
            self._agents[method] = a
        return a

    def set_method(self, name: str) -> None:
        """Use another method of the method table from the next step (data and plans kept).

        Parameters
        ----------
        name : str
            A registered method.

        Raises
        ------
        ConfigError
            For a name the method table does not have.
        """
        name = methods.check(name)
        if self.model is not None and name != self.method:
            new = self._agent(name)
            new.plan_n = self._agents[self.method].plan_n
        self.method = name

    def offer_plan(self, sender: int, step: int, plan: np.ndarray) -> bool:
        """A neighbour's planned temperatures y_{step+1..step+Tf} (its ``planned_output``).

        Parameters
        ----------
        sender : int
            The zone that planned it (0-based).
        step : int
            The step it was planned at.
        plan : numpy.ndarray
            Its planned temperatures [degC].

        Returns
        -------
        bool
            True if taken (or kept); False if ignored and counted (:attr:`rejected`).

        Notes
        -----
        A plan made at a step this zone has not run yet (a neighbour that is a step ahead) is
        kept and taken in only once this zone has run that step: at step k every zone uses its
        neighbours' plans of step k-1, whatever the order the zones run in, as in the offline
        loop. At most :data:`EARLY_LIMIT` are kept (the oldest is counted ``old`` and dropped).
        """
        if step > self.last_k:
            self._early.append((int(sender), int(step), np.array(plan, dtype=float)))
            if len(self._early) > EARLY_LIMIT:
                self._early.pop(0)
                self.inbox.rejected["old"] += 1
            return True
        return self.inbox.offer(sender, step, plan)

    def _release_early(self) -> None:
        """Take in the kept plans of the steps this zone has run, in the order they came."""
        if not self._early:
            return
        due = [e for e in self._early if e[1] <= self.last_k]
        self._early = [e for e in self._early if e[1] > self.last_k]
        for sender, step, plan in due:
            self.inbox.offer(sender, step, plan)

    def foreign_plan(self) -> None:
        """Count a plan that came from a node other than a neighbour's controller (ignored)."""
        self.inbox.rejected["foreign"] += 1

    def waiting_for(self, k: int) -> tuple[int, ...]:
        """The neighbours whose plan of step k-1 step k would use but has not come yet.

        Parameters
        ----------
        k : int
            The step about to run.

        Returns
        -------
        tuple of int
            Empty during identification and at the first closed-loop step (no plans yet).
        """
        if k <= self.cfg.ident_steps:
            return ()
        return tuple(j for j in self.neighbours
                     if (self.inbox.latest(j) is None or self.inbox.latest(j) < k - 1))

    def _substitute(self, k: int, c: int, own: float) -> float:
        """A neighbour's temperature at step k that did not come: its plan's, else its last.

        The neighbour's latest plan (made at step s < k) predicted y_k as its entry k - s - 1;
        without a plan covering k, its last temperature is held (at step 0, with none yet, the
        zone's own). Counted in :attr:`substituted`.
        """
        j = self.neighbours[c]
        self.substituted += 1
        got = self.inbox._plans.get(j)
        if got is not None and 0 <= k - got[0] - 1 < self.cfg.tf:
            return float(got[1][k - got[0] - 1])
        if self.model is not None:
            return float(self._hy[-1][j])
        return float(self._Y[k - 1, j]) if k > 0 else own

    # -- the step ----------------------------------------------------------------------------
    def step(self, k: int, y: float, y_neighbours: np.ndarray, forecast: np.ndarray) -> ZoneStep:
        """One step: record (identification) or solve (control); the zone's command for step k.

        Parameters
        ----------
        k : int
            Step; every step from 0 on, in order.
        y : float
            The zone's measured temperature at step k [degC].
        y_neighbours : numpy.ndarray
            The neighbours' measured temperatures at step k, in the order of ``neighbours``;
            NaN for one that did not come: the neighbour's plan for step k is used, or its last
            temperature, or at step 0 the zone's own (counted in :attr:`substituted`).
        forecast : numpy.ndarray
            Ambient [degC] and solar [W/m2] for steps k..k+Tf-1, shape (Tf, 2); its first row
            is the measured weather of step k.

        Returns
        -------
        ZoneStep
            The command and the plan.

        Raises
        ------
        ValueError
            For a step out of order or inputs of the wrong shape or not finite.
        """
        cfg = self.cfg
        T, t, tf = cfg.ident_steps, self._tini, cfg.tf
        if k != self.last_k + 1:
            raise ValueError(f"step {k}: expected step {self.last_k + 1} (steps in order)")
        yn = np.array(y_neighbours, dtype=float).ravel()
        fc = np.asarray(forecast, dtype=float)
        if yn.shape != (len(self.neighbours),) or fc.shape != (tf, 2) or not (
                np.isfinite(y) and not np.any(np.isinf(yn)) and np.all(np.isfinite(fc))):
            raise ValueError(f"step {k}: expected finite temperatures of the zone and its "
                             f"{len(self.neighbours)} neighbours (NaN: not received) and a "
                             f"({tf}, 2) forecast")
        for c in np.flatnonzero(np.isnan(yn)):
            yn[c] = self._substitute(k, c, float(y))
        row = np.zeros(self.n)
        row[self._cols] = np.concatenate([[float(y)], yn])
        ref = float(setpoint(k, cfg.reference))
        self.last_k = k
        self.steps += 1
        if k < T:
            u = float(self._excitation[k])
            self._U[k, self.zone] = u
            self._W[k] = fc[0]
            self._Y[k] = row
            self._release_early()
            return ZoneStep(k, PHASE_IDENTIFICATION, self.method, u, ref, np.empty(0),
                            np.empty(0))
        if self.model is None:  # step T: the experiment's last measurement, then the model
            self._Y[T] = row
            self.model = agent_model(self.spec, self._U, self._W, self._Y, cfg)
            self._hu = list(self._U[-t:])
            self._hw = list(self._W[-t:])
            self._hy = list(self._Y[-t - 1:-1])
        late = len(self.waiting_for(k))
        self.late += late
        self._hy.append(row)
        a = self._agent(self.method)
        refs = np.zeros((tf, self.n))
        refs[:, self.zone] = setpoint(np.arange(k + 1, k + 1 + tf), cfg.reference)
        shifted = None if a.plan_n is None else np.concatenate((a.plan_n[a.nu:],
                                                                a.plan_n[-a.nu:]))
        res: AgentRound = agent_round(a, cfg, k, np.array(self._hu[-t:]),
                                      np.array(self._hw[-t:]), np.array(self._hy[-t - 1:]),
                                      fc, refs, shifted, shifted)
        a.plan_n = res.plan_n
        if not res.ok:
            self.fallbacks += 1
        u = float(res.u[0])
        urow = np.zeros(self.n)
        urow[self.zone] = u
        self._hu.append(urow)
        self._hw.append(fc[0].copy())
        self._hu, self._hw, self._hy = self._hu[-t:], self._hw[-t:], self._hy[-t - 1:]
        self._release_early()
        u_plan = np.clip(np.asarray(a.model.norm.u_phys(res.plan_n.reshape(tf, a.nu)),
                                    float)[:, 0], cfg.u_min, cfg.u_max)
        return ZoneStep(k, PHASE_CONTROL, self.method, u, ref, res.y_plan[:, 0].copy(), u_plan,
                        res.solve_ms, res.iterations, res.status, not res.ok, late)
