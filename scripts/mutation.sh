#!/usr/bin/env bash
# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
# Mutation score of the KPI and plant code (docs/testing.md, "Mutation score"): mutmut (pinned in
# requirements-dev.txt, configured in setup.cfg [mutmut]) mutates deepc_ros/metrics.py,
# deepc_ros/sim/building.py and the KPI functions of deepc_ros/bags/kpi.py (not its tables,
# plots and command line) and runs the fast test selection of setup.cfg against each mutant.
# Prints the score and every surviving mutant, writes them with their diffs to docs/mutation.md;
# exits 1 below the target.
#   bash scripts/mutation.sh [--target PERCENT] [--max-children N]
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/_venv.sh"
cd "$ROOT"
TARGET=90
CHILDREN=1
while [ $# -gt 0 ]; do
  case "$1" in
    --target) TARGET="$2"; shift 2 ;;
    --max-children) CHILDREN="$2"; shift 2 ;;
    *) echo "mutation.sh: unknown argument $1 (expected --target PERCENT, --max-children N)" >&2
       exit 2 ;;
  esac
done
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( (RANDOM % 100) + 1 ))}"
# The KPI functions of kpi.py: what the bag's figures are computed by.
KPI_FUNCTIONS=(segments _summarize input_bounds applied_power bag_kpis _closed_loop_samples
               _field_kpis _pooled zones_kpis)
PATTERNS=("deepc_ros.metrics.*" "deepc_ros.sim.building.*")
for f in "${KPI_FUNCTIONS[@]}"; do PATTERNS+=("deepc_ros.bags.kpi.x_${f}__mutmut_*"); done
rm -rf mutants
"$VENV/bin/mutmut" run --max-children "$CHILDREN" "${PATTERNS[@]}" >/dev/null
"$VENV/bin/python" tools/mutation_score.py --target "$TARGET" --markdown docs/mutation.md \
  "${PATTERNS[@]}"
