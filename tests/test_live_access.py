# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""``deepc-ros live`` serves on 127.0.0.1 only, and only to clients of the Foxglove protocol.

One ``deepc-ros live --port 0`` for the module (no loop needed: the server's socket is what is
checked). Nothing here leaves the host: the other addresses tried are the host's own (another
loopback address, ``::1``, the addresses of its own interfaces), which the kernel delivers
locally.
"""
from __future__ import annotations

import asyncio
import errno
import fcntl
import json
import signal
import socket
import struct
import sys
from pathlib import Path
from typing import Iterator, List, Tuple

import pytest
import websockets
import websockets.exceptions
from rosutil import Process, fresh_domain_id, ros_env

from deepc_ros.nodes import live_node

SUBPROTOCOL = "foxglove.sdk.v1"  # what foxglove-sdk's server speaks (see tests/test_live.py)
BUDGET_S = 120.0
TIMEOUT_S = 30.0  # one generous bound per network operation: only a hung server reaches it


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Tuple[Process, int]]:
    log = tmp_path_factory.mktemp("live_access")
    proc = Process([sys.executable, "-m", "deepc_ros.cli", "live", "--port", "0"],
                   env=ros_env(fresh_domain_id()), name="live", log_dir=log, budget_s=BUDGET_S,
                   new_session=False)
    try:
        port = int(proc.wait_for_line(r"serving ws://127\.0\.0\.1:(\d+)", 60.0,
                                      stream="stdout").group(1))
        yield proc, port
        assert proc.stop(signal.SIGINT, timeout=15) == 0, proc.stderr
    finally:
        proc.stop(signal.SIGKILL, timeout=5)


def _listening(port: int) -> List[str]:
    """The local addresses of the host's listening TCP sockets on ``port`` (/proc/net/tcp, tcp6)."""
    found = []
    for table, family in (("/proc/net/tcp", socket.AF_INET), ("/proc/net/tcp6", socket.AF_INET6)):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except FileNotFoundError:  # a kernel without IPv6
            continue
        for line in lines:
            fields = line.split()
            address, port_hex = fields[1].rsplit(":", 1)
            if int(port_hex, 16) != port or fields[3] != "0A":  # 0A: LISTEN
                continue
            raw = bytes.fromhex(address)
            # the kernel prints each 32-bit word in host (little-endian) byte order
            raw = b"".join(raw[i:i + 4][::-1] for i in range(0, len(raw), 4))
            found.append(socket.inet_ntop(family, raw))
    return found


def _interface_addresses() -> List[str]:
    """The IPv4 addresses of the host's own interfaces other than 127.0.0.1 (SIOCGIFADDR)."""
    out = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for _, name in socket.if_nameindex():
            try:
                packed = fcntl.ioctl(s.fileno(), 0x8915,  # SIOCGIFADDR
                                     struct.pack("256s", name[:15].encode()))
            except OSError:  # an interface without an IPv4 address
                continue
            addr = socket.inet_ntoa(packed[20:24])
            if addr != live_node.HOST:
                out.append(addr)
    return out


def test_the_server_socket_is_bound_to_127_0_0_1_only(live: Tuple[Process, int]) -> None:
    _, port = live
    assert _listening(port) == [live_node.HOST]


@pytest.mark.parametrize("where", ["another loopback address", "IPv6 loopback",
                                   "the host's own interface addresses"])
def test_the_server_is_not_reachable_on_another_local_address(live: Tuple[Process, int],
                                                              where: str) -> None:
    """127.0.0.2 (all of 127/8 is this host's loopback), ::1, and each interface's address."""
    _, port = live
    with socket.create_connection((live_node.HOST, port), timeout=TIMEOUT_S):
        pass  # reachable where it should be
    family, addresses = {"another loopback address": (socket.AF_INET, ["127.0.0.2"]),
                         "IPv6 loopback": (socket.AF_INET6, ["::1"]),
                         "the host's own interface addresses": (socket.AF_INET,
                                                                _interface_addresses())}[where]
    if where == "IPv6 loopback" and not socket.has_ipv6:
        addresses = []
    for addr in addresses:
        with socket.socket(family, socket.SOCK_STREAM) as s:
            s.settimeout(TIMEOUT_S)
            code = s.connect_ex((addr, port))
        # refused (or, for ::1 on a host without an IPv6 loopback, not available)
        assert code in (errno.ECONNREFUSED, errno.EADDRNOTAVAIL, errno.ENETUNREACH), \
            f"{addr}:{port}: connect returned {errno.errorcode.get(code, code)}; expected refused"


async def _handshake(port: int, subprotocols: List[str] | None) -> str:
    """Connect, return the server's first text message's op (or raise the handshake's error)."""
    async with websockets.connect(f"ws://{live_node.HOST}:{port}", subprotocols=subprotocols,
                                  open_timeout=TIMEOUT_S) as ws:
        assert ws.subprotocol == SUBPROTOCOL
        first = await asyncio.wait_for(ws.recv(), timeout=TIMEOUT_S)
        return json.loads(first)["op"]


@pytest.mark.parametrize("subprotocols", [None, ["foxglove.websocket.v1"], ["chat"]],
                         ids=["none", "former name", "another protocol"])
def test_a_client_without_the_foxglove_subprotocol_is_refused(live: Tuple[Process, int],
                                                              subprotocols) -> None:
    """The handshake fails (HTTP error status); a Foxglove client is served after it."""
    _, port = live
    with pytest.raises(websockets.exceptions.InvalidStatus) as exc:
        asyncio.run(_handshake(port, subprotocols))
    assert 400 <= exc.value.response.status_code < 500, exc.value.response
    assert asyncio.run(_handshake(port, [SUBPROTOCOL])) == "serverInfo"
