# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The closed loop of the coupled building and its controllers, in process, and its KPIs.

One identification experiment (every heater its own pseudo-random signal, the same samples for
every architecture) is run once; each controller then closes the loop from the building's state
at the end of the experiment, so all controllers of a seed see the same weather, noise and data.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from deepc_ros.config import DT_S
from deepc_ros.control.multizone import (ORACLE, PLAN_BYTES_PER_STEP, ArchitectureConfig,
                                         CoupledController, CoupledStep, OracleController,
                                         excitations)
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.metrics import COMFORT_BAND_K, heating_energy, rmse, thermal_discomfort
from deepc_ros.sim.coupled import CoupledBuilding, CoupledConfig

__all__ = [
    "Experiment", "identify", "CoupledTrajectory", "run_controller", "coupled_kpis",
]


@dataclass
class Experiment:
    """The identification experiment and the building at its end.

    Attributes
    ----------
    building : CoupledBuilding
        The building at step T (the first closed-loop step).
    u : numpy.ndarray
        Heating powers of the experiment [W], shape (T, N).
    w : numpy.ndarray
        Measured ambient and solar, shape (T, 2).
    y : numpy.ndarray
        Measured temperatures, shape (T + 1, N) (the last one: step T's).
    y_true : numpy.ndarray
        True temperatures, shape (T + 1, N).
    """

    building: CoupledBuilding
    u: np.ndarray
    w: np.ndarray
    y: np.ndarray
    y_true: np.ndarray


def identify(cfg: CoupledConfig, ctrl: ControllerConfig, control_steps: int) -> Experiment:
    """Run the identification experiment on a building long enough for ``control_steps`` more.

    Parameters
    ----------
    cfg : CoupledConfig
        The building.
    ctrl : ControllerConfig
        ``ident_steps``, bounds, excitation seed and hold lengths, ``tf``.
    control_steps : int
        Closed-loop steps that will follow.

    Returns
    -------
    Experiment
        The logs and the building at step T.
    """
    T = ctrl.ident_steps
    b = CoupledBuilding(cfg, T + control_steps, horizon=ctrl.tf)
    U = excitations(ctrl, cfg.zones)
    W = np.empty((T, 2))
    Y = np.empty((T + 1, cfg.zones))
    Yt = np.empty((T + 1, cfg.zones))
    for k in range(T):
        obs = b.observe()
        W[k], Y[k], Yt[k] = obs.w_measured, obs.y_measured, obs.y_true
        b.step(U[k])
    obs = b.observe()
    Y[T], Yt[T] = obs.y_measured, obs.y_true
    return Experiment(b, U, W, Y, Yt)


@dataclass
class CoupledTrajectory:
    """Per-step log of a closed-loop run of the coupled building (closed-loop steps only).

    Attributes
    ----------
    k : numpy.ndarray
        Steps.
    y_true, y_measured : numpy.ndarray
        Zone temperatures without and with noise [degC], shape (n, N).
    u : numpy.ndarray
        Applied heating powers [W], shape (n, N).
    reference : numpy.ndarray
        Set points [degC], shape (n, N).
    rounds, messages, iterations, fallbacks : numpy.ndarray
        Per step: rounds of plan exchange, plans sent between neighbours, OSQP iterations and
        failed solves.
    solve_ms : numpy.ndarray
        Per step and agent: solve time summed over the rounds [ms], shape (n, agents).
    y_next : numpy.ndarray
        Per step: each zone's planned temperature of the next step (the controllers' one-step
        prediction at the applied input) [degC], shape (n, N).
    hankel : dict
        The agents' Hankel data (:meth:`CoupledController.hankel_data`; empty for the oracle).
    """

    k: np.ndarray
    y_true: np.ndarray
    y_measured: np.ndarray
    u: np.ndarray
    reference: np.ndarray
    rounds: np.ndarray
    messages: np.ndarray
    iterations: np.ndarray
    fallbacks: np.ndarray
    solve_ms: np.ndarray
    y_next: np.ndarray
    hankel: dict


def run_controller(exp: Experiment, method: str, arch: ArchitectureConfig,
                   ctrl: ControllerConfig, control_steps: int) -> CoupledTrajectory:
    """Close the loop from the end of the experiment with one method and architecture.

    Parameters
    ----------
    exp : Experiment
        The identification experiment (its building is copied, not changed).
    method : str
        A method of the method table, or ``"oracle"`` (the true-model MPC; ``arch`` ignored).
    arch : ArchitectureConfig
        Architecture and coordination.
    ctrl : ControllerConfig
        Windows, bounds, OSQP settings.
    control_steps : int
        Closed-loop steps.

    Returns
    -------
    CoupledTrajectory
        The log of the closed-loop steps.
    """
    b = copy.deepcopy(exp.building)
    cfg = b.cfg
    T, t, tf = ctrl.ident_steps, ctrl.tini, ctrl.tf
    if method == ORACLE:
        ctl = OracleController(b.Ad, b.Bd, b.Ed, b.C, ctrl)
        hankel: dict = {}
    else:
        ctl = CoupledController(method, arch, b.cfg.neighbours, ctrl, exp.u, exp.w, exp.y)
        hankel = ctl.hankel_data()
    refs = cfg.setpoints(np.arange(T, T + control_steps + tf + 1))
    hu = list(exp.u[-t:])
    hw = list(exp.w[-t:])
    hy = list(exp.y[-t - 1:-1])
    yt, ym, uu, steps = [], [], [], []
    for i in range(control_steps):
        k = T + i
        obs = b.observe()
        hy.append(obs.y_measured)
        if method == ORACLE:
            s: CoupledStep = ctl.step(b.x, b.w[k:k + tf], refs[i + 1:i + 1 + tf])
        else:
            s = ctl.step(k, np.array(hu[-t:]), np.array(hw[-t:]), np.array(hy[-t - 1:]),
                         obs.forecast, refs[i + 1:i + 1 + tf])
        b.step(s.u)
        hu.append(s.u)
        hw.append(obs.w_measured)
        hu, hw, hy = hu[-t:], hw[-t:], hy[-t - 1:]
        yt.append(obs.y_true)
        ym.append(obs.y_measured)
        uu.append(s.u)
        steps.append(s)
    return CoupledTrajectory(
        k=np.arange(T, T + control_steps), y_true=np.array(yt), y_measured=np.array(ym),
        u=np.array(uu), reference=refs[:control_steps],
        rounds=np.array([s.rounds for s in steps]), messages=np.array([s.messages for s in steps]),
        iterations=np.array([s.iterations for s in steps]),
        fallbacks=np.array([s.fallbacks for s in steps]),
        solve_ms=np.array([s.solve_ms for s in steps]),
        y_next=np.array([s.y_plan[:, 0] for s in steps]), hankel=hankel)


def coupled_kpis(tr: CoupledTrajectory, settle: int, tf: int, dt_s: float = DT_S) -> dict:
    """The KPIs of a coupled run over the closed-loop steps after ``settle``.

    Parameters
    ----------
    tr : CoupledTrajectory
        The run.
    settle : int
        Steps left out at the start.
    tf : int
        Horizon (a plan's length: the bytes of a message).
    dt_s : float, optional
        Step [s].

    Returns
    -------
    dict
        ``J``: mean over steps of the zones' summed squared tracking error [K^2] (the
        controllers' stage cost, true temperatures); ``rmse``, ``tdis_kh``, ``energy_kwh``:
        totals (RMSE over all zones and steps; discomfort and energy summed) and per zone
        (``..._zones`` lists); ``rounds``, ``messages``, ``bytes``: mean per step;
        ``solve_ms_zone``: median per-agent solve time of one round [ms]; ``fallbacks``;
        ``hankel_rows_max`` / ``hankel_rows_total``.
    """
    sl = slice(settle, None)
    y, r, u = tr.y_true[sl], tr.reference[sl], tr.u[sl]
    e = y - r
    n = y.shape[1]
    tdis = [thermal_discomfort(y[:, i], r[:, i] - COMFORT_BAND_K, r[:, i] + COMFORT_BAND_K, dt_s)
            for i in range(n)]
    energy = [heating_energy(u[:, i], dt_s) for i in range(n)]
    per_round = tr.solve_ms / tr.rounds[:, None]
    return {
        "J": float(np.mean(np.sum(e * e, axis=1))),
        "rmse": rmse(y, r),
        "rmse_zones": [rmse(y[:, i], r[:, i]) for i in range(n)],
        "tdis_kh": float(sum(tdis)),
        "tdis_kh_zones": tdis,
        "energy_kwh": float(sum(energy)),
        "energy_kwh_zones": energy,
        "rounds": float(np.mean(tr.rounds)),
        "messages": float(np.mean(tr.messages)),
        "bytes": float(np.mean(tr.messages)) * tf * PLAN_BYTES_PER_STEP,
        "solve_ms_zone": float(np.median(per_round)),
        "fallbacks": int(np.sum(tr.fallbacks)),
        "hankel_rows_max": int(tr.hankel.get("rows_max", 0)),
        "hankel_rows_total": int(tr.hankel.get("rows_total", 0)),
    }
