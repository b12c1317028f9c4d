# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The package's metadata matches its code.

Package.xml names every runtime dependency that ``deepc_ros/`` imports, LICENSE is the license
package.xml and setup.py state, and setup.py installs files that exist.

The table below maps each third-party top-level module to the rosdep key that provides it.
A module without a rosdep key is a documented exception: package.xml says so in a comment,
requirements.txt pins it, and docs/ros2_from_pip.md gives the pip command with that pin.
"""
from __future__ import annotations

import ast
import re
import sys
import xml.etree.ElementTree as ET
from glob import glob
from pathlib import Path
from typing import Any, Dict, List, Set

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "deepc_ros"
PACKAGE_XML = ROOT / "package.xml"

#: Top-level module -> rosdep key (the exec_depend / depend name in package.xml).
MODULE_KEYS: Dict[str, str] = {
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "yaml": "python3-yaml",
    "matplotlib": "python3-matplotlib",
    # rosdep has no key for mcap itself; pip's mcap-ros2-support requires it.
    "mcap": "mcap-ros2-support",
    "mcap_ros2": "mcap-ros2-support",
    "rclpy": "rclpy",
    "ament_index_python": "ament_index_python",
    "std_msgs": "std_msgs",
    "sensor_msgs": "sensor_msgs",
    "rosgraph_msgs": "rosgraph_msgs",
    "rcl_interfaces": "rcl_interfaces",
    "builtin_interfaces": "builtin_interfaces",
    "diagnostic_msgs": "diagnostic_msgs",
    "lifecycle_msgs": "lifecycle_msgs",
    "deepc_ros_interfaces": "deepc_ros_interfaces",
}
#: Modules that no rosdep key provides: installed with pip at requirements.txt's pin.
# module -> pip distribution
PIP_ONLY: Dict[str, str] = {"osqp": "osqp", "pvlib": "pvlib", "foxglove": "foxglove-sdk",
                            # the studies' runner (deepc_ros/studies/runner.py)
                            "dask": "dask", "distributed": "distributed", "tqdm": "tqdm",
                            "threadpoolctl": "threadpoolctl"}
#: The SPDX id of package.xml's <license> -> the first line of its LICENSE text.
LICENSE_TITLES = {"BSD-3-Clause": "BSD 3-Clause License"}


def imported_modules() -> Dict[str, Set[str]]:
    """Third-party top-level modules that ``deepc_ros/`` imports -> the files importing them.

    Static imports, and the message packages the nodes import by name from deepc_ros.ros.wire.
    """
    found: Dict[str, Set[str]] = {}
    for path in sorted((ROOT / PACKAGE).rglob("*.py")):
        rel = str(path.relative_to(ROOT))
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), rel)):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                found.setdefault(name.split(".")[0], set()).add(rel)
    from deepc_ros.ros import wire

    # Recorder and replay import the message classes of these types with importlib.
    tables = [wire.TOPIC_TYPES, getattr(wire, "LEGACY_TOPIC_TYPES", {})]
    for table in tables:
        for type_name in table.values():
            found.setdefault(type_name.split("/")[0], set()).add("deepc_ros/ros/wire.py (types)")
    return {m: f for m, f in found.items()
            if m != PACKAGE and m not in sys.stdlib_module_names and m != "__future__"}


def package_xml() -> ET.Element:
    return ET.parse(PACKAGE_XML).getroot()


def runtime_keys(root: ET.Element) -> Set[str]:
    return {e.text.strip() for tag in ("exec_depend", "depend") for e in root.iter(tag)}


def requirement_pins() -> Dict[str, str]:
    pins = {}
    for line in (ROOT / "requirements.txt").read_text().splitlines():
        m = re.match(r"^([A-Za-z0-9_.-]+)==(\S+)", line.strip())
        if m:
            pins[m.group(1).lower()] = m.group(2)
    return pins


def test_every_third_party_import_has_an_exec_depend() -> None:
    imported = imported_modules()
    assert {"numpy", "osqp", "rclpy"} <= set(imported), sorted(imported)  # the walk sees them
    unknown = {m: sorted(f) for m, f in imported.items() if m not in MODULE_KEYS
               and m not in PIP_ONLY}
    assert not unknown, (f"imported but not in this test's table (add its rosdep key to "
                         f"package.xml and to MODULE_KEYS, or document it as PIP_ONLY): {unknown}")
    keys = runtime_keys(package_xml())
    missing = {m: MODULE_KEYS[m] for m in imported if m in MODULE_KEYS
               and MODULE_KEYS[m] not in keys}
    assert not missing, f"package.xml lacks <exec_depend> for (module: key) {missing}"


def test_package_xml_names_nothing_the_code_does_not_use() -> None:
    """A stale exec_depend makes rosdep install what nothing imports."""
    used = {MODULE_KEYS[m] for m in imported_modules() if m in MODULE_KEYS}
    stale = runtime_keys(package_xml()) - used
    assert not stale, f"package.xml depends on {sorted(stale)}, which deepc_ros/ does not import"


@pytest.mark.parametrize("module", sorted(PIP_ONLY))
def test_modules_without_a_rosdep_key_are_documented_with_their_pin(module: str) -> None:
    dist = PIP_ONLY[module]
    assert module in imported_modules(), f"{module} is no longer imported: drop it from PIP_ONLY"
    comments = " ".join(re.findall(r"<!--(.*?)-->", PACKAGE_XML.read_text(), re.S))
    assert re.search(rf"\b{re.escape(dist)}\b", comments), \
        f"package.xml has no comment saying how {dist} is installed"
    assert dist not in runtime_keys(package_xml()), f"{dist} is not a rosdep key"
    pin = requirement_pins().get(dist)
    assert pin, f"requirements.txt does not pin {dist}"
    doc = (ROOT / "docs" / "ros2_from_pip.md").read_text()
    assert f"pip install {dist}=={pin}" in doc, \
        f"docs/ros2_from_pip.md lacks `pip install {dist}=={pin}` (requirements.txt's pin)"


def test_license_file_is_the_license_package_xml_and_setup_py_state() -> None:
    spdx = package_xml().findtext("license").strip()
    assert spdx in LICENSE_TITLES, f"package.xml license {spdx!r}: no LICENSE text known here"
    text = (ROOT / "LICENSE").read_text()
    assert text.splitlines()[0] == LICENSE_TITLES[spdx]
    maintainer = package_xml().findtext("maintainer").strip()
    assert re.search(rf"^Copyright \(c\) \d{{4}}, {re.escape(maintainer)}$", text, re.M), \
        f"LICENSE has no copyright line naming {maintainer!r}"
    assert setup_kwargs()["license"] == spdx


def setup_kwargs() -> Dict[str, Any]:
    """The arguments setup.py passes to setuptools.setup, evaluated in the repository root."""
    import os

    import setuptools

    seen: Dict[str, Any] = {}
    real = setuptools.setup
    cwd = os.getcwd()
    setuptools.setup = lambda **kw: seen.update(kw)
    try:
        os.chdir(ROOT)  # setup.py's globs are relative to its folder
        source = (ROOT / "setup.py").read_text()
        exec(compile(source, str(ROOT / "setup.py"), "exec"), {"__name__": "__main__"})
    finally:
        setuptools.setup = real
        os.chdir(cwd)
    return seen


def test_setup_py_installs_files_that_exist() -> None:
    kw = setup_kwargs()
    installed: Dict[str, List[str]] = {}
    for dest, files in kw["data_files"]:
        assert files, f"data_files {dest}: the glob matched nothing"
        for f in files:
            assert (ROOT / f).is_file(), f"data_files {dest}: {f} does not exist"
        installed.setdefault(dest, []).extend(files)
    assert sorted(installed[f"share/{PACKAGE}/config"]) == \
        sorted(str(p.relative_to(ROOT)) for p in (ROOT / "config").glob("*.yaml"))
    assert {"package.xml", "LICENSE"} <= set(installed[f"share/{PACKAGE}"])
    for package, patterns in (kw.get("package_data") or {}).items():
        for pattern in patterns:
            assert glob(str(ROOT / package.replace(".", "/") / pattern)), \
                f"package_data {package}: {pattern} matches no file"
