# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The plant's record of what it applied (``applied_input``) is what ``deepc-ros kpi`` counts.

A relay (tests/relay.py) between controller and plant holds back the commands of every
``EVERY``-th step: in realtime it sends them later than the plant's ``command_deadline`` (the
plant rejects them as late and holds), in lockstep it drops them (the plant holds after
``command_timeout``). Either way the plant's summary ``held H`` equals the held steps kpi reads
from the bag, both > 0, every held-back step is held, and the recorded applied inputs are what
the plant integrated: the building stepped offline with them gives the recorded true
temperatures. Records that do not belong, written into a copy of the bag, are counted and
skipped and change no held step.
"""
from __future__ import annotations

import re
import signal
import sys
from pathlib import Path
from typing import Dict, List, Tuple

import numpy as np
import pytest
from lockstep import CONFIG, controller_args, plant_args, wait_exit
from rosutil import NodeProcess, Process, fresh_domain_id, ros_env, start_recorder

from deepc_ros.bags import kpi as bag_kpi
from deepc_ros.bags import recorded
from deepc_ros.bags.bagfile import BagReader, BagWriter
from deepc_ros.config import PlantConfig
from deepc_ros.ros import wire
from deepc_ros.sim.building import BuildingPlant

RELAY = Path(__file__).with_name("relay.py")
IDENT = 221  # the controller identifies over the whole run: it answers at once
EVERY = 10  # steps 9, 19, ... are held back by the relay
BUDGET_S = 120.0
# Realtime: 0.3 s per step; a command must reach the plant within 0.1 s of its step; the
# relay sends the held-back ones 0.18 s after they came, so after the deadline whatever the
# load (they came after the step was published). Whether one still comes before the tick
# (held past_deadline) or after it (held no_command) is the machine's load: the test accepts
# either and checks that the records and the plant's counts agree; which reason a command at
# which time gives is pinned with the plant's clock in hand (tests/test_plant_node.py).
RT_STEPS, RT_STEP_S, RT_DEADLINE_S, RT_DELAY_S = 60, 0.3, 0.1, 0.18
# Lockstep: a dropped command holds its step after 2 s.
LS_STEPS, LS_TIMEOUT_S = 40, 2.0


def run_with_relay(tmp: Path, n_steps: int, relay: List[str],
                   plant: List[str]) -> Tuple[Path, str, str]:
    """Run recorder, controller (commands on heating_power_raw), relay and plant.

    Returns the bag, the plant's stdout and the relay's.
    """
    env = ros_env(fresh_domain_id())
    bag = tmp / "bag"
    with start_recorder(bag, None, env, tmp, ["--params-file", str(CONFIG / "recorder.yaml")]) \
            as recorder, \
            Process([sys.executable, str(RELAY), str(EVERY), *relay], env=env, name="relay",
                    log_dir=tmp, budget_s=BUDGET_S) as relay_proc, \
            NodeProcess("deepc_ros.nodes.controller_node",
                        controller_args("-p", f"ident_steps:={IDENT}",
                                        "-r", f"{wire.HEATING_POWER}:=heating_power_raw"),
                        env, tmp, timeout=BUDGET_S) as controller, \
            NodeProcess("deepc_ros.nodes.plant_node",
                        plant_args("-p", f"n_steps:={n_steps}", "-p", "controller_name:=relay",
                                   "-p", "wait_for_nodes:=[recorder]", *plant),
                        env, tmp, timeout=BUDGET_S) as plant_proc:
        assert wait_exit(plant_proc, BUDGET_S) == 0, plant_proc.stderr
        assert controller.stop(signal.SIGINT, timeout=15) == 0, controller.stderr
        relay_proc.stop(signal.SIGINT, timeout=10)
        assert recorder.stop(signal.SIGINT, timeout=30) == 0, recorder.stderr
        return bag, plant_proc.stdout_path.read_text(), relay_proc.stdout_path.read_text()


def plant_held(out: str, n_steps: int, timing: str) -> int:
    """Return the held steps of the plant's summary line."""
    m = re.search(rf"finished {n_steps} of {n_steps} steps \({timing}\), held (\d+), ", out)
    assert m, out
    return int(m.group(1))


def applied_records(bag: Path) -> Dict[int, object]:
    """Return the bag's applied inputs by step (one per step)."""
    with BagReader(bag) as reader:
        got = {}
        for _, msg in reader.iter_decoded([wire.zone_topic(wire.APPLIED_INPUT)]):
            assert int(msg.step) not in got
            got[int(msg.step)] = msg
    return got


def check_bag(bag: Path, n_steps: int, held: int, tmp: Path) -> recorded.RecordedRun:
    """Check that kpi's held is the plant's and the records are what the building integrated."""
    run = recorded.read_run(bag)
    assert run.held_from == "applied_input"
    assert wire.zone_topic(wire.APPLIED_INPUT) not in run.skipped, run.skipped
    # (identification only: `deepc-ros kpi` has no closed loop to table, its figures are these)
    doc = bag_kpi.bag_kpis(run)
    assert doc["held_from"] == "applied_input"
    assert doc["steps"]["held"] == held == sum(run.held.values())
    records = applied_records(bag)
    assert sorted(records) == list(range(n_steps)) == sorted(run.applied)
    assert all(r.header.frame_id == "zone" and r.held == (r.reason != wire.APPLIED_COMMAND)
               for r in records.values())
    # An applied command is the controller's (its status' u); a held step keeps the last input.
    status = dict(zip((int(k) for k in run.k), run.u))
    for k, r in records.items():
        want = status[k] if not r.held else (records[k - 1].power_w if k else None)
        if want is not None:
            assert r.power_w == want, (k, r)
    # The building, stepped offline with the recorded inputs, shows the recorded temperatures.
    building = BuildingPlant(PlantConfig(), n_steps)
    y = []
    for k in range(n_steps):
        y.append(building.observe().y_true)
        building.step(records[k].power_w)
    np.testing.assert_array_equal(y, [run.y_true[k] for k in range(n_steps)])
    return run


def test_realtime_commands_past_the_deadline_are_held_and_counted_alike(tmp_path: Path) -> None:
    bag, out, relay_out = run_with_relay(
        tmp_path, RT_STEPS, ["delay", str(RT_DELAY_S)],
        ["-p", "timing:=realtime", "-p", f"seconds_per_step:={RT_STEP_S}",
         "-p", f"command_deadline:={RT_DEADLINE_S}"])
    held = plant_held(out, RT_STEPS, "realtime")
    run = check_bag(bag, RT_STEPS, held, tmp_path)
    held_back = [k for k in range(RT_STEPS) if k % EVERY == EVERY - 1]
    assert held >= len(held_back) > 0
    assert all(run.held[k] for k in held_back), {k: run.held[k] for k in held_back}
    reasons = [r.reason for r in applied_records(bag).values() if r.held]
    assert set(reasons) <= {wire.HELD_PAST_DEADLINE, wire.HELD_NO_COMMAND}
    # every step held past its deadline had its own command rejected as late (one each)
    late = re.search(r"by reason: [^)]*late (\d+)", out)
    assert late and int(late.group(1)) >= reasons.count(wire.HELD_PAST_DEADLINE), out
    # the relay sent every held-back command it took (all but, perhaps, the last step's, which
    # may come after the plant finished); each reached a plant that no longer waited for it
    relayed = re.search(r"delayed (\d+)", relay_out)
    assert relayed and len(held_back) - 1 <= int(relayed.group(1)) <= len(held_back), relay_out
    assert int(late.group(1)) >= int(relayed.group(1)) - 1, (out, relay_out)


@pytest.fixture(scope="module")
def lockstep_bag(tmp_path_factory: pytest.TempPathFactory) -> Tuple[Path, str]:
    """Run lockstep with a relay that drops the commands of steps 9, 19, 29, 39."""
    tmp = tmp_path_factory.mktemp("applied_lockstep")
    bag, out, _ = run_with_relay(tmp, LS_STEPS, ["drop"],
                                 ["-p", f"command_timeout:={LS_TIMEOUT_S}"])
    return bag, out


def test_lockstep_dropped_commands_are_held_and_counted_alike(
        lockstep_bag: Tuple[Path, str], tmp_path: Path) -> None:
    bag, out = lockstep_bag
    held = plant_held(out, LS_STEPS, "lockstep")
    run = check_bag(bag, LS_STEPS, held, tmp_path)
    dropped = [k for k in range(LS_STEPS) if k % EVERY == EVERY - 1]
    assert sorted(k for k, h in run.held.items() if h) == dropped  # 2 s: no answer is that slow
    assert {r.reason for r in applied_records(bag).values() if r.held} == {wire.HELD_NO_COMMAND}
    # Without the records, the inference from the publish times (lockstep: the plant publishes
    # the next step only after it applied or gave up on one) finds the same held steps but the
    # last: with no next step to tell, the dropped step 39 is taken as applied.
    inferred = recorded.read_run(strip_topic(bag, tmp_path / "no_applied", wire.APPLIED_INPUT))
    last = LS_STEPS - 1
    assert inferred.held_from == "publish_times"
    assert {k: h for k, h in inferred.held.items() if k != last} == \
        {k: h for k, h in run.held.items() if k != last}
    assert run.held[last] and not inferred.held[last]


def strip_topic(source: Path, folder: Path, name: str) -> Path:
    """Write a copy of a bag without one topic."""
    reader = BagReader(source)
    writer = BagWriter(folder)
    drop = wire.zone_topic(name)
    for topic, info in reader.topics.items():
        if topic != drop:
            writer.add_topic(topic, info.type, info.offered_qos_profiles,
                             info.type_description_hash)
    for m in reader.messages():
        if m.topic != drop:
            writer.write(m.topic, m.data, m.log_time_ns, m.publish_time_ns)
    writer.close()
    return folder


def test_records_that_do_not_belong_are_counted_and_skipped(
        lockstep_bag: Tuple[Path, str], tmp_path: Path) -> None:
    """Write records that are not the plant's into a copy of the bag: none is used.

    After every record of the plant: NaN power, a stamp not its step's, an unknown reason, a
    held flag that contradicts the reason, far ahead, an equal copy (duplicate), one that says
    the opposite with a power no step had (foreign); before the first, one for step 0 with that
    power (foreign: it does not fit the step's status). The held steps are the plant's.
    """
    from rclpy.serialization import deserialize_message, serialize_message

    from deepc_ros_interfaces.msg import AppliedInput

    bag, out = lockstep_bag
    clean = recorded.read_run(bag)
    assert sum(clean.held.values()) == plant_held(out, LS_STEPS, "lockstep") > 0
    odd = 0.123456789  # W: no step's input
    assert odd not in set(clean.applied.values()) | set(clean.u)
    reader = BagReader(bag)
    writer = BagWriter(tmp_path / "injected")
    topic = wire.zone_topic(wire.APPLIED_INPUT)
    for name, info in reader.topics.items():
        writer.add_topic(name, info.type, info.offered_qos_profiles, info.type_description_hash)

    def variant(data: bytes, **change: object) -> bytes:
        m = deserialize_message(data, AppliedInput)
        for key, value in change.items():
            if key == "sec":
                m.header.stamp.sec = int(value)
            else:
                setattr(m, key, value)
        return serialize_message(m)

    first = True
    for m in reader.messages():
        if m.topic == topic and first:
            first = False
            other = variant(m.data, power_w=odd, held=False, reason="command")
            writer.write(topic, other, m.log_time_ns - 1, m.publish_time_ns - 1)
        writer.write(m.topic, m.data, m.log_time_ns, m.publish_time_ns)
        if m.topic != topic:
            continue
        msg = reader.decode(m)
        k = int(msg.step)
        opposite = ({"held": False, "reason": "command", "power_w": odd} if msg.held
                    else {"held": True, "reason": "no_command", "power_w": odd})
        for i, data in enumerate((variant(m.data, power_w=float("nan")),
                                  variant(m.data, sec=(k + 1) * 600),
                                  variant(m.data, reason="because"),
                                  variant(m.data, held=not msg.held),
                                  variant(m.data, step=k + 1000, sec=(k + 1000) * 600),
                                  m.data,
                                  variant(m.data, **opposite)), 1):
            writer.write(topic, data, m.log_time_ns + i, m.publish_time_ns + i)
    writer.close()
    run = recorded.read_run(tmp_path / "injected")
    assert run.held == clean.held and run.applied == clean.applied
    n = LS_STEPS
    # (step 0's opposite, held, fits: the input held before step 0 is not in the bag)
    assert run.skipped == {topic: {"not_finite": n, "off_grid": n, "unknown_reason": 2 * n,
                                   "ahead": n, "duplicate": n + 1, "foreign": n}}, run.skipped
