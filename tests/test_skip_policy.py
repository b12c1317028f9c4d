# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The suite's skip and retry policy: under ``CI=true`` only the allowed skips pass; no reruns.

A small test module of skips is run by pytest in a subprocess with this suite's conftest as a
plugin: once as CI (``CI=true``), once as a developer's run. A skip for a missing dependency,
privilege or kernel feature, or a module skipped whole, fails the CI run and is named in its
summary; the one allowed skip (not a git checkout) does not. Outside CI the same skips pass,
except one this machine does not need (a "needs root" skip while running as root).
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Dict, Optional

import pytest

TESTS = Path(__file__).resolve().parent

MODULE = """
import pytest

def test_a_missing_package():
    pytest.skip("websockets is not installed")

def test_a_missing_kernel_feature():
    pytest.skip("cannot create network namespaces / veth (ip netns add: not permitted)")

def test_a_source_archive():
    pytest.skip("not a git checkout (fatal: not a git repository)")

def test_that_runs():
    assert True
"""
WHOLE_MODULE = """
import pytest

pytest.skip("pvlib is not installed", allow_module_level=True)

def test_never():
    assert False
"""
ALLOWED_ONLY = """
import pytest

def test_a_source_archive():
    pytest.skip("not a git checkout (fatal: not a git repository)")
"""


def _pytest(tmp_path: Path, files: Dict[str, str],
            ci: Optional[str]) -> subprocess.CompletedProcess:
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    drop = ("CI", "PYTEST_XDIST_WORKER", "PYTEST_ADDOPTS")
    env = {k: v for k, v in os.environ.items() if k not in drop}
    if ci is not None:
        env["CI"] = ci
    env["PYTHONPATH"] = os.pathsep.join([str(TESTS), env.get("PYTHONPATH", "")])
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "conftest", "-p",
                           "no:cacheprovider", "-rs", str(tmp_path)], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("ci", ["true", "1"])
def test_a_ci_run_fails_on_a_skip_that_is_not_allowed(tmp_path: Path, ci: str) -> None:
    got = _pytest(tmp_path, {"test_mixed.py": MODULE, "test_whole.py": WHOLE_MODULE}, ci)
    out = got.stdout
    assert got.returncode == int(pytest.ExitCode.TESTS_FAILED), out + got.stderr
    assert "skips a CI run (CI=true) does not accept" in out, out
    section = out.split("skips a CI run (CI=true) does not accept", 1)[1]
    assert "test_mixed.py::test_a_missing_package" in section
    assert "test_mixed.py::test_a_missing_kernel_feature" in section
    assert "test_whole.py" in section and "pvlib is not installed" in section
    assert "test_a_source_archive" not in section  # the allowed skip
    assert "1 passed" in out


def test_a_ci_run_with_only_allowed_skips_passes(tmp_path: Path) -> None:
    got = _pytest(tmp_path, {"test_allowed.py": ALLOWED_ONLY}, "true")
    assert got.returncode == 0, got.stdout + got.stderr
    assert "does not accept" not in got.stdout


def test_outside_ci_the_same_skips_pass(tmp_path: Path) -> None:
    got = _pytest(tmp_path, {"test_mixed.py": MODULE, "test_whole.py": WHOLE_MODULE}, None)
    assert got.returncode == 0, got.stdout + got.stderr
    assert "does not accept" not in got.stdout


def test_a_needs_root_skip_fails_a_run_as_root(tmp_path: Path) -> None:
    """Outside CI too: a "needs root" skip is needless where the tests run as root."""
    module = ("import pytest\n\ndef test_x():\n"
              "    pytest.skip('creating network namespaces needs root')\n")
    got = _pytest(tmp_path, {"test_root.py": module}, None)
    root = os.geteuid() == 0
    assert got.returncode == (int(pytest.ExitCode.TESTS_FAILED) if root else 0), \
        got.stdout + got.stderr
    assert ("skips this machine should not need" in got.stdout) == root, got.stdout


def test_no_rerun_or_repeat_plugin_is_loaded(pytestconfig: pytest.Config) -> None:
    """colcon-core brings pytest-rerunfailures and pytest-repeat; setup.cfg keeps them unloaded."""
    pm = pytestconfig.pluginmanager
    assert not pm.has_plugin("rerunfailures") and not pm.has_plugin("repeat")
    assert not pytestconfig.getoption("reruns", None)
