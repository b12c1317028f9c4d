# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The single-zone oracle: MPC with the plant's true model, true state and perfect forecasts.

The oracle is the lower bound of the single-zone study and the heating season: it knows what no
data-driven controller knows (the matrices A, B, E, C of eq. buildEq-buildC, the state x_k of
every step and the future disturbances w_{k..k+Tf-1}, internal gains included), and minimises
the same tracking cost ||y - y_ref||^2 over the same horizon within the same input bounds as the
methods' QP (the condensed QP of :mod:`deepc_ros.control.qp`, solved with OSQP). What it cannot
remove is the discomfort no heater can remove (overheating by sun and gains).

It is not a method of the method table (:mod:`deepc_ros.control.methods`), which holds the
data-driven predictors built from identification data: it needs the plant, so it lives beside
the plant and is selected by the studies' ``oracle`` switch (``deepc-ros study --oracle``).
"""
from __future__ import annotations

import time

import numpy as np

from deepc_ros.control.controller import StepStatus
from deepc_ros.control.multizone import ORACLE, OracleController
from deepc_ros.control.reference import setpoint
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.sim.building import A, B, C, E, BuildingPlant

__all__ = ["ORACLE", "ZoneOracle"]


class ZoneOracle:
    """MPC of one zone with the true model of eq. buildEq-buildC (the plant's, B / size).

    The prediction y_{k+1..k+Tf} = Phi x_k + Gamma u + Psi w_f of the plant's own recursion
    x_{k+1} = A x_k + B u_k + E w_k, y_k = C x_k, with the cost and bounds of the methods' QP.

    Parameters
    ----------
    cfg : ControllerConfig
        Horizon ``tf``, input bounds ``u_min`` / ``u_max``, reference schedule and OSQP settings.
    size : float, optional
        The plant's zone size factor (``PlantConfig.size``: B / size).

    Raises
    ------
    ValueError
        If ``size`` is not a positive finite number.
    """

    def __init__(self, cfg: ControllerConfig, size: float = 1.0) -> None:
        size = float(size)
        if not np.isfinite(size) or size <= 0:
            raise ValueError(f"zone size {size!r}: expected a positive finite factor")
        self.cfg = cfg
        self._mpc = OracleController(A, (B / size)[:, None], E, C[None, :], cfg)

    @property
    def qp(self):
        """The condensed QP (:class:`deepc_ros.control.qp.CondensedQP`, inputs in [-1, 1])."""
        return self._mpc.qp

    def known(self, x: np.ndarray, w_f: np.ndarray) -> np.ndarray:
        """The known vector p = [x_k; w_{k..k+Tf-1}; 1] of the oracle's QP.

        Parameters
        ----------
        x : numpy.ndarray
            The plant's state at step k, shape (3,).
        w_f : numpy.ndarray
            Ambient, solar and internal gains of steps k..k+Tf-1, shape (Tf, 3).

        Returns
        -------
        numpy.ndarray
            p, shape (3 + 3 Tf + 1,).
        """
        return np.concatenate([np.asarray(x, float), np.asarray(w_f, float).ravel(), [1.0]])

    def references(self, k: int) -> np.ndarray:
        """The set points of steps k..k+Tf (the schedule of ``cfg.reference``).

        Parameters
        ----------
        k : int
            Step.

        Returns
        -------
        numpy.ndarray
            Shape (Tf + 1,).
        """
        return setpoint(np.arange(k, k + self.cfg.tf + 1), self.cfg.reference)

    def step(self, k: int, x: np.ndarray, w_f: np.ndarray) -> StepStatus:
        """One receding-horizon step from the true state.

        Parameters
        ----------
        k : int
            Step (sets the reference).
        x : numpy.ndarray
            The plant's state x_k, shape (3,).
        w_f : numpy.ndarray
            The true disturbances of steps k..k+Tf-1, shape (Tf, 3).

        Returns
        -------
        StepStatus
            Phase ``control``, method ``oracle``, the heating power u_k [W] and the plan.

        Raises
        ------
        ValueError
            If the state or the disturbances have the wrong shape or are not finite.
        """
        tf = self.cfg.tf
        x = np.asarray(x, float)
        w_f = np.asarray(w_f, float)
        if x.shape != (3,) or w_f.shape != (tf, 3):
            raise ValueError(f"state shape {x.shape}, disturbances shape {w_f.shape}: expected "
                             f"(3,) and ({tf}, 3) (ambient, solar, internal gains)")
        if not (np.isfinite(x).all() and np.isfinite(w_f).all()):
            raise ValueError("state or disturbances not finite: expected finite numbers")
        t0 = time.perf_counter()
        r = self.references(k)
        s = self._mpc.step(x, w_f, r[1:, None])
        u_plan = np.clip(self._mpc.c0 + self._mpc.s * self._mpc._plan, self.cfg.u_min,
                         self.cfg.u_max)
        return StepStatus(k, "control", ORACLE, float(s.u[0]), float(r[0]),
                          solve_ms=1e3 * (time.perf_counter() - t0),
                          status="solved" if not s.fallbacks else "fallback",
                          iterations=int(s.iterations), fallback=bool(s.fallbacks),
                          y_plan=s.y_plan[0].copy(), u_plan=u_plan)

    def step_plant(self, plant: BuildingPlant) -> StepStatus:
        """One step from a plant's true state and its true disturbances.

        Parameters
        ----------
        plant : BuildingPlant
            The plant at its current step (its ``x`` and ``w`` are read, not changed).

        Returns
        -------
        StepStatus
            As :meth:`step`.
        """
        k = plant.k
        return self.step(k, plant.x, plant.w[k:k + self.cfg.tf])
