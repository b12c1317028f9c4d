# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The closed loop of plant and controller, in process: what the study and the tests run.

The ROS 2 nodes run the same two objects (BuildingPlant, ClosedLoopController)
across processes; this loop is the reference they are checked against.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from deepc_ros.config import PlantConfig
from deepc_ros.control.controller import ClosedLoopController, StepStatus
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.sim.building import BuildingPlant

__all__ = [
    "Trajectory", "run_closed_loop",
]


@dataclass
class Trajectory:
    """Per-step log of a closed-loop run (physical units).

    Attributes
    ----------
    k : numpy.ndarray
        Steps.
    y_true, y_measured : numpy.ndarray
        Zone temperature without and with measurement noise [degC].
    u : numpy.ndarray
        Applied heating power [W].
    reference : numpy.ndarray
        Set point [degC].
    w : numpy.ndarray
        (n, 3) ambient, solar, internal gains (the last never given to a controller).
    phase, method : list of str
        Controller phase and active method per step.
    solve_ms, iterations, fallback : numpy.ndarray
        QP solve time [ms], solver iterations and fallback flag per step.
    status : list of str
        Solver status per step.
    """

    k: np.ndarray
    y_true: np.ndarray
    y_measured: np.ndarray
    u: np.ndarray
    reference: np.ndarray
    w: np.ndarray  # (n, 3) ambient, solar, internal gains (the last never given to a controller)
    phase: list[str]
    method: list[str]
    solve_ms: np.ndarray
    iterations: np.ndarray
    fallback: np.ndarray
    status: list[str] = field(default_factory=list)

    def control_mask(self) -> np.ndarray:
        """Which steps were closed-loop control steps.

        Returns
        -------
        numpy.ndarray
            Boolean mask over the steps.
        """
        return np.array([p == "control" for p in self.phase])


def run_closed_loop(plant_cfg: PlantConfig, ctrl_cfg: ControllerConfig, control_steps: int,
                    controller: ClosedLoopController | None = None,
                    on_step: Callable[[int, StepStatus], None] | None = None,
                    schedule: Callable[[int], str | None] | None = None,
                    plant_factory: Callable[..., BuildingPlant] | None = None,
                    ) -> tuple[Trajectory, ClosedLoopController]:
    """Identification plus ``control_steps`` closed-loop steps; ``schedule(k)`` may switch method.

    A ``controller`` built from recorded identification data (``ident=``) skips the experiment: its
    Tini warm-up steps come first instead. ``plant_factory(plant_cfg, n, horizon=tf)`` builds a
    variant plant (a BuildingPlant subclass: changed gains, imperfect forecasts: the Monte-Carlo
    study).

    Parameters
    ----------
    plant_cfg : PlantConfig
        The plant.
    ctrl_cfg : ControllerConfig
        The controller.
    control_steps : int
        Closed-loop steps after the identification (or warm-up).
    controller : ClosedLoopController or None, optional
        A prebuilt controller; None builds one from ``ctrl_cfg``.
    on_step : callable or None, optional
        ``on_step(k, status)`` after every step.
    schedule : callable or None, optional
        ``schedule(k)`` returns the method to switch to at step k, or None to keep it.
    plant_factory : callable or None, optional
        Builds the plant; None uses :class:`BuildingPlant`.

    Returns
    -------
    tuple
        (Trajectory, ClosedLoopController): the log of every step and the controller.
    """
    ctrl = controller or ClosedLoopController(ctrl_cfg)
    if ctrl.model is None:
        lead = ctrl_cfg.ident_steps
    else:
        lead = ctrl_cfg.tini if ctrl.phase == "warmup" else 0
    n = lead + control_steps
    plant = (plant_factory or BuildingPlant)(plant_cfg, n, horizon=ctrl_cfg.tf)
    rows: list[StepStatus] = []
    y_true = np.empty(n)
    y_meas = np.empty(n)
    for k in range(n):
        obs = plant.observe()
        if schedule is not None:
            m = schedule(k)
            if m is not None and m != ctrl.method:
                ctrl.set_method(m)
        u = ctrl.step(k, obs.y_measured, obs.forecast)
        plant.step(u)
        y_true[k], y_meas[k] = obs.y_true, obs.y_measured
        rows.append(ctrl.last)
        if on_step is not None:
            on_step(k, ctrl.last)
    traj = Trajectory(
        k=np.arange(n), y_true=y_true, y_measured=y_meas,
        u=np.array([s.u for s in rows]), reference=np.array([s.reference for s in rows]),
        w=plant.w[:n].copy(), phase=[s.phase for s in rows], method=[s.method for s in rows],
        solve_ms=np.array([s.solve_ms for s in rows]),
        iterations=np.array([s.iterations for s in rows]),
        fallback=np.array([s.fallback for s in rows]), status=[s.status for s in rows])
    return traj, ctrl
