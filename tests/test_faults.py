# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Fault handling of the core (deepc_ros/faults.py), without ROS.

Each fault injected, each required behaviour asserted (the data faults of docs/failure_behaviour.md
and the core of the solver, gap and restart faults).
"""
from __future__ import annotations

import math
from dataclasses import replace
from types import SimpleNamespace
from typing import List, Tuple

import numpy as np
import osqp
import pytest

from deepc_ros.config import ConfigError, OsqpConfig, PlantConfig
from deepc_ros.control.controller import ClosedLoopController
from deepc_ros.control.faults import (BurstLog, FaultGuard, Ready, StepSync, forecast_problem,
                                      shifted_forecast, temperature_problem)
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.metrics import rmse
from deepc_ros.sim.building import BuildingPlant

IDENT = 221
CFG = ControllerConfig(ident_steps=IDENT, method="arx")


class Loop:
    """A plant and a guarded controller, stepped one step at a time with optional faults."""

    def __init__(self, cfg: ControllerConfig = CFG, n: int = IDENT + 200) -> None:
        self.plant = BuildingPlant(PlantConfig(), n, horizon=cfg.tf)
        self.guard = FaultGuard(ClosedLoopController(cfg))
        self.ctrl = self.guard.ctrl
        self.u: List[float] = []
        self.y_true: List[float] = []
        self.ref: List[float] = []

    @property
    def k(self) -> int:
        return self.plant.k

    def step(self, y: object = "measured", forecast: object = "measured") -> float:
        obs = self.plant.observe()
        y_k = obs.y_measured if isinstance(y, str) else y
        f_k = obs.forecast if isinstance(forecast, str) else forecast
        u = self.guard.step(obs.k, y_k, f_k)
        self.u.append(u)
        self.y_true.append(obs.y_true)
        self.ref.append(self.ctrl.last.reference)
        self.plant.step(u)
        return u

    def skip(self) -> None:
        """A step the controller never sees: the plant holds the last command."""
        self.plant.step(self.guard.last_command)

    def run(self, steps: int) -> None:
        for _ in range(steps):
            self.step()


def in_bounds(u: float, ctrl: ClosedLoopController) -> bool:
    return math.isfinite(u) and ctrl.u_min <= u <= ctrl.u_max


# --------------------------------------------------------------------------------------------
# Row 1: temperature NaN, inf or outside the physical range
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf"), 60.5, -41.0, 1e300])
def test_rejected_temperature_is_replaced_by_the_one_step_prediction(bad: float) -> None:
    loop = Loop()
    loop.run(IDENT + 12)
    assert loop.ctrl.phase == "control"
    expected = float(loop.ctrl.predict_held(loop.guard.last_command, 1)[0])
    u = loop.step(y=bad)
    assert loop.guard.substituted and loop.guard.counts.substituted_temperatures == 1
    assert loop.ctrl._hist_y[-1] == pytest.approx(expected, abs=1e-12)  # what step k used
    assert abs(expected - loop.y_true[-1]) < 0.3  # a sensible prediction of the true one
    assert in_bounds(u, loop.ctrl) and loop.ctrl.last.phase == "control"
    for _ in range(20):  # keeps running
        assert in_bounds(loop.step(), loop.ctrl)
    assert not loop.guard.substituted


def test_rejected_temperature_during_identification_holds_the_last_valid_one() -> None:
    loop = Loop()
    loop.run(10)
    last_valid = loop.guard.last_y[1]
    u = loop.step(y=float("nan"))
    assert loop.ctrl._ident_y[-1] == last_valid and loop.guard.substituted
    assert in_bounds(u, loop.ctrl)


def test_temperature_range_is_configured() -> None:
    assert temperature_problem(20.0, -40, 60) is None
    assert "outside the physical range [-40, 60]" in temperature_problem(61.0, -40, 60)
    assert "not finite" in temperature_problem(float("nan"), -40, 60)
    loop = Loop(replace(CFG, temperature_min=10.0, temperature_max=30.0))
    loop.run(IDENT + 8)
    loop.step(y=31.0)
    assert loop.guard.substituted
    sync = StepSync(48, (10.0, 30.0))
    sync.temperature(0, 31.0)
    assert sync.counts.rejected_temperatures == 1
    with pytest.raises(ConfigError, match="temperature_min < temperature_max"):
        ControllerConfig(temperature_min=50.0, temperature_max=20.0)


def test_a_day_with_one_bad_measurement_in_ten_tracks_like_a_clean_day() -> None:
    clean, faulty = Loop(n=IDENT + 150), Loop(n=IDENT + 150)
    rng = np.random.default_rng(3)
    clean.run(IDENT + 144)
    for k in range(IDENT + 144):
        faulty.step(y=float("nan") if k > 0 and rng.random() < 0.1 else "measured")
    sel = slice(IDENT + 18, IDENT + 144)
    r_clean = rmse(np.array(clean.y_true[sel]), np.array(clean.ref[sel]))
    r_faulty = rmse(np.array(faulty.y_true[sel]), np.array(faulty.ref[sel]))
    assert faulty.guard.counts.substituted_temperatures > 20
    assert r_faulty < r_clean + 0.05, (r_clean, r_faulty)
    print(f"RMSE clean {r_clean:.4f} K, with 10 % bad measurements {r_faulty:.4f} K")
    assert all(in_bounds(u, faulty.ctrl) for u in faulty.u)


# --------------------------------------------------------------------------------------------
# Row 2: forecast of the wrong length or layout, or with NaN entries
# --------------------------------------------------------------------------------------------

def test_shifted_forecast_repeats_the_last_entry() -> None:
    f = np.arange(10.0).reshape(5, 2)
    np.testing.assert_array_equal(shifted_forecast(f, 0), f)
    np.testing.assert_array_equal(shifted_forecast(f, 2), [[4, 5], [6, 7], [8, 9], [8, 9], [8, 9]])
    np.testing.assert_array_equal(shifted_forecast(f, 9), np.repeat(f[-1:], 5, axis=0))
    assert forecast_problem(np.zeros((47, 2)), 48) == "94 values in 47 x 2: expected 48 x 2"
    bad = np.zeros((48, 2))
    bad[3, 1] = np.nan
    assert forecast_problem(bad, 48) == "1 of its 96 values are not finite"


def test_rejected_forecasts_use_the_last_valid_one_shifted() -> None:
    loop = Loop()
    loop.run(IDENT + 10)
    j = loop.k - 1
    last = loop.guard.last_forecast[1].copy()
    seen: List[np.ndarray] = []
    original = loop.ctrl.step

    def spy(k: int, y: float, forecast: np.ndarray) -> float:
        seen.append(np.array(forecast))
        return original(k, y, forecast)

    loop.ctrl.step = spy  # type: ignore[method-assign]
    nan_forecast = np.zeros((48, 2))
    nan_forecast[0, 0] = np.nan
    for bad in (None, nan_forecast, None):
        assert in_bounds(loop.step(forecast=bad), loop.ctrl)
        assert loop.guard.forecast_substituted
    for s, f in enumerate(seen, start=1):
        np.testing.assert_array_equal(f, shifted_forecast(last, s))
    assert loop.guard.counts.substituted_forecasts == 3 and loop.guard.last_forecast[0] == j
    loop.step()
    assert not loop.guard.forecast_substituted and loop.guard.last_forecast[0] == j + 4


def test_forecast_faults_warn_once_per_burst_not_per_message() -> None:
    loop = Loop()
    loop.run(IDENT + 8)
    loop.guard.log.drain()
    for _ in range(5):
        loop.step(forecast=None)
    lines = loop.guard.log.drain()
    assert [level for level, _ in lines] == ["warning"], lines
    assert "using the forecast of step" in lines[0][1]
    loop.step()
    assert loop.guard.log.drain() == [
        ("info", "substitute_forecast: back to normal after 5 faults in a row")]
    # a second burst warns again
    loop.step(forecast=None)
    assert [level for level, _ in loop.guard.log.drain()] == ["warning"]


def test_burst_log_repeats_a_long_burst_at_most_every_repeat_s() -> None:
    now = [0.0]
    log = BurstLog(repeat_s=60.0, clock=lambda: now[0])
    for i in range(100):
        now[0] = float(i)  # one fault a second, 100 s
        log.fault("solver", f"fault {i}")
        log.end_step()
    warnings = [t for lv, t in log.drain() if lv == "warning"]
    assert warnings == ["fault 0", "fault 60 [61 solver faults in this burst so far]"]


def test_sync_rejects_bad_forecasts_and_counts_them() -> None:
    sync = StepSync(48)
    f_ok = np.ones((48, 2))
    sync.temperature(0, 20.0)
    assert sync.forecast(0, np.ones((47, 2))) == [Ready(0, 20.0, None, "", 0)]
    assert sync.counts.rejected_forecasts == 1
    sync.temperature(1, 20.0)
    f_nan = f_ok.copy()
    f_nan[5] = np.nan
    (ready,) = sync.forecast(1, f_nan)
    assert ready.forecast is None and sync.counts.rejected_forecasts == 2
    # an unreadable layout counts for the step waiting for its forecast
    sync.temperature(2, 20.0)
    (ready,) = sync.forecast(None, None, "layout 2 x 48: expected 48 x 2")
    assert ready.k == 2 and ready.forecast is None and sync.counts.rejected_forecasts == 3
    (ready,) = sync.forecast(3, f_ok) or [None]  # waiting for its temperature
    assert ready is None
    (ready,) = sync.temperature(3, 20.0)
    assert ready.k == 3 and ready.forecast is not None


# --------------------------------------------------------------------------------------------
# Row 3: stale data and skipped steps
# --------------------------------------------------------------------------------------------

def test_stale_messages_and_skipped_steps_are_detected_from_the_stamps() -> None:
    sync = StepSync(48)
    f = np.zeros((48, 2))
    for k in range(3):
        sync.clock(k)
        sync.forecast(k, f)
        sync.temperature(k, 20.0)
    assert sync.last_k == 2
    sync.clock(3)
    sync.temperature(3, 20.0)  # its forecast never comes; the plant moves on
    sync.clock(4)
    assert sync.forecast(3, f) == []  # stale: step 4 is known
    assert sync.counts.stale == 1
    sync.forecast(4, f)
    (ready,) = sync.temperature(4, 20.0)
    assert ready.k == 4 and ready.skipped == 1 and sync.counts.skipped_steps == 1
    # a measurement older than the step it would be used for: stale, not used
    sync.clock(5)
    sync.forecast(5, f)
    assert sync.temperature(4, 21.0) == [] and sync.counts.duplicates == 1
    assert sync.counts.bad_messages == 2


def test_a_clock_stream_matched_late_catches_up_without_a_restart() -> None:
    """A controller started mid-run gets the loop's data before its first /clock.

    Discovery is per topic: steps 288..298 run from measurement and forecast alone, then the
    /clock of steps 290..298 arrives in a burst (repaired samples), step 299's data among it.
    That is this plant's clock catching up: no time jump, nothing ignored, step 299 runs once
    the /clock is one step short of it. A /clock far behind the steps run (a plant that
    restarted) still restarts.
    """
    restarts = []
    sync = StepSync(48, on_restart=lambda k, previous: restarts.append((k, previous)))
    f = np.zeros((48, 2))
    ran = []
    for k in range(288, 299):
        sync.forecast(k, f)
        ran += [r.k for r in sync.temperature(k, 20.0)]
    assert ran == list(range(288, 299)) and sync.clock_k is None
    sync.clock(290)
    assert sync.temperature(299, 20.0) == [] and sync.forecast(299, f) == []  # not yet: /clock 290
    for k in range(291, 298):
        assert sync.clock(k) == []
    (ready,) = sync.clock(298)  # a step's data may come one step ahead of its /clock
    assert ready.k == 299 and ready.skipped == 0
    assert sync.clock(299) == []
    assert restarts == [] and sync.counts.time_jumps == 0 and sync.counts.bad_messages == 0

    far = StepSync(48, on_restart=lambda k, previous: restarts.append((k, previous)))
    for k in range(100, 200):
        far.forecast(k, f)
        far.temperature(k, 20.0)
    far.clock(100)  # 99 steps behind the last one run: more than pending_limit (64)
    assert restarts == [(100, 199)] and far.counts.time_jumps == 1


def test_staleness_goes_by_receive_times_not_by_processing_order() -> None:
    """A slow controller processes a step's data after the plant's next /clock.

    If the data came before that /clock they are used (a late answer beats none); if after, they are
    stale.
    """
    sync = StepSync(48)
    f = np.zeros((48, 2))
    sync.clock(0, received_ns=100)
    sync.forecast(0, f, received_ns=110)
    sync.clock(1, received_ns=200)  # processed first, though the temperature came before it
    (ready,) = sync.temperature(0, 20.0, received_ns=150)
    assert ready.k == 0 and sync.counts.stale == 0
    sync.forecast(1, f, received_ns=210)
    sync.clock(2, received_ns=300)
    assert sync.temperature(1, 20.0, received_ns=310) == []  # came after step 2's /clock
    assert sync.counts.stale == 1


def oracle_and_filled(gap: int) -> Tuple[Loop, Loop, List[int]]:
    """Two identical loops.

    At the same step the controller misses ``gap`` steps (the plant holds its input). One refills by
    itself (the guard); the other is told the true samples.
    """
    filled, oracle = Loop(), Loop()
    for loop in (filled, oracle):
        loop.run(IDENT + 30)
    skipped = []
    for _ in range(gap):
        skipped.append(filled.k)
        filled.skip()
        obs = oracle.plant.observe()
        oracle.ctrl.absorb(oracle.guard.last_command, obs.forecast[0], obs.y_measured)
        oracle.plant.step(oracle.guard.last_command)
    oracle.guard.last_k = oracle.k - 1  # told: no gap
    return filled, oracle, skipped


@pytest.mark.parametrize("gap", [1, 3])
def test_skipped_steps_are_refilled_and_control_resumes_without_a_bump(gap: int) -> None:
    filled, oracle, skipped = oracle_and_filled(gap)
    u_before = filled.u[-1]
    u_f, u_o = filled.step(), oracle.step()
    assert filled.guard.filled == gap and filled.guard.counts.filled_steps == gap
    assert filled.ctrl.last.phase == "control" and not filled.guard.restarted
    assert abs(u_f - u_o) < 5.0, (u_f, u_o)  # W: as if it had seen the missed steps
    assert abs(u_f - u_before) < 100.0  # no jump to safe_input or a bound
    # the refilled history: the held input, the forecast's disturbance
    assert list(filled.ctrl._hist_u)[-gap - 1:-1] == [u_before] * gap
    for _ in range(10):
        assert abs(filled.step() - oracle.step()) < 5.0


def test_a_gap_longer_than_max_gap_steps_restarts_the_history() -> None:
    loop = Loop(replace(CFG, max_gap_steps=2))
    loop.run(IDENT + 20)
    for _ in range(3):
        loop.skip()
    u = loop.step()
    assert loop.guard.restarted and loop.guard.counts.history_restarts == 1
    assert loop.ctrl.last.phase == "warmup" and u == CFG.safe_input
    loop.run(CFG.tini)
    assert loop.ctrl.last.phase == "control"


def test_a_gap_during_identification_is_interpolated() -> None:
    loop = Loop()
    loop.run(50)
    y_before = loop.guard.last_y[1]
    loop.skip()
    loop.skip()
    loop.step()
    y_after = loop.guard.last_y[1]
    filled = loop.ctrl._ident_y[-3:-1]
    np.testing.assert_allclose(filled, y_before + (y_after - y_before) * np.array([1, 2]) / 3)
    assert len(loop.ctrl._ident_u) == 53  # contiguous samples for the Hankel matrices


# --------------------------------------------------------------------------------------------
# Row 4: duplicates and messages out of order
# --------------------------------------------------------------------------------------------

def test_duplicates_ignored_and_history_never_moves_backwards() -> None:
    sync = StepSync(48)
    f = np.zeros((48, 2))
    run: List[int] = []
    for k in range(5):
        sync.clock(k)
        for event in sync.forecast(k, f) + sync.temperature(k, 20.0 + k):
            run.append(event.k)
        assert sync.temperature(k, 99.0) == []  # a second message for the step: ignored
    assert sync.counts.duplicates == 5
    sync.clock(7)  # the plant is at step 7 (5 and 6 never came)
    sync.forecast(7, f)
    assert sync.temperature(6, 20.0) == []  # older than the plant's step: stale, never used
    for event in sync.temperature(7, 20.0):
        run.append(event.k)
    assert sync.forecast(6, f) == [] and sync.temperature(6, 21.0) == []  # out of order
    assert sync.counts.out_of_order == 2 and sync.counts.stale == 1
    assert sync.counts.skipped_steps == 2
    assert sync.temperature(10**6, 20.0) == []  # far ahead of the plant's clock: never run
    assert sync.counts.out_of_order == 3
    assert run == [0, 1, 2, 3, 4, 7]  # increasing: the history never moves backwards
    guard = FaultGuard(ClosedLoopController(CFG))
    guard.step(5, 20.0, f)
    with pytest.raises(ValueError, match="steps must increase"):
        guard.step(5, 20.0, f)


def test_a_rejected_sample_is_replaced_by_a_valid_one_while_its_step_waits() -> None:
    sync = StepSync(48)
    sync.temperature(0, 20.0)
    sync.forecast(0, np.zeros((48, 2)))
    assert sync.temperature(1, float("nan")) == []  # waits for its forecast
    assert sync.temperature(1, 20.5) == []  # a valid one replaces it
    (ready,) = sync.forecast(1, np.zeros((48, 2)))
    assert ready.y == 20.5 and sync.counts.rejected_temperatures == 1
    assert sync.counts.duplicates == 0
    # with nothing valid ever seen, a step whose samples are both rejected waits
    guard = FaultGuard(ClosedLoopController(CFG))
    fresh = StepSync(48, can_run=guard.can_run)
    assert fresh.temperature(0, float("nan")) == [] and fresh.forecast(0, np.zeros((5, 2))) == []
    (ready,) = fresh.temperature(0, 20.0) or [None]
    assert ready is None  # the forecast is still missing and cannot be made up
    (ready,) = fresh.forecast(0, np.zeros((48, 2)))
    assert (ready.k, ready.y) == (0, 20.0)


# --------------------------------------------------------------------------------------------
# Row 5: OSQP returns anything but solved
# --------------------------------------------------------------------------------------------

class FailingOSQP:
    """Stands in for the OSQP solver object a CondensedQP calls (the one ``osqp.OSQP`` wraps).

    While ``failing``, a solve reports the given status and x (NaN or finite garbage); otherwise
    the real solver answers.
    """

    def __init__(self, core, status_val: int, status: str, x: float) -> None:
        self.core, self.status_val, self.status, self.x = core, status_val, status, x
        self.failing = False

    def update_data_vec(self, q, l, u) -> int:  # noqa: E741  (OSQP's names)
        return self.core.update_data_vec(q, l, u)

    def warm_start(self, x, y) -> int:
        return self.core.warm_start(x, y)

    def solve(self) -> int:
        return self.core.solve()

    @property
    def info(self):
        if not self.failing:
            return self.core.info
        return SimpleNamespace(status_val=self.status_val, status=self.status, iter=4000)

    @property
    def solution(self):
        if not self.failing:
            return self.core.solution
        return SimpleNamespace(x=np.full(len(self.core.solution.x), self.x))


@pytest.mark.parametrize("status_val, status, x", [
    (osqp.SolverStatus.OSQP_PRIMAL_INFEASIBLE, "primal infeasible", np.nan),
    (osqp.SolverStatus.OSQP_SOLVED, "solved", np.nan),  # "solved" with a non-finite result
    (osqp.SolverStatus.OSQP_MAX_ITER_REACHED, "maximum iterations reached", 1e9)])
def test_solver_failure_shifts_the_previous_plan_then_applies_safe_input(
        status_val: int, status: str, x: float) -> None:
    loop = Loop()
    loop.run(IDENT + 10)
    qp = loop.ctrl.qp("arx")
    assert qp._core is not None  # the solver object the per-step calls go to
    fake = FailingOSQP(qp._core, status_val, status, x)
    qp._core = fake
    fake.failing = True
    loop.guard.log.drain()
    plan = loop.ctrl.last.u_plan.copy()
    n_max = CFG.max_consecutive_fallbacks
    for i in range(n_max + 3):
        u = loop.step()
        st = loop.ctrl.last
        assert st.fallback and in_bounds(u, loop.ctrl)
        if i < n_max:
            assert not st.safe_input
            assert u == pytest.approx(np.clip(plan[min(i + 1, len(plan) - 1)], 0, 600), abs=1e-6)
        else:
            assert st.safe_input and u == CFG.safe_input
    assert loop.ctrl.fallbacks == n_max + 3 and loop.guard.counts.safe_inputs == 3
    lines = loop.guard.log.drain()
    assert [lv for lv, _ in lines] == ["warning"], lines  # rate-limited: once per burst
    assert f"OSQP {status}" in lines[0][1] and "previous plan shifted" in lines[0][1]
    fake.failing = False
    u = loop.step()
    assert not loop.ctrl.last.fallback and loop.ctrl.consecutive_fallbacks == 0
    assert (loop.guard.log.drain()[-1][1]
            == f"solver: back to normal after {n_max + 3} faults in a row")


def test_iteration_limit_of_the_real_solver_is_a_fallback_within_bounds() -> None:
    loop = Loop(replace(CFG, method="op", osqp=OsqpConfig(max_iter=1)))
    loop.run(IDENT + 20)
    assert loop.ctrl.last.status == "maximum iterations reached" and loop.ctrl.fallbacks == 20
    assert all(in_bounds(u, loop.ctrl) for u in loop.u)


# --------------------------------------------------------------------------------------------
# Rows 6 and 8 in the core: bounds validated, a new plant (time jump) restarts the history
# --------------------------------------------------------------------------------------------

def test_invalid_bounds_rejected_with_the_allowed_range_and_valid_ones_apply_next_step() -> None:
    loop = Loop()
    loop.run(IDENT + 10)
    with pytest.raises(ConfigError, match=r"u_min=500.0, u_max=100.0 reversed"):
        loop.ctrl.set_bounds(500.0, 100.0)
    with pytest.raises(ConfigError, match=r"outside the hardware range \[0, 600.0\] W"):
        loop.ctrl.set_bounds(0.0, 700.0)
    assert (loop.ctrl.u_min, loop.ctrl.u_max) == (0.0, 600.0)
    loop.ctrl.set_bounds(100.0, 150.0)
    for _ in range(5):
        assert 100.0 <= loop.step() <= 150.0


def test_time_jump_restarts_the_history_and_control_resumes_without_nan() -> None:
    loop = Loop()
    loop.run(IDENT + 20)
    restarts: List[Tuple[int, int]] = []
    sync = StepSync(48, can_run=loop.guard.can_run,
                    on_restart=lambda k, prev: (restarts.append((k, prev)),
                                                loop.guard.restart("plant restarted", forget=True)))
    sync.clock(loop.k)
    # a new plant: time starts at 0 again
    plant = BuildingPlant(PlantConfig(seed=5), 100, horizon=48)
    sync.clock(0)
    assert restarts == [(0, IDENT + 20)] and sync.counts.time_jumps == 1
    phases, us = [], []
    for k in range(30):
        obs = plant.observe()
        sync.clock(k)
        (ready,) = sync.forecast(k, obs.forecast) + sync.temperature(k, obs.y_measured)
        u = loop.guard.step(ready.k, ready.y, ready.forecast)
        phases.append(loop.ctrl.last.phase)
        us.append(u)
        plant.step(u)
    assert phases[:CFG.tini] == ["warmup"] * CFG.tini and set(phases[CFG.tini:]) == {"control"}
    assert all(in_bounds(u, loop.ctrl) for u in us)
    assert all(np.all(np.isfinite(v)) for v in (loop.ctrl.last.y_plan, loop.ctrl.last.u_plan))


# --------------------------------------------------------------------------------------------
# Row 11 in the bag layer: a write error (disk full) leaves what was written readable
# --------------------------------------------------------------------------------------------

class _FullDisk:
    """A file whose writes fail with ENOSPC once ``budget`` bytes have gone to it.

    The bytes of the failing write that still fit are written, as a real short write would.
    """

    def __init__(self, raw, budget: int) -> None:
        self._raw, self.budget = raw, budget

    def write(self, data) -> int:
        import errno
        import os

        data = bytes(data)
        if len(data) > self.budget:
            self._raw.write(data[:self.budget])
            self._raw.flush()
            self.budget = 0
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self.budget -= len(data)
        return self._raw.write(data)

    def __getattr__(self, name):
        return getattr(self._raw, name)


def float_cdr(value: float) -> bytes:
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64

    return serialize_message(Float64(data=value))


@pytest.mark.parametrize("budget", [-200, 5_000, 40_000])
def test_bag_writer_disk_full_keeps_what_was_flushed_readable(tmp_path, monkeypatch,
                                                              budget: int) -> None:
    import builtins
    import warnings

    import yaml

    from deepc_ros.bags import writer as bag_module  # the module that opens the bag's file
    from deepc_ros.bags.bagfile import BagError, BagReader, BagTruncatedWarning, BagWriter

    real_open = builtins.open

    def full_disk_open(path, mode="r", *args, **kwargs):
        f = real_open(path, mode, *args, **kwargs)
        writing = any(c in mode for c in "wxa")
        return _FullDisk(f, budget + 200) if writing and str(path).endswith(".mcap") else f

    monkeypatch.setattr(bag_module, "open", full_disk_open, raising=False)
    now = [0.0]
    out = tmp_path / "bag"
    if budget < 0:  # full from the start: the header cannot be written
        with pytest.raises(BagError, match="cannot write the bag: No space left on device"):
            BagWriter(out, clock=lambda: now[0])
        return
    writer = BagWriter(out, chunk_size=512, clock=lambda: now[0])
    writer.add_topic("/x", "std_msgs/msg/Float64")
    written = 0
    for i in range(5000):
        now[0] = i * 0.01  # 100 messages a second: a flush every second
        if not writer.write("/x", float_cdr(float(i)), 10**9 + i, 10**9 + i):
            break
        written += 1
    assert writer.failed and "No space left on device" in str(writer.error)
    assert written < 5000
    assert not writer.write("/x", float_cdr(-1.0), 10**9, 10**9)  # stopped: not written
    writer.close()  # harmless after the failure
    kept = writer.counts["/x"].written
    assert 0 <= kept <= written and writer.counts["/x"].received == written + 2
    if budget >= 40_000:
        assert kept > 100
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BagTruncatedWarning)
        reader = BagReader(out)
    values = [reader.decode(m).data for m in reader.messages()]
    assert values == [float(i) for i in range(kept)]  # what was flushed, in order, intact
    info = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["topics_with_message_count"][0]["message_count"] == kept
    assert not (out / "metadata.yaml.tmp").exists()


def test_bag_writer_reports_a_folder_it_cannot_create(tmp_path) -> None:
    from deepc_ros.bags.bagfile import BagError, BagWriter

    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(BagError, match=r"cannot create the bag folder: .*(writable\?)"):
        BagWriter(blocker / "bag")


# --------------------------------------------------------------------------------------------
# A rejected sample does not take its step's slot; a known loss is substituted at once
# --------------------------------------------------------------------------------------------

class FakeClock:

    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_a_rejected_sample_of_an_unchecked_source_waits_for_a_valid_one() -> None:
    clock = FakeClock()
    sync = StepSync(48, sample_timeout=2.0, clock=clock)
    f_ok = np.ones((48, 2))
    assert sync.clock(0) == []
    assert sync.forecast(0, f_ok, final=False) == []
    # A NaN copy first (not final: maybe not the plant's): the step keeps waiting.
    assert sync.temperature(0, float("nan"), final=False) == []
    assert sync.counts.rejected_temperatures == 1 and sync.waiting()
    assert sync.next_deadline() == pytest.approx(2.0)
    clock.t = 1.0
    assert sync.expire() == []  # not yet past the deadline
    # The plant's valid sample then runs the step with it, and the NaN is not a duplicate.
    (ready,) = sync.temperature(0, 21.5, final=False)
    assert ready.k == 0 and ready.y == 21.5 and ready.forecast is not None
    assert sync.counts.duplicates == 0 and sync.counts.timed_out == 0
    assert sync.next_deadline() is None


def test_a_step_without_a_valid_sample_runs_substituted_at_its_deadline() -> None:
    clock = FakeClock()
    sync = StepSync(48, sample_timeout=2.0, clock=clock)
    sync.clock(0)
    sync.forecast(0, np.ones((48, 2)), final=False)
    assert sync.temperature(0, 1000.0, final=False) == []  # out of range, not final
    clock.t = 1.999
    assert sync.expire() == []
    clock.t = 2.0
    (ready,) = sync.expire()
    assert ready.k == 0 and ready.y is None  # the controller substitutes it
    assert sync.counts.timed_out == 1
    # A valid one after the step ran is ignored (a second one for the step), never a second
    # run of the step.
    bad = sync.counts.bad_messages
    assert sync.temperature(0, 21.0, final=False) == []
    assert sync.counts.duplicates == 1 and sync.counts.bad_messages == bad + 1


def test_the_plants_own_rejected_sample_is_substituted_at_once() -> None:
    sync = StepSync(48, sample_timeout=2.0, clock=FakeClock())
    sync.clock(0)
    sync.forecast(0, np.ones((48, 2)))
    (ready,) = sync.temperature(0, float("nan"))  # final: the plant sends one per step
    assert ready.k == 0 and ready.y is None and sync.counts.timed_out == 0


def test_a_lost_plant_sample_is_substituted_without_waiting() -> None:
    sync = StepSync(48, sample_timeout=None)  # no deadline at all: only the loss frees it
    sync.clock(0, received_ns=100)
    sync.forecast(0, np.ones((48, 2)), received_ns=110)
    (ready,) = sync.lost("temperature", 0)
    assert ready.k == 0 and ready.y is None
    # A queue that dropped messages received before the step's /clock: not its sample.
    sync.clock(1, received_ns=200)
    sync.forecast(1, np.ones((48, 2)), received_ns=210)
    assert sync.overflowed("temperature", 150) == []
    # After it: the plant's sample, published right after its /clock, was among them.
    (ready,) = sync.overflowed("temperature", 250)
    assert ready.k == 1 and ready.y is None
    # A step that has its sample is not touched by an overflow.
    sync.clock(2, received_ns=300)
    sync.temperature(2, 20.0, received_ns=305)
    assert sync.overflowed("temperature", 400) == []
    (ready,) = sync.forecast(2, np.ones((48, 2)), received_ns=310)
    assert ready.k == 2 and ready.y == 20.0


def test_an_overflow_seen_before_its_steps_clock_is_judged_at_the_clock() -> None:
    sync = StepSync(48, sample_timeout=None)
    sync.clock(0, received_ns=100)
    sync.forecast(0, np.ones((48, 2)), received_ns=110)
    (ready,) = sync.temperature(0, 20.0, received_ns=120)
    assert ready.k == 0
    # The measurement queue overflowed (a message received at 500 came behind a gap) while
    # step 1's /clock (received at 400) still waited in its own queue.
    sync.forecast(1, np.ones((48, 2)), received_ns=410)
    assert sync.overflowed("temperature", 500) == []
    (ready,) = sync.clock(1, received_ns=400)
    assert ready.k == 1 and ready.y is None  # substituted at once, no deadline needed
    # An overflow of messages received before a step's /clock is not that step's loss.
    sync.forecast(2, np.ones((48, 2)), received_ns=610)
    assert sync.overflowed("temperature", 550) == []
    assert sync.clock(2, received_ns=600) == []
    (ready,) = sync.temperature(2, 21.0, received_ns=620)
    assert ready.k == 2 and ready.y == 21.0


def test_foreign_messages_are_counted_among_the_bad_ones() -> None:
    sync = StepSync(48)
    sync.foreign("temperature", "/sensor")
    sync.foreign("clock", "/sensor")
    counts = sync.counts.as_dict()
    assert counts["foreign"] == 2 and counts["bad_messages"] == 2
    assert sync.waiting() is False and sync.last_k == -1
