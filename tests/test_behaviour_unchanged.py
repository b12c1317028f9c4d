# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The default demo's bag and the default study's KPIs are what they were.

The digests: tests/behaviour_digest.py.

The committed digests were taken before the package was reorganised; a change of layout must
leave every message payload and every KPI bit for bit as it was.
"""
from __future__ import annotations

import json
from pathlib import Path

from behaviour_digest import DIGESTS, compute


def test_demo_bag_and_study_kpis_equal_the_committed_digests(tmp_path: Path) -> None:
    want = json.loads(DIGESTS.read_text())
    got = compute(tmp_path)
    assert got["demo_bag"] == want["demo_bag"]
    assert got["study_kpi_json"] == want["study_kpi_json"]
