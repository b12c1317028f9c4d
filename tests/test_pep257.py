# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Docstring conventions (pydocstyle) over the package's Python sources, as ament_pep257 runs it.

The test of ``ros2 pkg create --build-type ament_python``; ament's convention less the docstring
codes that setup.cfg's ``[flake8]`` section ignores, so that the deviations stand in one place.
"""
import configparser
import re
from pathlib import Path
from typing import List

import pytest
from ament_pep257.main import main

ROOT = Path(__file__).resolve().parents[1]
#: The Python sources: the package, its tests, the benchmark, the tools and the setup script.
PATHS = ["deepc_ros", "tests", "bench", "tools", "setup.py"]


def docstring_deviations() -> List[str]:
    """The D codes that setup.cfg's ``[flake8]`` section ignores, for ament_pep257 to ignore.

    Returns
    -------
    list of str
        The pydocstyle codes, e.g. ``["D100", ..., "D401"]``.
    """
    cfg = configparser.ConfigParser()
    cfg.read(ROOT / "setup.cfg")
    codes = re.split(r"[,\s]+", cfg["flake8"]["extend-ignore"])
    return [c for c in codes if c.startswith("D")]


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257() -> None:
    rc = main(argv=[str(ROOT / p) for p in PATHS] + ["--add-ignore", *docstring_deviations()])
    assert rc == 0, "Found code style errors / warnings"


def test_the_deviations_are_read_from_setup_cfg() -> None:
    codes = docstring_deviations()
    assert {"D213", "D413", "D401"} <= set(codes)
    assert all(re.fullmatch(r"D\d{3}", c) for c in codes)
