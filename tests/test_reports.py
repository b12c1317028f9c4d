# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The committed reports are what their builders make of the committed results.

docs/montecarlo/report.md, docs/study/report.md and bench/results.md are each rendered again from
the JSON committed beside them (kpi.json, results.json) and compared byte for byte, so a change to a
builder that alters a report fails here until the report is regenerated with the project's own
command (``deepc-ros study --seeds N ...``, ``deepc-ros study``, ``scripts/bench.sh``). Also the
shared Markdown blocks of deepc_ros.studies.markdown.
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest

from deepc_ros.studies.markdown import heading, image, join, md_table, paragraph

ROOT = Path(__file__).resolve().parents[1]


def _nulls_to_nan(o: Any) -> Any:
    """Undo the Monte-Carlo kpi.json's one lossy step: NaN and infinities were written as null."""
    if isinstance(o, dict):
        return {k: _nulls_to_nan(v) for k, v in o.items()}
    if isinstance(o, list):
        return [_nulls_to_nan(v) for v in o]
    return math.nan if o is None else o


def test_montecarlo_report_matches_committed_kpi_json():
    from deepc_ros.studies.montecarlo_report import FIGURE_FILES, report

    folder = ROOT / "docs" / "montecarlo"
    result = _nulls_to_nan(json.loads((folder / "kpi.json").read_text()))
    # figures() writes a figure only when its runs are
    # present; the committed PNGs are the ones it wrote
    figs = {key: name for key, name in FIGURE_FILES.items() if (folder / name).exists()}
    assert figs, f"no figure of {sorted(FIGURE_FILES.values())} in {folder}"
    assert report(result, figs) == (folder / "report.md").read_text()


def test_study_report_matches_committed_kpi_json():
    from deepc_ros.studies.plots import study_figure_files
    from deepc_ros.studies.study import report

    folder = ROOT / "docs" / "study"
    result = json.loads((folder / "kpi.json").read_text())
    figs = study_figure_files(list(result["scenarios"]))
    assert all((folder / name).exists() for name in figs.values()), figs
    assert report(result, figs) == (folder / "report.md").read_text()


def test_bench_results_md_matches_committed_results_json():
    from bench.report import markdown

    res = json.loads((ROOT / "bench" / "results.json").read_text())
    assert markdown(res) == (ROOT / "bench" / "results.md").read_text()


def test_md_table_header_separator_rows():
    lines = md_table(("a", "b c"), [[1, ""], ["x", 2.5]])
    assert lines == ["| a | b c |", "|---|---|", "| 1 |  |", "| x | 2.5 |"]
    assert md_table(["only"], []) == ["| only |", "|---|"]


def test_md_table_without_columns_is_an_error():
    with pytest.raises(ValueError, match="no column"):
        md_table([], [[1]])


def test_blocks_end_with_a_blank_line_and_join():
    assert heading("T", 1) == ["# T", ""]
    assert heading("T", 3) == ["### T", ""]
    assert paragraph("p", "q") == ["p", "", "q", ""]
    assert image("cap", "f.png") == ["![cap](f.png)", ""]
    assert image("cap", None) == []
    assert join(heading("T"), paragraph("p")) == "## T\n\np\n"


@pytest.mark.parametrize("level", [0, 7])
def test_heading_level_out_of_range_is_an_error(level):
    with pytest.raises(ValueError, match=f"heading level {level}"):
        heading("T", level)


def test_season_report_matches_committed_kpi_json():
    from deepc_ros.studies.season import report

    folder = ROOT / "docs" / "season"
    result = json.loads((folder / "kpi.json").read_text())
    text = report(result)
    assert text == (folder / "report.md").read_text()
    # the overheating section's hours at 0 W are the committed months' (ARX, March, with gains)
    mar = result["months"]["with_gains"]["arx"]["Mar"]["saturated_min_h"]
    assert "## Why the season's RMSE is large" in text and f"| {mar:.0f}" in text


def test_montecarlo_report_shows_the_field_kpis_only_when_kpi_json_has_them():
    from deepc_ros.metrics import FIELD_KPI_KEYS
    from deepc_ros.studies.montecarlo_report import report

    folder = ROOT / "docs" / "montecarlo"
    result = _nulls_to_nan(json.loads((folder / "kpi.json").read_text()))
    main = result["summary"]["main"]
    methods = result["config"]["methods"]
    # The committed kpi.json has them, and the committed report shows them per scenario.
    assert all(key in by[m] for by in main.values() for m in methods for key in FIELD_KPI_KEYS)
    assert (folder / "report.md").read_text().count("| Controller | discomfort [K h] |") \
        == len(main)
    # A kpi.json written before the field's KPIs (the keys taken out): no such table.
    for by in main.values():
        for m in methods:
            for key in FIELD_KPI_KEYS:
                del by[m][key]
    before = report(result, {})
    assert "discomfort [K h]" not in before
    for i, (sc, by) in enumerate(sorted(main.items())):
        for j, m in enumerate(result["config"]["methods"]):
            for n, key in enumerate(FIELD_KPI_KEYS):
                v = 1.0 + i + 10 * j + 100 * n
                by[m][key] = {"mean": v, "lo": v - 0.5, "hi": v + 0.5, "n": 20}
    after = report(result, {})
    assert after.count("| Controller | discomfort [K h] | energy [kWh] | peak [W] | saturated [h] "
                       "| time ratio |") \
        == len(main)
    # ARX (j = 0) of the first scenario: value 1 + 100 n for the n-th key of FIELD_KPI_KEYS
    ratio = 1.0 + 100 * FIELD_KPI_KEYS.index("time_ratio")
    assert (f"| ARX-MPC | 1.000 [0.500, 1.500] | 101.00 [100.50, 101.50] | 201.0 [200.5, 201.5] | "
            f"{301.0:.2f} [{300.5:.2f}, {301.5:.2f}] | {ratio:.2e} [{ratio - 0.5:.2e}, "
            f"{ratio + 0.5:.2e}] |") in after
    # everything else is the report as before
    assert after.replace("\n", "").startswith(before.split("The field's KPIs")[0].replace("\n",
                                                                                          "")[:200])
