#!/usr/bin/env bash
# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
# Soak test: a lockstep run of recorder, controller and plant with seeded random faults (bad
# messages, dropped commands, one controller SIGKILL + restart, one recorder SIGTERM + restart
# into a new bag), then checks of every process, bag and command (tests/soak.py).
#
#   scripts/soak.sh [--days N] [--ident-steps N] [--seed S] [--out DIR] [--bad-rate R]
#                   [--drop-rate R] [--command-timeout S] [--schedule M,M,..]
#
# Defaults: 30 closed-loop days after a 720-step identification (5040 steps), seed 0, out
# out/soak-<timestamp>. Prints the result and writes DIR/soak.json; exits 0 if every check passed.
# DDS discovery stays on this host; ROS_DOMAIN_ID is fresh unless given.
set -euo pipefail
CALLER_PWD="$PWD"
source "$(dirname "${BASH_SOURCE[0]}")/_venv.sh"
cd "$ROOT"
ARGS=()
OUT=""
while [ $# -gt 0 ]; do
  case "$1" in
    --out) OUT="${2:?--out needs a value}"; shift 2 ;;
    -h|--help) sed -n '2,11p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) ARGS+=("$1"); shift ;;
  esac
done
OUT="${OUT:-$ROOT/out/soak-$(date +%Y%m%d-%H%M%S)}"
case "$OUT" in /*) ;; *) OUT="$CALLER_PWD/$OUT" ;; esac
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
GIVEN_DOMAIN="${ROS_DOMAIN_ID:-}"
for attempt in 1 2 3 4 5; do
  export ROS_DOMAIN_ID="${GIVEN_DOMAIN:-$(( $(od -An -N2 -tu2 /dev/urandom) % 100 + 1 ))}"
  echo "soak: ROS_DOMAIN_ID=$ROS_DOMAIN_ID, out $OUT"
  set +e
  "$VENV/bin/python" "$ROOT/tests/soak.py" --out "$OUT" "${ARGS[@]+"${ARGS[@]}"}"
  RC=$?
  set -e
  # 3: the domain is in use by other nodes and nothing was started: try another one
  if [ "$RC" -ne 3 ] || [ -n "$GIVEN_DOMAIN" ]; then exit "$RC"; fi
done
exit "$RC"
