# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""What the ROS 2 nodes share: one import (``from deepc_ros.nodes import common as c``) of these.

* :mod:`~deepc_ros.nodes.qos` - the loop's QoS, stamps, forecast messages;
* :mod:`~deepc_ros.nodes.parameters` - node-params dataclasses as ROS parameters;
* :mod:`~deepc_ros.nodes.signals` - SIGINT/SIGTERM as a flag, waits a stop ends;
* :mod:`~deepc_ros.nodes.health` - the /diagnostics timer, quiet publisher events;
* :mod:`~deepc_ros.nodes.process` - client nodes, the DDS profile, start, teardown, shutdown.
"""
from __future__ import annotations

from deepc_ros.nodes.health import *  # noqa: F401,F403
from deepc_ros.nodes.parameters import *  # noqa: F401,F403
from deepc_ros.nodes.parameters import (explain_start_error, node_key_matches,  # noqa: F401
                                        node_params_files, origin_of, params_files)
from deepc_ros.nodes.process import *  # noqa: F401,F403
from deepc_ros.nodes.qos import *  # noqa: F401,F403
from deepc_ros.nodes.signals import *  # noqa: F401,F403
