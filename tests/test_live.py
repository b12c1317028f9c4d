# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""``deepc-ros live``: the running loop's topics over the Foxglove WebSocket protocol.

A lockstep loop (controller + plant processes) runs while ``deepc-ros live --port 0`` serves it; a
WebSocket client (subprotocol ``foxglove.sdk.v1``: the foxglove-sdk server's name for the protocol
formerly offered as ``foxglove.websocket.v1``, same messages) reads the advertised channels,
subscribes to ``/heating_power`` and ``/status`` before the plant starts, and decodes the binary
message frames (opcode 0x01, subscription id uint32 LE, log time uint64 LE, CDR payload) with
mcap_ros2's dynamic decoder built from the advertised schema text alone, as Foxglove does.
"""
from __future__ import annotations

import asyncio
import json
import re
import signal
import struct
import sys
from pathlib import Path
from typing import Any, Dict, List

import pytest
import websockets  # pinned in requirements-dev.txt: missing, the module fails
from lockstep import controller_args, plant_args, wait_exit
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory
from rosutil import NodeProcess, Process, fresh_domain_id, ros_env

from deepc_ros.nodes import live_node
from deepc_ros.ros import interfaces, wire

IDENT, CONTROL = 240, 6
N_STEPS = IDENT + CONTROL
SUBPROTOCOL = "foxglove.sdk.v1"  # foxglove-sdk refuses the former name foxglove.websocket.v1
WATCHED = ("/heating_power", "/status")
#: Subscribed last, with WATCHED: the controller publishes it every second from its start, so its
#: first frame shows that the server has taken the subscriptions before the plant starts.
TOKEN = "/" + live_node.DIAGNOSTICS
BUDGET_S = 120.0


def _decoder(channel: Dict[str, Any]) -> Any:
    """A decoder of one advertised channel's payloads, from its schema text only."""
    schema = Schema(id=channel["id"], name=channel["schemaName"],
                    encoding=channel["schemaEncoding"], data=channel["schema"].encode())
    decode = DecoderFactory().decoder_for(channel["encoding"], schema)
    assert decode is not None, channel
    return decode


async def _watch(url: str, start_plant, plant_done) -> Dict[str, Any]:
    """Connect, subscribe to WATCHED once advertised, start the plant, collect the frames."""
    channels: Dict[str, Dict[str, Any]] = {}
    frames: Dict[int, List[bytes]] = {}
    sub_ids: Dict[int, str] = {}
    async with websockets.connect(url, subprotocols=[SUBPROTOCOL], max_size=None) as ws:
        assert ws.subprotocol == SUBPROTOCOL

        async def receive_until(done, limit_s: float) -> None:
            loop = asyncio.get_running_loop()
            deadline = loop.time() + limit_s
            while not done():
                assert loop.time() < deadline, \
                    f"gave up after {limit_s} s; channels {sorted(channels)}, frames " \
                    f"{ {sub_ids[i]: len(f) for i, f in frames.items()} }"
                try:
                    raw = await asyncio.wait_for(ws.recv(), timeout=0.5)
                except asyncio.TimeoutError:
                    continue
                if isinstance(raw, bytes):
                    assert raw[0] == 0x01, (f"binary opcode {raw[0]:#x}: expected 0x01 "
                                            "(message data)")
                    sub_id, = struct.unpack_from("<I", raw, 1)
                    frames.setdefault(sub_id, []).append(raw)
                    continue
                op = json.loads(raw)
                if op["op"] == "advertise":
                    channels.update({c["topic"]: c for c in op["channels"]})
                unknown = re.fullmatch(r"Unknown channel ID: (\d+)", op.get("message", ""))
                if op["op"] == "status" and unknown:
                    # The SDK may advertise a channel a moment before it accepts subscriptions
                    # to it: subscribe again, as often as it says so.
                    await subscribe([t for t in (*WATCHED, TOKEN)
                                     if channels[t]["id"] == int(unknown.group(1))])

        async def subscribe(topics: List[str]) -> None:
            subs = [{"id": len(sub_ids) + 1 + i, "channelId": channels[t]["id"]}
                    for i, t in enumerate(topics)]
            sub_ids.update({s["id"]: t for s, t in zip(subs, topics)})
            await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

        def got(topic: str) -> bool:
            return any(frames.get(i) for i, t in sub_ids.items() if t == topic)

        await receive_until(lambda: all(t in channels for t in (*WATCHED, TOKEN)), BUDGET_S / 2)
        await subscribe([*WATCHED, TOKEN])  # one request, in this order
        # The server has registered the subscriptions: a frame of the last one came.
        await receive_until(lambda: got(TOKEN), BUDGET_S / 2)
        start_plant()

        await receive_until(lambda: plant_done() and all(got(t) for t in WATCHED), BUDGET_S)
    by_topic: Dict[str, List[bytes]] = {}
    for i, f in sorted(frames.items()):
        by_topic.setdefault(sub_ids[i], []).extend(f)
    return {"channels": channels, "frames": by_topic}


def test_live_view_serves_the_loop_to_a_foxglove_websocket_client(tmp_path: Path) -> None:
    env = ros_env(fresh_domain_id())
    live = Process([sys.executable, "-m", "deepc_ros.cli", "live", "--port", "0"], env=env,
                   name="live", log_dir=tmp_path, budget_s=BUDGET_S * 2, new_session=False)
    plant: List[NodeProcess] = []
    try:
        port = int(live.wait_for_line(r"serving ws://127\.0\.0\.1:(\d+)", 60.0,
                                      stream="stdout").group(1))
        with NodeProcess("deepc_ros.nodes.controller_node",
                         controller_args("-p", f"ident_steps:={IDENT}", "-p", "method:=op"),
                         env, tmp_path, timeout=BUDGET_S * 2) as controller:
            def start_plant() -> None:
                plant.append(NodeProcess("deepc_ros.nodes.plant_node",
                                         plant_args("-p", f"n_steps:={N_STEPS}"), env, tmp_path,
                                         timeout=BUDGET_S))

            seen = asyncio.run(_watch(f"ws://127.0.0.1:{port}", start_plant,
                                      lambda: bool(plant) and plant[0].proc.poll() is not None))
            assert wait_exit(plant[0], BUDGET_S) == 0, plant[0].stderr
            assert controller.stop(signal.SIGINT, timeout=15) == 0, controller.stderr
        assert live.stop(signal.SIGINT, timeout=15) == 0, live.stderr
    finally:
        for p in plant:
            p.stop(signal.SIGKILL, timeout=5)
        live.stop(signal.SIGKILL, timeout=5)
    assert re.search(r"live: \d+ messages on \d+ channels", live.stdout), live.stdout

    channels = seen["channels"]
    # Only the loop's topics are served, each with the loop's type and the bag's schema text.
    diagnostics = "/" + live_node.DIAGNOSTICS  # served whatever its type, when the loop has one
    assert set(WATCHED) <= set(channels) <= \
        {"/" + t.lstrip("/") for t in wire.TOPIC_TYPES} | {diagnostics}
    for topic, ch in channels.items():
        if topic == diagnostics:
            continue
        type_name = wire.TOPIC_TYPES[wire.CLOCK if topic == wire.CLOCK else wire.base_name(topic)]
        assert (ch["schemaName"], ch["schemaEncoding"], ch["encoding"]) == \
            (type_name, "ros2msg", "cdr"), ch
    for topic, message in (("/heating_power", "HeatingCommand"), ("/status", "ControllerStatus")):
        assert channels[topic]["schema"] == interfaces.schema(message)[1]

    steps = {}
    for topic in WATCHED:
        decode = _decoder(channels[topic])
        decoded = [decode(frame[1 + 4 + 8:]) for frame in seen["frames"][topic]]
        assert decoded, topic
        steps[topic] = [int(m.step) for m in decoded]
        # Steps of this run, in the order the controller published them.
        assert all(0 <= k < N_STEPS for k in steps[topic]), (topic, steps[topic])
        assert steps[topic] == sorted(set(steps[topic])), (topic, steps[topic])
        for m in decoded:
            assert (m.header.stamp.sec, m.header.stamp.nanosec) == wire.step_stamp(m.step)
    status = _decoder(channels["/status"])(seen["frames"]["/status"][-1][13:])
    assert status.method == "op" and status.phase in (wire.PHASE_IDENTIFICATION, wire.PHASE_CONTROL)


@pytest.mark.parametrize("topic, types, namespaces, expected", [
    ("/heating_power", [wire.TOPIC_TYPES["heating_power"]], [], wire.TOPIC_TYPES["heating_power"]),
    ("/zone_02/status", [wire.TOPIC_TYPES["status"]], [], wire.TOPIC_TYPES["status"]),
    ("/zone_02/status", [wire.TOPIC_TYPES["status"]], ["/zone_03"], None),
    ("/zone_03/status", [wire.TOPIC_TYPES["status"]], ["/zone_03"], wire.TOPIC_TYPES["status"]),
    ("/zone_03/clock", [wire.TOPIC_TYPES[wire.CLOCK]], ["/zone_03"], wire.TOPIC_TYPES[wire.CLOCK]),
    ("/clock", [wire.TOPIC_TYPES[wire.CLOCK]], ["/zone_03"], wire.TOPIC_TYPES[wire.CLOCK]),
    # a foreign type beside the loop's: the loop's; only a foreign type: not served
    ("/heating_power", ["std_msgs/msg/Float64", wire.TOPIC_TYPES["heating_power"]], [],
     wire.TOPIC_TYPES["heating_power"]),
    ("/heating_power", ["std_msgs/msg/Float64"], [], None),
    ("/diagnostics", ["diagnostic_msgs/msg/DiagnosticArray"], ["/zone_03"],
     "diagnostic_msgs/msg/DiagnosticArray"),
    ("/zone_03/diagnostics", ["diagnostic_msgs/msg/DiagnosticArray"], ["/zone_03"],
     "diagnostic_msgs/msg/DiagnosticArray"),
    ("/zone_02/diagnostics", ["diagnostic_msgs/msg/DiagnosticArray"], ["/zone_03"], None),
    ("/rosout", ["rcl_interfaces/msg/Log"], [], None),
    ("/zone_02/other", ["std_msgs/msg/String"], [], None),
])
def test_wanted_type_selects_the_loop_topics(topic: str, types: List[str], namespaces: List[str],
                                             expected: Any) -> None:
    assert live_node.wanted_type(topic, types, namespaces) == expected


@pytest.mark.parametrize("argv, message", [
    (["--port", "70000"], "expected a TCP port 0..65535"),
    (["--port", "x"], "expected a TCP port 0..65535"),
    (["--namespace", "/zone 2"], "expected a ROS namespace"),
    (["--namespace", "/2zone"], "expected a ROS namespace"),
    (["--discovery-period", "0"], "expected a positive number of seconds"),
])
def test_bad_arguments_are_refused_naming_the_value(argv: List[str], message: str,
                                                    capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(SystemExit) as exc:
        live_node.parse_args(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert message in err and repr(argv[1]) in err, err


def test_namespaces_are_made_absolute() -> None:
    assert live_node.parse_args(["--namespace", "zone_02", "--namespace", "/zone_03/"]).namespace \
        == ["/zone_02", "/zone_03"]
    assert live_node.parse_args([]).port == live_node.DEFAULT_PORT == 8765
