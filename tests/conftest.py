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


# Skips that only a machine lacking root, iproute2, mount, setpriv or colcon may report. Where
# the thing is present here, such a skip means a test was cut for another reason: the session
# fails (a case that cannot run is reported, never silently dropped or wrongly excused).
NEEDLESS_SKIPS: List[Tuple[re.Pattern, Callable[[], bool], str]] = [
    (re.compile(r"needs root", re.I), lambda: os.geteuid() == 0, "running as root"),
    (re.compile(r"iproute2|`ip` is not installed", re.I), lambda: shutil.which("ip") is not None,
     "`ip` is installed"),
    (re.compile(r"colcon is not installed", re.I), _colcon_present, "colcon is installed"),
    (re.compile(r"setpriv .*is not installed", re.I), lambda: shutil.which("setpriv") is not None,
     "setpriv is installed"),
    (re.compile(r"need Linux", re.I), lambda: sys.platform.startswith("linux"), "this is Linux"),
]

#: The only skips a CI run (``CI=true``) accepts, each with why it may skip there. Every other
#: skip - a missing dependency (colcon, setpriv, a Python package), privilege (root for a
#: tmpfs or network namespaces) or kernel feature (network namespaces, veth, tmpfs mounts,
#: capabilities that can be dropped) - fails a CI run: the case it stands for would be missing
#: from the run while the run reports success. docs/testing.md ("What may skip") lists them.
ALLOWED_SKIPS: List[Tuple[re.Pattern, str]] = [
    (re.compile(r"^not a git checkout"),
     "tests/test_docs.py lists the tracked files with git: a source archive has none to list "
     "(the links of docs/ and README are checked all the same)"),
]
_needless: List[str] = []
_ci_skips: List[str] = []


def _on_ci() -> bool:
    return os.environ.get("CI", "").strip().lower() in ("true", "1", "yes")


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


def _check_skip(report: "pytest.TestReport | pytest.CollectReport") -> None:
    """Note a skip this machine should not need, and under ``CI=true`` any skip not allowed."""
    if not report.skipped or not isinstance(report.longrepr, tuple):
        return
    reason = str(report.longrepr[2])
    for pattern, present, fact in NEEDLESS_SKIPS:
        if pattern.search(reason) and present():
            _needless.append(f"{report.nodeid}: skipped ({reason}) although {fact}")
    if _on_ci() and not any(pattern.search(reason.removeprefix("Skipped: "))
                            for pattern, _ in ALLOWED_SKIPS):
        _ci_skips.append(f"{report.nodeid}: skipped ({reason}): not an allowed skip "
                         "(tests/conftest.py ALLOWED_SKIPS)")


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    _check_skip(report)


def pytest_collectreport(report: pytest.CollectReport) -> None:
    _check_skip(report)  # a module skipped whole (pytest.skip at module level)


def pytest_terminal_summary(terminalreporter, exitstatus: int, config: pytest.Config) -> None:
    if _needless:
        terminalreporter.section("skips this machine should not need")
        for line in _needless:
            terminalreporter.line(line)
    if _ci_skips:
        terminalreporter.section("skips a CI run (CI=true) does not accept")
        for line in _ci_skips:
            terminalreporter.line(line)


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    if (_needless or _ci_skips) and exitstatus == 0:
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


@pytest.fixture(scope="session")
def lockstep_run(tmp_path_factory: pytest.TempPathFactory) -> LockstepRun:
    """The recorded lockstep run (tests/lockstep.py), recorded once and only read afterwards."""
    return record_lockstep_run(tmp_path_factory.mktemp("lockstep"))
