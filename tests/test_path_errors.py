# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Unreadable inputs and unwritable outputs.

Every ``deepc-ros`` command that reads a bag or writes files ends with exit code 2 and one line
naming the path and the reason, no traceback.

The tests run as root, which reads and writes through any permission bits; the commands run
under ``setpriv`` with CAP_DAC_OVERRIDE and CAP_DAC_READ_SEARCH dropped, so that ``chmod 000``
really denies (a probe checks that it does, otherwise the tests are skipped with the reason).
"""
from __future__ import annotations

import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path
from typing import List, Sequence

import pytest

from test_bag import write_sample_bag

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "deepc_ros.cli"]
DROP = ["--inh-caps=-dac_override,-dac_read_search",
        "--bounding-set=-dac_override,-dac_read_search"]


def unprivileged() -> List[str]:
    """The command prefix that makes permission bits apply, or skip the test."""
    setpriv = shutil.which("setpriv")
    if setpriv is None:
        pytest.skip("setpriv (util-linux) is not installed: cannot drop root's file capabilities")
    return [setpriv, *DROP]


@pytest.fixture(scope="module")
def prefix(tmp_path_factory: pytest.TempPathFactory) -> List[str]:
    cmd = unprivileged()
    probe = tmp_path_factory.mktemp("probe") / "secret"
    probe.write_text("x")
    probe.chmod(0)
    try:
        denied = subprocess.run([*cmd, "cat", str(probe)], capture_output=True).returncode != 0
    finally:
        probe.chmod(stat.S_IRUSR | stat.S_IWUSR)
    if not denied:
        pytest.skip("chmod 000 does not deny under setpriv here (capabilities not droppable)")
    return cmd


def run(prefix: Sequence[str], *args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([*prefix, *CLI, *args], capture_output=True, text=True, env=env,
                          cwd=cwd, timeout=300)


def assert_clear(proc: subprocess.CompletedProcess, path: Path, reason: str) -> None:
    assert proc.returncode == 2, (proc.returncode, proc.stdout[-2000:], proc.stderr[-2000:])
    assert "Traceback" not in proc.stderr, proc.stderr
    assert f"{path}" in proc.stderr and reason in proc.stderr, proc.stderr


@pytest.fixture
def denied(tmp_path: Path):
    """A bag folder without any permission, and a bag whose .mcap has none."""
    folder = tmp_path / "closed"
    write_sample_bag(folder)
    inner = tmp_path / "inner"
    write_sample_bag(inner)
    mcap = next(inner.glob("*.mcap"))
    folder.chmod(0)
    mcap.chmod(0)
    yield folder, inner, mcap
    folder.chmod(0o755)
    mcap.chmod(0o644)


@pytest.fixture
def read_only(tmp_path: Path):
    folder = tmp_path / "read_only"
    folder.mkdir()
    folder.chmod(0o555)
    yield folder
    folder.chmod(0o755)


READERS = (["kpi"], ["evaluate", "--method", "op"], ["replay"])


def test_error_unreadable_bag_folder(prefix: List[str], denied) -> None:
    folder, _, _ = denied
    for command in READERS:
        assert_clear(run(prefix, command[0], str(folder), *command[1:]), folder,
                     "cannot read: permission denied")
    assert_clear(run(prefix, "study", "--ident-bag", str(folder), "--out",
                     str(folder.parent / "study")), folder, "cannot read: permission denied")


def test_error_unreadable_mcap(prefix: List[str], denied) -> None:
    _, inner, mcap = denied
    for path in (inner, mcap):  # the folder, and the bare .mcap file
        for command in READERS:
            assert_clear(run(prefix, command[0], str(path), *command[1:]), mcap,
                         "cannot read: permission denied")


def test_error_unwritable_zones_params_and_study_outputs(prefix: List[str], read_only: Path,
                                                         tmp_path: Path) -> None:
    assert_clear(run(prefix, "zones", "3", "--out", str(read_only / "zones.yaml")),
                 read_only / "zones.yaml", "permission denied")
    assert_clear(run(prefix, "params", "--write", str(read_only / "config")),
                 read_only / "config", "permission denied")
    assert_clear(run(prefix, "params", "--write", str(read_only)),
                 read_only, "permission denied")
    # The study fails before it computes anything (it would take minutes otherwise).
    assert_clear(run(prefix, "study", "--days", "1", "--quiet", "--out", str(read_only)),
                 read_only, "permission denied")
    assert_clear(run(prefix, "study", "--days", "1", "--quiet", "--out",
                     str(read_only / "study")), read_only / "study", "permission denied")
    # A file where a folder is expected: refused even with root's privileges.
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder\n")
    assert_clear(run([], "zones", "3", "--out", str(blocker / "zones.yaml")), blocker,
                 "a file where a folder is expected")
    assert blocker.read_text() == "not a folder\n"


def test_error_unwritable_kpi_and_evaluate_outputs(prefix: List[str], read_only: Path,
                                                   tmp_path: Path, lockstep_run) -> None:
    bag = str(lockstep_run.bag)
    for option, name in (("--json", "kpi.json"), ("--plots", "plots")):
        target = read_only / name
        assert_clear(run(prefix, "kpi", bag, option, str(target)), target, "permission denied")
    for option, name in (("--json", "eval.json"), ("--csv", "sub/eval.csv")):
        target = read_only / name
        proc = run(prefix, "evaluate", bag, "--method", "arx", option, str(target))
        assert_clear(proc, target if option == "--json" else target.parent, "permission denied")
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    assert_clear(run([], "kpi", bag, "--json", str(blocker / "kpi.json")), blocker,
                 "a file where a folder is expected")
