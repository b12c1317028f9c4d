#!/usr/bin/env bash
# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
# The benchmark: per-step controller time (condensed vs lifted), cvxpy baselines, the
# sweep over the identification length T, the default study's wall time, the ROS 2 lockstep loop
# with the recorder, and peak memory; and the scaling over N zones (separate processes vs
# one composed process). Writes bench/results.json and bench/results.md.
#
#   scripts/bench.sh [--quick] [--out DIR] [--sections steps,baseline,t_sweep,study,ros,scaling]
#                    [--reps N] [--scaling-zones 1,2,4,8,16] [--scaling-reps N]
#
#   --quick     smoke run (2 repetitions, short loops; ~2 minutes; scaling: N = 1, 2 only, one
#               run each): checks that every figure is produced, not the figures of record
#               (tests/test_bench.py runs it)
#   --out DIR   where results.json and results.md go (default bench/)
#   --sections  a subset; the other sections of an existing results.json are kept (merged)
#   --scaling-zones, --scaling-steps, --scaling-reps
#               the zone counts, closed-loop steps per zone, runs per (N, layout) for N <= 4, and
#               the N also run with the EventsExecutor (see --help)
#   --help      every option (step counts of each section)
#
# Creates or refreshes .venv (scripts/_venv.sh), then installs the benchmark's own extra
# dependencies (cvxpy and the profilers, requirements-bench.txt; never needed by the product)
# constrained by requirements.txt, so the product's pinned versions stay. The full run takes
# about 8 minutes on the 2-core machines, plus ~8 for the scaling section; its ROS 2 processes
# keep DDS discovery on this host (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST), each run with a
# fresh ROS_DOMAIN_ID.
set -euo pipefail
CALLER_PWD="$PWD"
source "$(dirname "${BASH_SOURCE[0]}")/_venv.sh"
cd "$ROOT"
BENCH_STAMP="$VENV/.deepc_ros_bench_stamp"
BENCH_WANT="$(cat "$ROOT/requirements-bench.txt" "$ROOT/requirements.txt" | sha256sum | cut -d' ' -f1)"
if [ ! -f "$BENCH_STAMP" ] || [ "$(cat "$BENCH_STAMP")" != "$BENCH_WANT" ]; then
  echo "[bench] installing requirements-bench.txt" >&2
  "$VENV/bin/python" -m pip install --disable-pip-version-check -q \
    -r "$ROOT/requirements-bench.txt" -c "$ROOT/requirements.txt"
  echo "$BENCH_WANT" > "$BENCH_STAMP"
fi
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export MPLBACKEND=Agg
ARGS=()
while [ $# -gt 0 ]; do
  case "$1" in
    --out) ARGS+=("--out" "$(cd "$CALLER_PWD" && mkdir -p "${2:?--out needs a value}" && cd "$2" && pwd)"); shift 2 ;;
    --out=*) d="${1#--out=}"; ARGS+=("--out" "$(cd "$CALLER_PWD" && mkdir -p "$d" && cd "$d" && pwd)"); shift ;;
    *) ARGS+=("$1"); shift ;;
  esac
done
exec "$VENV/bin/python" -m bench "${ARGS[@]}"
