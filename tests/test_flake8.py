# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""flake8 over the package's Python sources, as ament_flake8 runs it in a ROS 2 package.

The test of ``ros2 pkg create --build-type ament_python``, with the project's configuration
(setup.cfg's ``[flake8]`` section: ament's with the deviations named there) and its source paths
(no generated or vendored Python file is kept in the tree).
"""
from pathlib import Path

import pytest
from ament_flake8.main import main_with_errors

ROOT = Path(__file__).resolve().parents[1]
#: The Python sources: the package, its tests, the benchmark, the tools and the setup script.
PATHS = ["deepc_ros", "tests", "bench", "tools", "setup.py"]


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8() -> None:
    rc, errors = main_with_errors(
        argv=["--config", str(ROOT / "setup.cfg")] + [str(ROOT / p) for p in PATHS])
    assert rc == 0, \
        "Found %d code style errors / warnings:\n" % len(errors) + \
        "\n".join(errors)
