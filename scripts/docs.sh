#!/usr/bin/env bash
# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
# The API reference: Sphinx + numpydoc over the docstrings (docs/api/*.rst), HTML into
# build/docs/html (not committed). Any warning fails the build.
#
#   bash scripts/docs.sh [OUT]        (default OUT: build/docs)
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/_venv.sh"
OUT="${1:-$ROOT/build/docs}"
python -m sphinx -q -W --keep-going -b html -d "$OUT/doctrees" "$ROOT/docs/api" "$OUT/html"
echo "[docs] $OUT/html/index.html"
