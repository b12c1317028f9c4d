# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Several hosts: plants on host A, controllers and the recorder on host B.

The two hosts are two network namespaces made by this test and joined by a veth pair (one
private /30 link, nothing else): ``zones_node --role plants`` (2 zones) runs in A,
``zones_node --role controllers`` and one recorder run in B, as docs/deployment.md describes
for real hosts. The run must be exactly the in-process loop of each zone (``run_closed_loop``
with that zone's seeds and schedule, 1e-9), the recorder on B must hold every topic of both
sides, and the interface counters must show the loop's data crossing the veth link.

Discovery. Inside the namespaces the processes run with ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET``
and ``ROS_STATIC_PEERS=<the other end>``: that is the point of the test (LOCALHOST would keep
each side alone), and it is safe because a namespace's only interfaces are its own ``lo`` and
its end of the veth, whose other end lies in the other namespace; neither namespace has a
route beyond the /30 (both asserted). ``FASTDDS_BUILTIN_TRANSPORTS=UDPv4`` switches Fast DDS's
shared-memory transport off, so that every sample is a UDP datagram on an interface whose
counters we read: both namespaces share /dev/shm. (Without it, Fast DDS 3.2.3 still sent the
A <-> B samples over the veth in a try, since it tells the two namespaces apart as hosts, but
carried B's controller -> recorder samples through shared memory instead of B's lo.) The
``xml`` variant does the same with the Fast DDS XML profile of docs/deployment.md (UDPv4 only,
initial peers) and the range SYSTEM_DEFAULT, which in a namespace means its veth and lo. This
test process starts no rclpy context itself; every rclpy process outside the namespaces (other
tests) keeps LOCALHOST (tests/rosutil.py).

Needs root and iproute2 (``ip netns``); skipped with the reason otherwise. The namespaces (and
with them the veth pair) are deleted and every process started is killed in the fixture's
teardown, also on failure.
"""
from __future__ import annotations

import functools
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Iterator, List, Optional

import numpy as np
import pytest
from rosutil import fresh_domain_id, ros_env

from deepc_ros.bags.bagfile import BagReader
from deepc_ros.bags.recorded import read_run
from deepc_ros.config import STEPS_PER_DAY, PlantConfig
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.ros import wire
from deepc_ros.ros.zones import write_zones_params, zone_specs
from deepc_ros.sim.loop import run_closed_loop

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config"
ZONES = 2
IDENT = 221
N_STEPS = IDENT + STEPS_PER_DAY  # 365: identification + one closed-loop day
SUBNET = "10.231.0.{}/30"
PLANT_TOPICS = ("clock", "disturbance", "forecast", "zone_temperature_true", "zone_temperature",
                "applied_input")
CONTROLLER_TOPICS = ("heating_power", "reference", "planned_output", "planned_input", "status")
# The XML route of docs/deployment.md (keep the two identical): UDPv4 only, initial peers.
FASTDDS_PROFILE = """<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>udp_only</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="deepc_two_hosts" is_default_profile="true">
      <rtps>
        <userTransports><transport_id>udp_only</transport_id></userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <initialPeersList>
            <locator><udpv4><address>{this}</address></udpv4></locator>
            <locator><udpv4><address>{peer}</address></udpv4></locator>
          </initialPeersList>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
"""
RUN_BUDGET_S = 45.0  # plants started .. finished: measured 5-27 s on 2 cores under load


# -- the two "hosts" --------------------------------------------------------------------------

def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=check, timeout=10)


@dataclass
class Host:
    """One end of the link: a network namespace, its veth end and address."""

    netns: str
    veth: str
    address: str  # without the prefix length

    def links(self) -> Dict[str, dict]:
        """Every interface of the namespace with its counters (netlink stats64)."""
        out = _ip("-n", self.netns, "-s", "-j", "link", "show").stdout
        return {link["ifname"]: link for link in json.loads(out)}

    def counters(self) -> Dict[str, Dict[str, int]]:
        """``{ifname: {tx_bytes, tx_packets, rx_bytes, rx_packets}}``."""
        return {name: {f"{d}_{what}": int(link["stats64"][d][what])
                       for d in ("tx", "rx") for what in ("bytes", "packets")}
                for name, link in self.links().items()}

    def routes(self, family: str) -> List[dict]:
        """The main routing table (``-4`` / ``-6``); [] where the family is absent."""
        out = _ip("-n", self.netns, family, "-j", "route", "show", "table", "main", check=False)
        return json.loads(out.stdout or "[]") if out.returncode == 0 else []

    def env(self, domain_id: int, peer: "Host", discovery: str, tmp: Path) -> Dict[str, str]:
        """The environment of an rclpy process on this host: discovery over the link only.

        ``env``: the ROS variables (SUBNET, the peer as static peer, Fast DDS UDPv4 only);
        ``xml``: the Fast DDS XML profile of docs/deployment.md (UDPv4 only, this host and the
        peer as initial peers) with the range SYSTEM_DEFAULT, so that rmw leaves it alone.
        """
        env = ros_env(domain_id)  # LOCALHOST there: overridden for the namespace only
        env.pop("FASTDDS_DEFAULT_PROFILES_FILE", None)
        env.pop("FASTDDS_BUILTIN_TRANSPORTS", None)
        env.pop("RMW_FASTRTPS_USE_QOS_FROM_XML", None)
        if discovery == "env":
            env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"
            env["ROS_STATIC_PEERS"] = peer.address
            env["FASTDDS_BUILTIN_TRANSPORTS"] = "UDPv4"  # no shared memory past the link
        else:
            profile = tmp / f"fastdds_{self.netns}.xml"
            profile.write_text(FASTDDS_PROFILE.format(this=self.address, peer=peer.address))
            env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SYSTEM_DEFAULT"
            env["FASTDDS_DEFAULT_PROFILES_FILE"] = str(profile)
        return env


@dataclass
class TwoHosts:
    a: Host
    b: Host
    procs: List[subprocess.Popen] = field(default_factory=list)


def _netns_unavailable() -> Optional[str]:
    if not sys.platform.startswith("linux"):
        return "network namespaces need Linux"
    if os.geteuid() != 0:
        return "creating network namespaces needs root"
    if shutil.which("ip") is None:
        return "iproute2's `ip` is not installed"
    return None


def _make_hosts(tag: str) -> TwoHosts:
    a = Host(f"deepc7a{tag}", f"d7a{tag}", SUBNET.format(1).split("/")[0])
    b = Host(f"deepc7b{tag}", f"d7b{tag}", SUBNET.format(2).split("/")[0])
    for h in (a, b):
        _ip("netns", "add", h.netns)
        # IPv4 only: no IPv6 neighbour discovery / MLD packets in the counters.
        subprocess.run(["ip", "netns", "exec", h.netns, "sh", "-c",
                        "echo 1 > /proc/sys/net/ipv6/conf/all/disable_ipv6; "
                        "echo 1 > /proc/sys/net/ipv6/conf/default/disable_ipv6"],
                       check=False, capture_output=True, timeout=10)
    _ip("link", "add", a.veth, "type", "veth", "peer", "name", b.veth)
    for h, n in ((a, 1), (b, 2)):
        _ip("link", "set", h.veth, "netns", h.netns)
        _ip("-n", h.netns, "addr", "add", SUBNET.format(n), "dev", h.veth)
        _ip("-n", h.netns, "link", "set", "lo", "up")
        _ip("-n", h.netns, "link", "set", h.veth, "up")
    return TwoHosts(a, b)


def _teardown(hosts: TwoHosts) -> None:
    for proc in hosts.procs:
        if proc.poll() is None:
            try:
                os.killpg(proc.pid, signal.SIGKILL)  # its own session: the pid leads the group
            except ProcessLookupError:
                pass
            proc.wait(timeout=10)
    for h in (hosts.a, hosts.b):
        # Anything still inside our own namespace was started by this test: kill it by pid.
        pids = _ip("netns", "pids", h.netns, check=False).stdout.split()
        for pid in pids:
            try:
                os.kill(int(pid), signal.SIGKILL)
            except (ProcessLookupError, ValueError):
                pass
        _ip("netns", "delete", h.netns, check=False)  # takes its veth end (and the pair) along
    for h in (hosts.a, hosts.b):
        assert _ip("netns", "pids", h.netns, check=False).returncode != 0  # gone


@pytest.fixture
def two_hosts() -> Iterator[TwoHosts]:
    reason = _netns_unavailable()
    if reason:
        pytest.skip(reason)
    tag = f"{os.getpid() % 100000}{int(time.time() * 1000) % 100:02d}"
    try:
        hosts = _make_hosts(tag)
    except subprocess.CalledProcessError as exc:
        for name in (f"deepc7a{tag}", f"deepc7b{tag}"):
            _ip("netns", "delete", name, check=False)
        _ip("link", "delete", f"d7a{tag}", check=False)
        pytest.skip(f"cannot create network namespaces / veth ({' '.join(exc.cmd)}: "
                    f"{(exc.stderr or '').strip()})")
    try:
        yield hosts
    finally:
        _teardown(hosts)


def _start(hosts: TwoHosts, host: Host, env: Dict[str, str], log: Path, module: str,
           *args: str) -> subprocess.Popen:
    with open(log.with_suffix(".out"), "wb") as out, open(log.with_suffix(".err"), "wb") as err:
        proc = subprocess.Popen(["ip", "netns", "exec", host.netns, sys.executable, "-m", module,
                                 *args], env=env, cwd=ROOT, stdin=subprocess.DEVNULL,
                                stdout=out, stderr=err, start_new_session=True)
    hosts.procs.append(proc)  # `ip netns exec` execs the command: this pid is the node process
    return proc


def _wait(proc: subprocess.Popen, budget_s: float, what: str) -> int:
    try:
        return proc.wait(timeout=budget_s)
    except subprocess.TimeoutExpired:
        raise AssertionError(f"{what} still running after {budget_s:.0f} s") from None


def _stop(proc: subprocess.Popen, what: str) -> int:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    return _wait(proc, 20, what)


def _delta(after: Dict[str, Dict[str, int]], before: Dict[str, Dict[str, int]]
           ) -> Dict[str, Dict[str, int]]:
    return {name: {k: v - before.get(name, {}).get(k, 0) for k, v in c.items()}
            for name, c in after.items()}


def _host_counters() -> Dict[str, Dict[str, int]]:
    """This (the test's own) namespace's interfaces, for the report only."""
    out = _ip("-s", "-j", "link", "show").stdout
    return {link["ifname"]: {f"{d}_{w}": int(link["stats64"][d][w]) for d in ("tx", "rx")
                             for w in ("bytes", "packets")} for link in json.loads(out)}


@functools.lru_cache(maxsize=None)
def _reference(index: int) -> Any:
    """Zone ``index``'s loop in process: its seeds and schedule (computed once per session)."""
    from deepc_ros.nodes.controller_node import scheduled_method

    z = zone_specs(ZONES)[index - 1]
    plan = list(z.schedule)
    ref, _ = run_closed_loop(
        PlantConfig(seed=z.seed, zone=z.name),
        ControllerConfig(ident_steps=IDENT, excitation_seed=z.excitation_seed),
        N_STEPS - IDENT, schedule=lambda k: scheduled_method(plan, IDENT, k))
    return ref


# -- the test ---------------------------------------------------------------------------------

@pytest.mark.parametrize("discovery", ["env", "xml"])
def test_plants_on_host_a_controllers_and_recorder_on_host_b(two_hosts: TwoHosts, tmp_path: Path,
                                                             discovery: str) -> None:
    a, b = two_hosts.a, two_hosts.b
    # -- topology: each namespace has lo and its veth end, nothing else; the veth's other end
    # is the other namespace's; no route leaves the /30 (so nothing can reach the host's net).
    links_a, links_b = a.links(), b.links()
    assert sorted(links_a) == sorted(["lo", a.veth]), links_a.keys()
    assert sorted(links_b) == sorted(["lo", b.veth]), links_b.keys()
    assert links_a[a.veth]["link_index"] == links_b[b.veth]["ifindex"]
    assert links_b[b.veth]["link_index"] == links_a[a.veth]["ifindex"]
    for h in (a, b):
        routes = h.routes("-4")
        assert [(r["dst"], r["dev"]) for r in routes] == [("10.231.0.0/30", h.veth)], routes
        routes6 = h.routes("-6")  # none: IPv6 is off (else only link-local ones on the veth)
        assert all(r["dev"] == h.veth and r["dst"] != "default" for r in routes6), routes6

    domain = fresh_domain_id()
    env_a, env_b = a.env(domain, b, discovery, tmp_path), b.env(domain, a, discovery, tmp_path)
    specs = zone_specs(ZONES)
    zones_file = write_zones_params(tmp_path / "zones.yaml", specs)
    bag = tmp_path / "bag"
    logs = tmp_path / "logs"
    logs.mkdir()

    host_before = _host_counters()
    before_a, before_b = a.counters(), b.counters()
    t0 = time.monotonic()
    # Host B: the recorder and the controllers; host A: the plants (they wait for both).
    recorder = _start(two_hosts, b, env_b, logs / "recorder", "deepc_ros.nodes.recorder_node",
                      "--ros-args", "--params-file", str(CONFIG / "recorder.yaml"),
                      "-p", f"out:={bag}")
    controllers = _start(two_hosts, b, env_b, logs / "controllers", "deepc_ros.nodes.zones_node",
                         "--zones", str(ZONES), "--role", "controllers",
                         "--controller-params", str(CONFIG / "controller.yaml"),
                         "--zones-params", str(zones_file),
                         "--controller-set", f"ident_steps:={IDENT}")
    plants = _start(two_hosts, a, env_a, logs / "plants", "deepc_ros.nodes.zones_node",
                    "--zones", str(ZONES), "--role", "plants",
                    "--plant-params", str(CONFIG / "plant.yaml"),
                    "--zones-params", str(zones_file),
                    "--plant-set", f"n_steps:={N_STEPS}",
                    "--plant-set", "wait_for_nodes:=[recorder]",
                    "--plant-set", "command_timeout:=20.0", "--plant-set", "startup_timeout:=30.0")
    code = _wait(plants, RUN_BUDGET_S, "the plants (host A)")
    t_plants = time.monotonic() - t0
    # In this order: the controllers wait (5 s at most) until every subscriber, the recorder
    # too, acknowledged their last samples; a sample lost on the way is resent meanwhile.
    code_c = _stop(controllers, "the controllers (host B)")
    code_r = _stop(recorder, "the recorder (host B)")
    after_a, after_b = a.counters(), b.counters()
    host_after = _host_counters()

    plants_out = (logs / "plants.out").read_text()
    ctrl_out = (logs / "controllers.out").read_text()
    rec_err = (logs / "recorder.err").read_text()
    everything = "\n".join(f"--- {p.name}\n{p.read_text(errors='replace')[-3000:]}"
                           for p in sorted(logs.iterdir()))
    assert (code, code_c, code_r) == (0, 0, 0), everything
    assert "not every subscriber acknowledged" not in everything, everything

    # -- the plants finished every step with a timely command (0 held) -----------------------
    for z in specs:
        assert re.search(rf"^{z.name}/plant: finished {N_STEPS} of {N_STEPS} steps \(lockstep\), "
                         rf"held 0, stale commands 0, invalid commands 0", plants_out, re.M), \
            plants_out
        assert re.search(rf"^{z.name}/controller: {N_STEPS} steps .*bad messages 0, "
                         r"failed steps 0", ctrl_out, re.M), ctrl_out

    # -- the recorder on B holds both sides' topics of every zone, one message per step ------
    with BagReader(bag) as reader:
        counts = {t: info.message_count for t, info in reader.topics.items()}
        types = {t: info.type for t, info in reader.topics.items()}
        payload: Dict[str, int] = {}
        for m in reader.messages():
            payload[m.topic] = payload.get(m.topic, 0) + len(m.data)
    want = {f"{z.namespace}/{t}": N_STEPS for z in specs for t in PLANT_TOPICS + CONTROLLER_TOPICS}
    assert counts == want, counts
    # the typed messages crossed as such (the recorder on B learnt every type from A's offer)
    assert types == {wire.zone_topic(t, z.namespace): wire.TOPIC_TYPES[t]
                     for z in specs for t in wire.LOOP_TOPICS}, types
    total = sum(want.values())  # 2 zones x 11 topics x 365 steps
    assert f"total: received {total}, written {total}" in rec_err, rec_err

    # -- each zone is the in-process loop with its seeds and schedule: the link changes nothing
    for z in specs:
        ref = _reference(z.index)
        rec = read_run(bag, namespace=z.namespace)
        assert list(rec.k) == list(range(N_STEPS))
        np.testing.assert_allclose(rec.series(rec.y_true), ref.y_true, rtol=0, atol=1e-9)
        np.testing.assert_allclose(rec.u, ref.u, rtol=0, atol=1e-9)
        assert rec.method[IDENT:] == ref.method[IDENT:] == [z.schedule[0]] * STEPS_PER_DAY
        assert not any(rec.held.values())
    assert specs[0].schedule[0] != specs[1].schedule[0]  # the zones ran different methods

    # -- the traffic went over the veth link --------------------------------------------------
    da, db = _delta(after_a, before_a), _delta(after_b, before_b)
    va, vb = da[a.veth], db[b.veth]

    # What had to cross, from the bag (the samples as received on B, CDR as on the wire): A -> B
    # every plant-side sample to the recorder and clock, zone_temperature, forecast to the
    # controllers (another process on B: its own unicast port, its own datagrams); B -> A every
    # command to its plant (0 held: all arrived). Each delivery carries at least its payload.
    def cross(topics: tuple, per: Dict[str, int]) -> int:
        return sum(n for t, n in per.items() if t.rsplit("/", 1)[1] in topics)

    to_controllers = ("clock", "zone_temperature", "forecast")
    msgs_ab = cross(PLANT_TOPICS, counts) + cross(to_controllers, counts)
    bytes_ab = cross(PLANT_TOPICS, payload) + cross(to_controllers, payload)
    msgs_ba, bytes_ba = cross(("heating_power",), counts), cross(("heating_power",), payload)
    local_b = cross(CONTROLLER_TOPICS, payload)  # controllers -> recorder, both on B
    loop_s = re.search(r"steps in ([0-9.]+) s", plants_out)
    report = {
        "discovery": discovery, "domain": domain,
        "interfaces": {a.netns: sorted(links_a), b.netns: sorted(links_b)},
        "routes": {h.netns: [f"{r['dst']} dev {r['dev']}" for r in h.routes("-4") + h.routes("-6")]
                   for h in (a, b)},
        "seconds_plants": round(t_plants, 2),
        "seconds_loop": float(loop_s.group(1)) if loop_s else None,
        "seconds_total": round(time.monotonic() - t0, 2),
        "veth_a_to_b": {"bytes": va["tx_bytes"], "packets": va["tx_packets"]},
        "veth_b_to_a": {"bytes": vb["tx_bytes"], "packets": vb["tx_packets"]},
        "lo_a": {"bytes": da["lo"]["tx_bytes"], "packets": da["lo"]["tx_packets"]},
        "lo_b": {"bytes": db["lo"]["tx_bytes"], "packets": db["lo"]["tx_packets"]},
        "deliveries_a_to_b": msgs_ab, "payload_bytes_a_to_b": bytes_ab,
        "deliveries_b_to_a": msgs_ba, "payload_bytes_b_to_a": bytes_ba,
        "payload_bytes_controllers_to_recorder_on_b": local_b,
        "recorded_messages": sum(counts.values()),
        "host_interfaces_delta": _delta(host_after, host_before),  # reported, not asserted
    }
    print("two_hosts: " + json.dumps(report))
    (tmp_path / "two_hosts.json").write_text(json.dumps(report, indent=1))

    # A veth pair: what one end sends, the other receives (nothing else is on the link).
    assert va["tx_packets"] == vb["rx_packets"] and vb["tx_packets"] == va["rx_packets"], (va, vb)
    assert va["tx_bytes"] == vb["rx_bytes"] and vb["tx_bytes"] == va["rx_bytes"], (va, vb)
    # every plant topic to the recorder, and three of them to the controllers too
    per_step = len(PLANT_TOPICS) + len(to_controllers)
    assert (msgs_ab, msgs_ba) == (ZONES * N_STEPS * per_step, ZONES * N_STEPS)
    assert va["tx_bytes"] >= bytes_ab and vb["tx_bytes"] >= bytes_ba, report
    # Fast DDS sends each sample in its own datagram to each remote participant (synchronous
    # publication): at least one packet per cross-host delivery in each direction.
    assert va["tx_packets"] >= msgs_ab and vb["tx_packets"] >= msgs_ba, report
    # No shared memory on B either: the controllers' samples reached the recorder over B's lo.
    assert db["lo"]["tx_bytes"] >= local_b, report
