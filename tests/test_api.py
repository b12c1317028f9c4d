# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The Python API: the top-level names, the README's example as printed, the API reference."""
from __future__ import annotations

import importlib
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import deepc_ros

ROOT = Path(__file__).resolve().parents[1]
API_DOCS = ROOT / "docs" / "api"


def test_import_deepc_ros_stays_cheap() -> None:
    # The names load on first use: importing the package pulls in no numpy, OSQP or rclpy.
    code = ("import sys, deepc_ros; heavy = [m for m in ('numpy', 'osqp', 'scipy', 'rclpy') "
            "if m in sys.modules]; print(heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env={**os.environ, "PYTHONPATH": str(ROOT)}).stdout
    assert out.strip() == "[]"


def test_every_top_level_name_is_its_modules_object() -> None:
    assert len(deepc_ros.__all__) <= 12  # short and curated
    for name in deepc_ros.__all__:
        module = importlib.import_module(f"deepc_ros.{deepc_ros._EXPORTS[name]}")
        assert getattr(deepc_ros, name) is getattr(module, name), name
        assert name in dir(deepc_ros)
    with pytest.raises(AttributeError, match="'deepc_ros' has no attribute 'DataModell'"):
        deepc_ros.DataModell  # noqa: B018


def readme_example() -> str:
    text = (ROOT / "README.md").read_text()
    section = text.split("## Python API", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, re.S)
    assert len(blocks) == 1, "the Python API section holds one example"
    return blocks[0]


def test_the_readme_example_runs_as_printed_and_controls(tmp_path: Path) -> None:
    code = readme_example()
    assert len(code.strip().splitlines()) <= 24
    script = tmp_path / "example.py"
    script.write_text(code)
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=600, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    m = re.fullmatch(r"bl: RMSE (\d+\.\d\d) K over one day\n", proc.stdout)
    assert m, proc.stdout
    # BL DeePC tracks the set-point within a few tenths of a kelvin (the paper's ~0.2 K); a
    # controller that never controls (the warm-up input, 300 W all day) is kelvins off.
    assert float(m.group(1)) < 0.5, proc.stdout


def documented_modules() -> set:
    found = set()
    for rst in API_DOCS.glob("*.rst"):
        found |= set(re.findall(r"^\.\. automodule:: (\S+)$", rst.read_text(), re.M))
    return found


def test_the_api_reference_covers_every_module() -> None:
    modules = set()
    for path in (ROOT / "deepc_ros").rglob("*.py"):
        parts = path.relative_to(ROOT).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if not any(p.startswith("_") for p in parts):
            modules.add(".".join(parts))
    assert modules - documented_modules() == set(), "add them to docs/api/*.rst"
    assert documented_modules() - modules == set()


def test_the_api_reference_builds_without_a_warning(tmp_path: Path) -> None:
    # scripts/docs.sh's build (-W: a warning fails it), into a folder of the test's own.
    proc = subprocess.run([sys.executable, "-m", "sphinx", "-q", "-W", "--keep-going", "-b",
                           "html", "-d", str(tmp_path / "doctrees"), str(API_DOCS),
                           str(tmp_path / "html")], capture_output=True, text=True,
                          timeout=900)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.strip() == "", proc.stderr
    page = (tmp_path / "html" / "control.html").read_text()
    assert "ClosedLoopController" in page and "eq. bleps" in page


def test_the_interface_build_names_what_is_missing(tmp_path: Path) -> None:
    # cmake is the venv's own (its wheel); a machine without a C/C++ compiler is told so.
    tools = tmp_path / "tools"
    tools.mkdir()
    for tool in ("dirname",):  # what the script runs before its checks
        (tools / tool).symlink_to(subprocess.run(["which", tool], capture_output=True,
                                                 text=True, check=True).stdout.strip())
    venv = tmp_path / "venv"
    (venv / "bin").mkdir(parents=True)
    script = ROOT / "scripts" / "_interfaces.sh"

    def run() -> subprocess.CompletedProcess:
        return subprocess.run(["/bin/bash", str(script), str(venv)], capture_output=True,
                              text=True, env={"PATH": str(tools)}, timeout=60)

    proc = run()
    assert proc.returncode == 1
    assert f"{venv}/bin/cmake not found" in proc.stderr and "requirements-build.txt" in proc.stderr
    cmake = venv / "bin" / "cmake"
    cmake.write_text("#!/bin/sh\n")
    cmake.chmod(0o755)
    proc = run()
    assert proc.returncode == 1
    assert "cc not found" in proc.stderr and "C/C++ compiler" in proc.stderr, proc.stderr
