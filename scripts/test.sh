#!/usr/bin/env bash
# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
# The test command: creates/refreshes .venv from the pinned requirements, then runs pytest.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/_venv.sh"
cd "$ROOT"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
# A fresh domain id per run so parallel or left-over processes never cross-talk.
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( (RANDOM % 100) + 1 ))}"
exec "$VENV/bin/python" -m pytest -q --durations=15 "$@" tests
