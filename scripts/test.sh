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
# Two workers (pytest-xdist), a test module each at a time (module fixtures run once); every
# worker draws its own ROS domain ids (tools/process.py). --extended adds the long reference
# runs (docs/testing.md).
paths=(tests)
for arg in "$@"; do
  case "$arg" in tests/*|tests) paths=() ;; esac  # test paths given: only those
done
exec "$VENV/bin/python" -m pytest -q -n "${TEST_WORKERS:-2}" --dist loadfile --durations=40 "$@" \
  "${paths[@]}"
