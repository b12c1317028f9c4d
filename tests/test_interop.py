# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The lockstep run's bag read by an independent rosbag2 implementation, and its KPIs recomputed.

``rosbags`` (a pure-Python rosbag2 reader, a test-only dependency) opens the bag folder through its
metadata.yaml and decodes the CDR payloads with its own type store for ROS 2 Kilted, which does not
know the package's own messages (deepc_ros_interfaces): it learns them from the definitions embedded
in the bag (``get_types_from_msg``), as any reader without the interface package would. It must see
the same topics, counts and values as the project's BagReader. From those decoded messages the
closed loop's KPIs are recomputed here with plain numpy and compared with what ``deepc-ros kpi
--json`` reports.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Dict, List

import numpy as np
import pytest
from lockstep import IDENT, N_STEPS, LockstepRun
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from deepc_ros.bags import kpi as bag_kpi
from deepc_ros.bags.bagfile import BagReader

NS_PER_STEP = 600 * 10**9
SETTLE_STEPS = 3 * 6  # deepc-ros kpi's default: the first 3 h (6 steps of 600 s an hour)


def rosbags_messages(bag: Path) -> Dict[str, List]:
    """Topic -> [(log time, decoded message)] in rosbags' order, through rosbags alone."""
    store = get_typestore(Stores.ROS2_KILTED)
    out: Dict[str, List] = {}
    with Reader(bag) as reader:
        for conn in reader.connections:
            if conn.msgtype not in store.types:  # ours: from the bag's embedded definition
                assert conn.msgdef.data.startswith("# "), conn.msgtype
                types = get_types_from_msg(conn.msgdef.data, conn.msgtype)
                store.register({name: t for name, t in types.items()
                                if name not in store.types})
        for conn, t, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t, store.deserialize_cdr(raw, conn.msgtype)))
    return out


@pytest.fixture(scope="module")
def decoded(lockstep_run: LockstepRun) -> Dict[str, List]:
    return rosbags_messages(lockstep_run.bag)


def test_rosbags_opens_the_bag_with_the_same_topics_counts_and_qos(
        lockstep_run: LockstepRun) -> None:
    ours = BagReader(lockstep_run.bag)
    with Reader(lockstep_run.bag) as reader:
        assert reader.ros_distro == "kilted" and not reader.compression_format
        theirs = {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}
        assert theirs == {t: (i.type, i.message_count) for t, i in ours.topics.items()}
        assert all(count == N_STEPS for _, count in theirs.values())
        assert reader.message_count == ours.message_count
        for conn in reader.connections:
            offered = conn.ext.offered_qos_profiles
            ours_qos = ours.topics[conn.topic].qos_profiles()
            assert [q.reliability.name.lower() for q in offered] == \
                [q["reliability"] for q in ours_qos], conn.topic
            assert [q.durability.name.lower() for q in offered] == \
                [q["durability"] for q in ours_qos], conn.topic


def test_rosbags_decodes_the_same_values(lockstep_run: LockstepRun,
                                         decoded: Dict[str, List]) -> None:
    ours = BagReader(lockstep_run.bag)
    for topic in ("/heating_power", "/zone_temperature", "/zone_temperature_true", "/status"):
        mine = [(m.log_time_ns, ours.decode(m)) for m in ours.messages([topic])]
        theirs = decoded[topic]
        assert [t for t, _ in theirs] == [t for t, _ in mine], topic
        if topic == "/heating_power":
            assert [(m.step, m.power_w, m.header.frame_id) for _, m in theirs] == \
                [(m.step, m.power_w, m.header.frame_id) for _, m in mine], topic
        elif topic == "/status":
            for (_, a), (_, b) in zip(theirs, mine, strict=True):
                for name in ("step", "phase", "method", "u_w", "reference_degc", "solve_ms",
                             "osqp_status", "iterations", "fallback", "bad_messages",
                             "nonfinite_commands"):
                    assert getattr(a, name) == getattr(b, name), (topic, name)
        else:
            assert [m.temperature for _, m in theirs] == [m.temperature for _, m in mine]
            stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in theirs]
            # one sample per step on the 600 s grid, k = 0 .. N_STEPS - 1
            assert stamps == [k * NS_PER_STEP for k in range(N_STEPS)], topic


def test_kpi_json_equals_numpy_recomputation_from_the_decoded_messages(
        lockstep_run: LockstepRun, decoded: Dict[str, List], tmp_path: Path) -> None:
    """The KPIs written out with numpy from rosbags' decoding; deepc-ros kpi must report the same.

    RMSE = sqrt(mean((y - r)^2)), smoothness = lag-1 sample autocorrelation of u (both after the
    settle steps), solve-time median / p95 / max over all closed-loop steps.
    """
    assert bag_kpi.main([str(lockstep_run.bag), "--json", str(tmp_path / "kpi.json")]) == 0
    got = json.loads((tmp_path / "kpi.json").read_text())["closed_loop"]

    status = {}
    for _, m in decoded["/status"]:
        status[int(m.step)] = {"phase": m.phase, "reference": m.reference_degc, "u": m.u_w,
                               "solve_ms": m.solve_ms, "fallback": m.fallback}
    temp = {topic: {(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec) // NS_PER_STEP:
                    m.temperature for _, m in decoded[topic]}
            for topic in ("/zone_temperature_true", "/zone_temperature")}
    ks = sorted(k for k, s in status.items() if s["phase"] == "control")
    assert ks == list(range(IDENT, N_STEPS))
    y = np.array([temp["/zone_temperature_true"][k] for k in ks])
    ym = np.array([temp["/zone_temperature"][k] for k in ks])
    r = np.array([status[k]["reference"] for k in ks])
    u = np.array([status[k]["u"] for k in ks])
    solve = np.array([status[k]["solve_ms"] for k in ks])
    ev = slice(SETTLE_STEPS, None)
    want_rmse = np.sqrt(np.mean((y[ev] - r[ev]) ** 2))
    want_rmse_meas = np.sqrt(np.mean((ym[ev] - r[ev]) ** 2))
    d = u[ev] - u[ev].mean()
    want_smooth = np.sum(d[:-1] * d[1:]) / np.sum(d * d)
    assert got["rmse"] == pytest.approx(want_rmse, rel=1e-12)
    assert got["rmse_measured"] == pytest.approx(want_rmse_meas, rel=1e-12)
    assert got["smoothness"] == pytest.approx(want_smooth, rel=1e-12)
    assert got["solve_ms_median"] == pytest.approx(np.percentile(solve, 50), rel=1e-12)
    assert got["solve_ms_p95"] == pytest.approx(np.percentile(solve, 95), rel=1e-12)
    assert got["solve_ms_max"] == pytest.approx(solve.max(), rel=1e-12)
    assert got["fallbacks"] == sum(bool(status[k]["fallback"]) for k in ks)
    assert (got["steps"], got["evaluated_steps"]) == (len(ks), len(ks) - SETTLE_STEPS)
    # the recomputed figures are not degenerate: a 1 % error is far outside rel=1e-12
    assert 0 < want_rmse and 0 < want_smooth < 1
