# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The offset question of the Monte-Carlo study.

How a steady-state offset is measured, and the experiment knobs that probe where it comes from.

The paper (Sec. IV) sees a steady-state offset of OP and IV DeePC under the internal gains (an
unobserved, biased input noise, eq. buildEq with w_3 hidden) and none for BL and ARX, and has no
explanation. This module holds what the study (montecarlo.py) needs to answer that:

* **Measurement** (``offset_metrics``): mean tracking error y - r over the flat parts of the
  reference, split into two regimes of the internal-gains schedule (office hours / off hours),
  using only samples whose applied input stayed strictly inside the bounds for the last Tini
  steps, so that saturation (a heating power pinned at 0 W) is not counted as bias.
* **Experiment knobs** (not product options): ``VariantController`` builds the data model with
  the normalisation's mean removal switched off (scale only) and/or with the latest measurement
  y_k removed from the DeePC initial condition y_ini; ``GainsProfilePlant`` adds a constant bias
  to the internal gains before and/or after the identification experiment.

The offered offset variants themselves (constant column, disturbance estimate) are in
``deepc_ros.control.offset``.
"""
from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from deepc_ros.config import DT_S, STEPS_PER_DAY, PlantConfig, WeatherConfig
from deepc_ros.control.controller import ClosedLoopController
from deepc_ros.control.hankel import DataBlocks
from deepc_ros.control.identification import IdentificationData, Normalizer
from deepc_ros.control.model import DataModel
from deepc_ros.control.predictor import LinearPredictor
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.metrics import settle_steps
from deepc_ros.sim.building import BuildingPlant

if TYPE_CHECKING:
    from deepc_ros.sim.loop import Trajectory

__all__ = [
    "office_hours", "unsaturated", "regime_masks", "offset_metrics",
    "VariantModel", "VariantController", "GainsProfilePlant", "initial_condition_carry_over",
]


# -- measurement --------------------------------------------------------------------------------

def steady_since(x: np.ndarray) -> np.ndarray:
    """Number of samples since x last changed (0 at a change).

    Parameters
    ----------
    x : numpy.ndarray
        A signal, first axis the samples.

    Returns
    -------
    numpy.ndarray
        Integer count per sample (0 at the first sample and at every change).
    """
    x = np.asarray(x)
    out = np.zeros(x.shape[0], dtype=int)
    for i in range(1, x.shape[0]):
        out[i] = out[i - 1] + 1 if x[i] == x[i - 1] else 0
    return out


def office_hours(k: np.ndarray, weather: WeatherConfig) -> np.ndarray:
    """The internal-gains schedule of building.disturbance_profile (True = gains_on).

    Parameters
    ----------
    k : numpy.ndarray
        Steps (step 0 = Monday 00:00).
    weather : WeatherConfig
        The schedule: ``gains_start_hour``, ``gains_end_hour``, ``gains_weekend``.

    Returns
    -------
    numpy.ndarray
        Boolean per step: True inside office hours (whether or not the scenario has gains).
    """
    k = np.asarray(k)
    hod = (k * DT_S / 3600.0) % 24.0
    occupied = (hod >= weather.gains_start_hour) & (hod < weather.gains_end_hour)
    if not weather.gains_weekend:
        occupied &= ((k // STEPS_PER_DAY) % 7) < 5
    return occupied


def unsaturated(u: np.ndarray, u_min: float, u_max: float, window: int,
                tol: float = 1e-3) -> np.ndarray:
    """True where u stayed strictly inside (u_min, u_max) over the last ``window`` + 1 samples.

    Parameters
    ----------
    u : numpy.ndarray
        Applied inputs [W].
    u_min, u_max : float
        The input bounds [W].
    window : int
        Earlier samples that must be unsaturated too (Tini: the initial condition's inputs).
    tol : float
        Distance from a bound [W] below which a sample counts as saturated.

    Returns
    -------
    numpy.ndarray
        Boolean per sample; False for the first ``window`` samples.
    """
    inside = (np.asarray(u) > u_min + tol) & (np.asarray(u) < u_max - tol)
    out = inside.copy()
    for lag in range(1, window + 1):
        out[lag:] &= inside[:-lag]
        out[:lag] = False
    return out


def regime_masks(traj: "Trajectory", weather: WeatherConfig, u_min: float, u_max: float,
                 settle_h: float = 3.0, window: int = 6) -> dict[str, np.ndarray]:
    """Sample selections of the offset measurement.

    ``flat``: closed loop, reference unchanged for ``settle_h``; ``office`` / ``off_hours``: flat,
    the gains schedule unchanged for ``settle_h`` (so the same samples in the scenarios with and
    without gains), and the input unsaturated over the last ``window`` steps.

    Parameters
    ----------
    traj : Trajectory
        A closed-loop run.
    weather : WeatherConfig
        The internal-gains schedule (:func:`office_hours`).
    u_min, u_max : float
        The input bounds [W] (:func:`unsaturated`).
    settle_h : float
        Hours the reference and the gains schedule must have stayed unchanged.
    window : int
        Steps the input must have stayed unsaturated (:func:`unsaturated`).

    Returns
    -------
    dict of str to numpy.ndarray
        Boolean masks over the steps: ``flat``, ``flat_unsat`` (flat and unsaturated),
        ``office`` and ``off_hours``.
    """
    n = settle_steps(settle_h)
    control = traj.control_mask()
    flat = control & (steady_since(traj.reference) >= n)
    office = office_hours(traj.k, weather)
    steady = steady_since(office) >= n
    free = unsaturated(traj.u, u_min, u_max, window)
    return {"flat": flat, "flat_unsat": flat & free, "office": flat & steady & office & free,
            "off_hours": flat & steady & ~office & free}


def _mean(x: np.ndarray, sel: np.ndarray) -> float:
    return float(np.mean(x[sel])) if sel.any() else float("nan")


def offset_metrics(traj: "Trajectory", weather: WeatherConfig, u_min: float, u_max: float,
                   pred1: np.ndarray | None = None, settle_h: float = 3.0,
                   window: int = 6) -> dict[str, float]:
    """Steady-state offsets [K] per regime, the saturated share of the flat samples, their bias.

    The bias per regime is that of the controller's one-step predictions ``pred1[k]`` of y_{k+1},
    when given.

    Parameters
    ----------
    traj : Trajectory
        A closed-loop run; the offset is the mean of y_true - reference.
    weather : WeatherConfig
        The internal-gains schedule.
    u_min, u_max : float
        The input bounds [W].
    pred1 : numpy.ndarray or None
        The controller's prediction of y_{k+1} made at step k, per step; None: no prediction
        bias is computed.
    settle_h : float
        See :func:`regime_masks`.
    window : int
        See :func:`regime_masks`.

    Returns
    -------
    dict of str to float
        ``offset_<mask>`` [K] (NaN for an empty mask) and ``n_<mask>`` (samples) for every mask
        of :func:`regime_masks`, ``flat_saturated_share``, and with ``pred1`` also
        ``pred1_bias_office``, ``pred1_bias_off_hours`` and ``pred1_bias_flat_unsat`` [K].
    """
    m = regime_masks(traj, weather, u_min, u_max, settle_h, window)
    e = traj.y_true - traj.reference
    out = {f"offset_{name}": _mean(e, sel) for name, sel in m.items()}
    out.update({f"n_{name}": int(sel.sum()) for name, sel in m.items()})
    out["flat_saturated_share"] = float(1.0 - m["flat_unsat"].sum() / max(int(m["flat"].sum()), 1))
    if pred1 is not None:
        # e1[k] = y_k - yhat_{k|k-1}: the bias a controller without disturbance model cannot see.
        e1 = np.full(e.shape, np.nan)
        e1[1:] = traj.y_true[1:] - pred1[:-1]
        ok = np.isfinite(e1)
        for name in ("office", "off_hours", "flat_unsat"):
            out[f"pred1_bias_{name}"] = _mean(e1, m[name] & ok)
    return out


# -- experiment knobs ----------------------------------------------------------------------------

class VariantModel(DataModel):
    """DataModel with the experiment knobs of the offset study.

    ``center=False``: normalise by the standard deviation only, without removing the means (the
    paper: "the offset removal implicitly performs an estimation and correction of the unobserved
    bias"); ``drop_latest_y=True``: the DeePC initial condition y_ini loses its latest sample y_k
    (the last row of Y_p is zeroed, so no method can use it): the standard DeePC convention, in
    which u_t is paired with y_t and the measurement of the current step is predicted, not used. ARX
    keeps y_k (eq. refmpc initialises it with the measured values).

    Parameters
    ----------
    data : IdentificationData
        The identification experiment in physical units.
    cfg : ControllerConfig
        Window lengths, regularisation and the pseudo-inverse tolerance.
    center : bool
        Remove the means in the normalisation (False: scale only).
    drop_latest_y : bool
        Zero the latest output sample y_k of the initial condition (the last row of Y_p).
    """

    def __init__(self, data: IdentificationData, cfg: ControllerConfig, center: bool = True,
                 drop_latest_y: bool = False) -> None:
        super().__init__(data, cfg)
        if not center:
            n = self.norm
            self.norm = Normalizer(0.0, n.u_std, np.zeros_like(n.w_mean), n.w_std, 0.0, n.y_std)
            self.un, self.wn, self.yn = (self.norm.u(data.u), self.norm.w(data.w),
                                         self.norm.y(data.y))
            self.blocks = DataBlocks.from_signals(self.un, self.wn, self.yn[1:], cfg.tini, cfg.tf)
        if drop_latest_y:
            Yp = self.blocks.Yp.copy()
            Yp[-1] = 0.0
            self.blocks = replace(self.blocks, Yp=Yp)
        self._iv_gain = None
        self._arx = None


class VariantController(ClosedLoopController):
    """ClosedLoopController whose data model is a VariantModel (experiments only).

    Parameters
    ----------
    cfg : ControllerConfig
        As :class:`~deepc_ros.control.controller.ClosedLoopController`.
    center, drop_latest_y : bool
        The knobs of :class:`VariantModel`.
    ident : IdentificationData or None
        Identification data to start from; None runs the experiment first.
    """

    def __init__(self, cfg: ControllerConfig, center: bool = True, drop_latest_y: bool = False,
                 ident: IdentificationData | None = None) -> None:
        self._variant = {"center": center, "drop_latest_y": drop_latest_y}
        super().__init__(cfg, ident)

    def build_model(self, data: IdentificationData) -> DataModel:
        """The VariantModel of the identification data, with this controller's knobs.

        Parameters
        ----------
        data : IdentificationData
            The identification experiment.

        Returns
        -------
        DataModel
            A :class:`VariantModel`.
        """
        return VariantModel(data, self.cfg, **self._variant)


class GainsProfilePlant(BuildingPlant):
    """The building with a constant bias added to the internal gains (unit-less, eq. buildEq w_3).

    ``before`` for steps < ``switch_step`` (the identification experiment), ``after`` from then on.

    Parameters
    ----------
    config : PlantConfig
        As :class:`~deepc_ros.sim.building.BuildingPlant`.
    n_steps : int
        Steps the plant can run.
    horizon : int
        Forecast length (Tf).
    switch_step : int
        The first step with the ``after`` bias.
    before, after : float
        The bias added to the internal gains w_3 (unit-less, like ``gains_on``) before and
        from ``switch_step``.
    """

    def __init__(self, config: PlantConfig, n_steps: int, horizon: int = 48, *, switch_step: int,
                 before: float = 0.0, after: float = 0.0) -> None:
        super().__init__(config, n_steps, horizon)
        k = np.arange(self.w.shape[0])
        self.w[:, 2] += np.where(k < switch_step, before, after)
        self.reset()  # start at the equilibrium of the changed disturbances


def initial_condition_carry_over(pred: LinearPredictor, tini: int, nw: int) -> np.ndarray:
    """Sum of the coefficients on y_ini for each predicted step.

    It tells how a method treats the initial condition: a shift of the whole measured past by 1
    shifts yhat_{k+j} by this much. A stable model forgets it (-> 0 over the horizon); ~1 means a
    shift persists: an implicit output disturbance model, the mechanism of offset-free control.

    Parameters
    ----------
    pred : LinearPredictor
        A method's predictor y = F p + G u, whose p is (u_ini, w_ini, y_ini, w_f).
    tini : int
        The initial condition's length Tini.
    nw : int
        Disturbance channels per step in p.

    Returns
    -------
    numpy.ndarray
        Per predicted step (Tf), the sum of the columns of F that multiply y_ini.
    """
    o_y = tini + tini * nw
    return pred.F[:, o_y:o_y + tini].sum(axis=1)
