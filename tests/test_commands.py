# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The plant's command gate (deepc_ros/sim/commands.py): only the waiting step's command applies."""
from __future__ import annotations

import math

import pytest

from deepc_ros.config import ConfigError
from deepc_ros.sim.commands import REASONS, CommandGate

NS = 600 * 10**9  # one 10-minute step in ns


def test_the_waiting_steps_command_is_applied() -> None:
    gate = CommandGate(0.0, 600.0)
    assert gate.problem(5, 5, 5 * NS, 300.0) is None
    assert gate.problem(6, 6, 6 * NS, 0.0) is None  # both ends of the range are inside
    assert gate.problem(7, 7, 7 * NS, 600.0) is None
    assert gate.accepted == 3 and gate.rejected_total == 0


@pytest.mark.parametrize("waiting, step, stamp_ns, power, foreign, reason", [
    (5, 5, 5 * NS, 300.0, True, "foreign"),          # another publisher, even with a valid command
    (None, 5, 5 * NS, 300.0, False, "not_waiting"),  # nothing waits (between steps, after the end)
    (5, 4, 4 * NS, 300.0, False, "late"),            # the previous step's command, delivered late
    (5, 6, 6 * NS, 300.0, False, "ahead"),
    (5, 5, 5 * NS + 1, 300.0, False, "wrong_stamp"),  # 1 ns off the step's time
    (5, 5, 0, 300.0, False, "wrong_stamp"),
    (5, 5, 5 * NS, math.nan, False, "not_finite"),
    (5, 5, 5 * NS, math.inf, False, "not_finite"),
    (5, 5, 5 * NS, 1e6, False, "out_of_range"),       # the foreign values seen on a shared domain
    (5, 5, 5 * NS, -1e6, False, "out_of_range"),
    (5, 5, 5 * NS, 700.0, False, "out_of_range"),
    (5, 5, 5 * NS, 1e308, False, "out_of_range"),
    (5, 5, 5 * NS, 600.0 + 1e-9, False, "out_of_range"),
    (5, 5, 5 * NS, -1e-9, False, "out_of_range"),
])
def test_a_command_that_does_not_belong_is_rejected_and_counted(waiting, step, stamp_ns, power,
                                                                foreign, reason) -> None:
    gate = CommandGate(0.0, 600.0)
    assert gate.problem(waiting, step, stamp_ns, power, foreign=foreign) == reason
    assert gate.rejected == {r: int(r == reason) for r in REASONS}
    assert gate.accepted == 0


def test_counts_add_up_over_a_mixed_stream() -> None:
    gate = CommandGate(0.0, 600.0)
    stream = [(3, 3, 3 * NS, 100.0), (3, 2, 2 * NS, 100.0), (3, 3, 3 * NS, 1e6),
              (3, 3, 3 * NS, 200.0),
              (4, 9, 9 * NS, 1.0), (None, 4, 4 * NS, 1.0)]
    got = [gate.problem(*s) for s in stream]
    assert got == [None, "late", "out_of_range", None, "ahead", "not_waiting"]
    assert gate.accepted == 2 and gate.rejected_total == 4


def test_the_waiting_steps_command_after_its_deadline_is_late() -> None:
    gate = CommandGate(0.0, 600.0)
    assert gate.problem(5, 5, 5 * NS, 300.0, past_deadline=True) == "late"
    # The other reasons keep their order: another publisher first, a later step is ahead.
    assert gate.problem(5, 5, 5 * NS, 300.0, foreign=True, past_deadline=True) == "foreign"
    assert gate.problem(5, 6, 6 * NS, 300.0, past_deadline=True) == "ahead"
    assert gate.problem(5, 5, 5 * NS, 300.0) is None
    assert gate.rejected == {**dict.fromkeys(REASONS, 0), "late": 1, "foreign": 1, "ahead": 1}
    assert gate.accepted == 1


def test_the_actuator_range_is_a_setting() -> None:
    gate = CommandGate(100.0, 200.0)
    assert gate.problem(1, 1, NS, 99.0) == "out_of_range"
    assert gate.problem(1, 1, NS, 150.0) is None
    with pytest.raises(ConfigError, match=r"\[300.0, 200.0\] W"):
        CommandGate(300.0, 200.0)
    with pytest.raises(ConfigError, match="expected finite"):
        CommandGate(0.0, math.inf)
    with pytest.raises(ConfigError, match="dt_s=0"):
        CommandGate(0.0, 600.0, dt_s=0)
