# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""``set-method NAME [--node /controller] [--timeout S]``: switch a running controller's method.

Goes through the node's standard parameter services (``<node>/set_parameters``), exactly what
``ros2 param set /controller method NAME`` does on a ROS machine, so either works. Prints
``/controller: method = NAME`` and exits 0 when the node accepted it; prints the node's reason
and exits 1 when it rejected it; exits 2 when the node's services did not answer in time.

Run it with the same ``ROS_DOMAIN_ID`` and ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` as the
nodes.
"""
from __future__ import annotations

import argparse
import sys
import time
from typing import List, Optional

from deepc_ros.control import methods

PARAMETER = "method"


def parse_args(argv: Optional[List[str]]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="set-method", description="Change the method of a running controller node "
        "through its parameter services (like `ros2 param set /controller method NAME`).")
    parser.add_argument("name", help="a method of the table (" + ", ".join(methods.names())
                        + "; the node checks and may reject it)")
    parser.add_argument("--node", default="/controller",
                        help="fully qualified name of the controller node (default /controller)")
    parser.add_argument("--timeout", type=float, default=10.0,
                        help="seconds to wait for the node's parameter services (default 10)")
    return parser.parse_args(argv)


def main(argv: Optional[List[str]] = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    from deepc_ros.nodes.common import client_node

    # Discovery stays on this host unless the caller chose otherwise (docs/ros2_from_pip.md).
    with client_node("set_method") as (node, executor):
        client = AsyncParameterClient(node, args.node)
        deadline = time.monotonic() + args.timeout
        while not client.services_are_ready():
            if time.monotonic() > deadline:
                print(f"set-method: {args.node}: parameter services not available within "
                      f"{args.timeout:g} s (is the node running, same ROS_DOMAIN_ID?)",
                      file=sys.stderr)
                return 2
            executor.spin_once(timeout_sec=0.05)
        future = client.set_parameters([Parameter(PARAMETER, Parameter.Type.STRING, args.name)])
        executor.spin_until_future_complete(future,
                                            timeout_sec=max(0.1, deadline - time.monotonic()))
        if not future.done() or future.result() is None:
            print(f"set-method: {args.node}: no answer within {args.timeout:g} s", file=sys.stderr)
            return 2
        result = future.result().results[0]
        if not result.successful:
            print(f"set-method: {args.node} rejected method {args.name!r}: {result.reason}",
                  file=sys.stderr)
            return 1
        print(f"{args.node}: {PARAMETER} = {args.name}")
        return 0


if __name__ == "__main__":
    sys.exit(main())
