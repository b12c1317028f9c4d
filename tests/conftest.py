# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Session fixtures shared by the test modules."""
from __future__ import annotations

import os
import re
import shutil
import sys
from pathlib import Path
from typing import Callable, List, Tuple

import pytest
from lockstep import LockstepRun, record_lockstep_run


def _colcon_present() -> bool:
    return shutil.which("colcon", path=f"{Path(sys.executable).parent}{os.pathsep}"
                                       f"{os.environ.get('PATH', '')}") is not None


# Skips that only a machine lacking root, iproute2, mount or colcon may report. Where the
# thing is present here, such a skip means a test was cut for another reason: the session
# fails (a case that cannot run is reported, never silently dropped or wrongly excused).
NEEDLESS_SKIPS: List[Tuple[re.Pattern, Callable[[], bool], str]] = [
    (re.compile(r"needs root", re.I), lambda: os.geteuid() == 0, "running as root"),
    (re.compile(r"iproute2|`ip` is not installed", re.I), lambda: shutil.which("ip") is not None,
     "`ip` is installed"),
    (re.compile(r"colcon is not installed", re.I), _colcon_present, "colcon is installed"),
]
_needless: List[str] = []


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--extended", action="store_true",
                     help="also run the extended tier (tests marked 'extended': the long "
                          "reference runs; `scripts/test.sh --extended`)")


def pytest_configure(config: pytest.Config) -> None:
    if os.environ.get("PYTEST_XDIST_WORKER"):
        # A worker's default domain is one of its own ids (the other worker's are not).
        from rosutil import fresh_domain_id
        os.environ["ROS_DOMAIN_ID"] = str(fresh_domain_id())
    # ament_lint's pytest plugin registers this marker of the linter tests; no wheel of it exists
    config.addinivalue_line("markers", "linter: a test that runs one of the ament linters")
    config.addinivalue_line(
        "markers", "extended: a long reference run outside the default suite (run with "
                   "--extended); docs/testing.md lists them and what the default suite checks "
                   "in their place")


def pytest_collection_modifyitems(config: pytest.Config, items: List[pytest.Item]) -> None:
    # Deselected, not skipped: the default suite is the suite without them, and says so.
    if config.getoption("--extended"):
        return
    extended = [item for item in items if item.get_closest_marker("extended")]
    if extended:
        config.hook.pytest_deselected(items=extended)
        items[:] = [item for item in items if not item.get_closest_marker("extended")]


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    if not report.skipped or not isinstance(report.longrepr, tuple):
        return
    reason = str(report.longrepr[2])
    for pattern, present, fact in NEEDLESS_SKIPS:
        if pattern.search(reason) and present():
            _needless.append(f"{report.nodeid}: skipped ({reason}) although {fact}")


def pytest_terminal_summary(terminalreporter, exitstatus: int, config: pytest.Config) -> None:
    if _needless:
        terminalreporter.section("skips this machine should not need")
        for line in _needless:
            terminalreporter.line(line)


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    if _needless and exitstatus == 0:
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


@pytest.fixture(scope="session")
def lockstep_run(tmp_path_factory: pytest.TempPathFactory) -> LockstepRun:
    """The recorded lockstep run (tests/lockstep.py), recorded once and only read afterwards."""
    return record_lockstep_run(tmp_path_factory.mktemp("lockstep"))
