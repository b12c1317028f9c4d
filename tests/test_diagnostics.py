# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""deepc_ros.ros.diagnostics without ROS: each node type's OK, WARN and ERROR, and sequence gaps."""
from __future__ import annotations

import sys

import pytest

from deepc_ros.ros import diagnostics as d
from deepc_ros.sim.commands import REASONS

CTRL_ZERO = dict.fromkeys(d.CONTROLLER_WARN_COUNTS + d.CONTROLLER_ERROR_COUNTS, 0)


def test_the_module_runs_without_rclpy() -> None:
    import subprocess

    code = ("import sys, deepc_ros.ros.diagnostics; "
            "assert not [m for m in sys.modules if m.startswith('rclpy')]")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


# -- controller ----------------------------------------------------------------------------

def test_controller_ok_when_nothing_grew() -> None:
    counts = {**CTRL_ZERO, "fallbacks": 3, "steps": 10}
    r = d.controller_report(counts, counts)
    assert r.level == d.OK and r.message == "ok"
    assert ("fallbacks", "3") in r.values and ("safe_input", "false") in r.values


@pytest.mark.parametrize("name", d.CONTROLLER_WARN_COUNTS)
def test_controller_warns_on_each_warn_count_that_grew(name: str) -> None:
    before = dict(CTRL_ZERO)
    r = d.controller_report({**before, name: 2}, before)
    assert r.level == d.WARN and f"{name} +2" in r.message


def test_controller_first_report_compares_with_zero() -> None:
    assert d.controller_report({**CTRL_ZERO, "lost_messages": 1}).level == d.WARN
    assert d.controller_report(dict(CTRL_ZERO)).level == d.OK


@pytest.mark.parametrize("name", d.CONTROLLER_ERROR_COUNTS)
def test_controller_error_on_each_error_count_that_grew(name: str) -> None:
    r = d.controller_report({**CTRL_ZERO, name: 1, "fallbacks": 1}, CTRL_ZERO)
    assert r.level == d.ERROR and f"{name} +1" in r.message and "fallbacks +1" in r.message


def test_controller_error_while_safe_input_or_restarting() -> None:
    r = d.controller_report(CTRL_ZERO, CTRL_ZERO, safe_input=True)
    assert r.level == d.ERROR and "safe input" in r.message
    r = d.controller_report(CTRL_ZERO, CTRL_ZERO, restarting=True)
    assert r.level == d.ERROR and "restart" in r.message
    assert ("restarting", "true") in r.values


def test_negative_count_is_refused_with_its_name() -> None:
    with pytest.raises(ValueError, match="fallbacks=-1"):
        d.controller_report({**CTRL_ZERO, "fallbacks": -1})


# -- plant ---------------------------------------------------------------------------------

def plant_counts(**kw: int) -> dict:
    base = {"steps": 5, "held": 0, "rejected_commands": 0,
            **{f"rejected_{r}": 0 for r in REASONS}, "other_publishers": 0}
    base.update(kw)
    base["rejected_commands"] = sum(base[f"rejected_{r}"] for r in REASONS)
    return base


def test_plant_levels() -> None:
    before = plant_counts(held=1)
    assert d.plant_report(plant_counts(held=1), before).level == d.OK
    r = d.plant_report(plant_counts(held=2), before)
    assert r.level == d.WARN and "held +1" in r.message
    r = d.plant_report(plant_counts(held=1, rejected_late=3), before)
    assert r.level == d.WARN and "rejected_late +3" in r.message
    r = d.plant_report(plant_counts(held=1, other_publishers=1), before)
    assert r.level == d.ERROR and "other publisher" in r.message
    # Sticky: a foreign publisher seen once keeps the plant at ERROR.
    again = plant_counts(held=1, other_publishers=1)
    assert d.plant_report(again, again).level == d.ERROR


# -- recorder ------------------------------------------------------------------------------

def test_recorder_levels() -> None:
    counts = {"received": 10, "written": 10, "lost": 0}
    assert d.recorder_report(counts, lag_s=0.5).level == d.OK
    r = d.recorder_report(counts, lag_s=d.RECORDER_LAG_WARN_S + 0.5)
    assert r.level == d.WARN and "lag" in r.message
    r = d.recorder_report({**counts, "lost": 4})
    assert r.level == d.ERROR and "4 message(s) lost" in r.message
    r = d.recorder_report(counts, write_error="No space left on device")
    assert r.level == d.ERROR and "No space" in r.message
    assert ("write_error", "No space left on device") in r.values
    with pytest.raises(ValueError, match="lag_s"):
        d.recorder_report(counts, lag_s=-1.0)


# -- sequence gaps -------------------------------------------------------------------------

def test_sequence_gaps_count_what_is_missing_per_publisher() -> None:
    g = d.SequenceGaps()
    a, b = b"\x01" * 16, b"\x02" * 16
    sent = {a: [5, 6, 9, 10, 14], b: [1, 2, 3, 4]}
    for seq_a, seq_b in zip(sent[a], sent[b]):
        g.observe("/t", a, seq_a)
        g.observe("/t", b, seq_b)
    g.observe("/t", a, sent[a][-1])
    # a: 5 starts the count; 7, 8 and 11..13 are missing; b has none.
    assert g.lost == {"/t": 5} and g.total == 5
    assert g.publishers("/t") == {a: (5, 14), b: (1, 4)}


def test_sequence_gaps_late_sample_takes_one_back_and_unknown_is_ignored() -> None:
    g = d.SequenceGaps()
    for seq in (1, 2, 5):
        g.observe("/t", b"p", seq)
    assert g.lost["/t"] == 2
    assert g.observe("/t", b"p", 3) == -1 and g.lost["/t"] == 1
    assert g.observe("/t", None, 99) == 0 and g.observe("/t", b"p", None) == 0
    assert g.lost["/t"] == 1


def test_publisher_of_reads_rclpy_message_info() -> None:
    info = {"publication_sequence_number": 7, "publisher_gid": {"data": [1, 2, 3]}}
    assert d.publisher_of(info) == (bytes([1, 2, 3]), 7)
    assert d.publisher_of(None) == (None, None)
    assert d.publisher_of({"publication_sequence_number": 0}) == (None, None)
