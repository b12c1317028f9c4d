# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""`colcon build` of both packages in a temporary workspace, the way a ROS 2 user builds them.

The repository root is the ``deepc_ros`` ament_python package and ``deepc_ros_interfaces/`` (its
messages, ament_cmake + rosidl) is a folder inside it. colcon does not look for packages inside a
package's folder, so the workspace is built with both base paths named
(``colcon build --base-paths src/deepc_ros src/deepc_ros/deepc_ros_interfaces``, as
docs/ros_nodes.md says); the venv plays the sourced ROS installation (``AMENT_PREFIX_PATH``).
"""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Dict, List

import pytest
from rosutil import fresh_domain_id, ros_env

ROOT = Path(__file__).resolve().parents[1]
PACKAGE_FILES = ("setup.py", "setup.cfg", "package.xml", "LICENSE", "resource", "deepc_ros",
                 "config", "deepc_ros_interfaces")
EXECUTABLES = ("plant_node", "controller_node", "recorder_node", "set_method")
INTERFACES = "deepc_ros_interfaces"
MESSAGES = ("HeatingCommand", "ControllerStatus", "Plan", "Forecast", "Disturbance",
            "WeatherSource",
            "AppliedInput")
# Both packages, as a user names them in a workspace whose src/ holds this repository.
BASE_PATHS = ["src/deepc_ros", f"src/deepc_ros/{INTERFACES}"]
# A hang guard only: the C/C++ typesupport of five messages compiles in about a minute.
BUILD_TIMEOUT_S = 900


def colcon() -> str:
    found = shutil.which("colcon", path=f"{Path(sys.executable).parent}{os.pathsep}"
                                        f"{os.environ.get('PATH', '')}")
    if found is None:
        pytest.skip("colcon is not installed (pip install -r requirements-dev.txt brings it)")
    return found


def build_env() -> Dict[str, str]:
    """The environment of a shell that sourced the ROS installation (here: the venv)."""
    # Without the bootstrapper's guard too: a python started from here then sets up the wheels'
    # library path itself, as one started from a fresh shell does.
    env = {k: v for k, v in os.environ.items()
           if k not in ("AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH", "CMAKE_PREFIX_PATH",
                        "PYTHONPATH", "LD_LIBRARY_PATH", "_ROS_WHEELS_BOOTSTRAP_COMPLETE")}
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env["AMENT_PREFIX_PATH"] = sys.prefix
    return env


def colcon_list(ws: Path, *args: str) -> List[str]:
    listed = subprocess.run([colcon(), "list", "--names-only", *args], cwd=ws, env=build_env(),
                            capture_output=True, text=True, timeout=60)
    assert listed.returncode == 0, listed.stdout + listed.stderr
    return listed.stdout.split()


@pytest.fixture(scope="module")
def workspace(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A workspace with this repository in src/deepc_ros, both packages built (isolated install)."""
    exe = colcon()
    ws = tmp_path_factory.mktemp("colcon") / "ws"
    src = ws / "src" / "deepc_ros"
    src.mkdir(parents=True)
    for name in PACKAGE_FILES:
        source = ROOT / name
        if source.is_dir():
            shutil.copytree(source, src / name,
                            ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info"))
        else:
            shutil.copy2(source, src / name)
    build = subprocess.run([exe, "build", "--event-handlers", "console_direct-",
                            "--base-paths", *BASE_PATHS,
                            "--cmake-args", "-DBUILD_TESTING=OFF"],
                           cwd=ws, env=build_env(), capture_output=True, text=True,
                           timeout=BUILD_TIMEOUT_S)
    assert build.returncode == 0, build.stdout[-5000:] + build.stderr[-5000:]
    return ws


def test_colcon_needs_both_base_paths_and_orders_the_messages_first(workspace: Path) -> None:
    # A plain build of src/ finds only the root package: colcon stops at a package's folder.
    assert colcon_list(workspace, "--base-paths", "src") == ["deepc_ros"]
    # Named, both are found, and the root package's <depend> builds the messages first.
    assert colcon_list(workspace, "--topological-order", "--base-paths", *BASE_PATHS) \
        == [INTERFACES, "deepc_ros"]


def test_colcon_build_installs_runnable_executables(workspace: Path, tmp_path: Path) -> None:
    install = workspace / "install" / "deepc_ros"
    lib = install / "lib" / "deepc_ros"
    for name in EXECUTABLES:
        assert (lib / name).is_file() and os.access(lib / name, os.X_OK), name
    assert (install / "share" / "ament_index" / "resource_index" / "packages"
            / "deepc_ros").is_file()
    assert (install / "share" / "deepc_ros" / "config" / "controller.yaml").is_file()

    # What `source install/setup.bash` would put first on the module path.
    site = next((install / "lib").glob("python3*/site-packages"))
    run_env = ros_env(fresh_domain_id())
    run_env["PYTHONPATH"] = str(site)
    run_env["AMENT_PREFIX_PATH"] = str(install)
    where = subprocess.run([sys.executable, "-c", "import deepc_ros; print(deepc_ros.__file__)"],
                           cwd=tmp_path, env=run_env, capture_output=True, text=True, timeout=20)
    assert where.stdout.strip().startswith(str(site)), where.stdout + where.stderr
    # A short run of the built plant executable: 5 realtime steps without a controller.
    run = subprocess.run([str(lib / "plant_node"), "--ros-args", "-p", "n_steps:=5",
                          "-p", "wait_for_controller:=false", "-p", "timing:=realtime",
                          "-p", "seconds_per_step:=0.01", "-p", "startup_delay:=0.0"],
                         cwd=tmp_path, env=run_env, capture_output=True, text=True, timeout=30)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "plant: finished 5 of 5 steps (realtime)" in run.stdout
    helped = subprocess.run([str(lib / "set_method"), "--help"], cwd=tmp_path, env=run_env,
                            capture_output=True, text=True, timeout=20)
    assert helped.returncode == 0 and "--node" in helped.stdout, helped.stderr


# Run in the built workspace after `. install/setup.sh`: every message type with a
# non-default value in every field survives rclpy.serialization, and the type hash that the
# middleware announces for a publisher of it. Prints one JSON line.
ROUND_TRIP = r"""
import json, sys
import rclpy
from rclpy.serialization import deserialize_message, serialize_message
import deepc_ros_interfaces
import deepc_ros_interfaces.msg as m

VALUES = {"uint64": 7, "uint32": 3, "double": 1.25, "string": "control", "boolean": True,
          "sequence<double>": [20.5, -3.0]}
out = {"file": deepc_ros_interfaces.__file__, "hashes": {}}
rclpy.init()
node = rclpy.create_node("colcon_interfaces_check")
for name in sys.argv[1:]:
    cls = getattr(m, name)
    msg = cls()
    for field, kind in cls.get_fields_and_field_types().items():
        if field == "header":
            msg.header.stamp.sec, msg.header.frame_id = 4200, "zone"
        else:
            setattr(msg, field, VALUES[kind])
    back = deserialize_message(serialize_message(msg), cls)
    assert back == msg and back != cls(), (name, back)
    topic = "/colcon_check_" + name.lower()
    node.create_publisher(cls, topic, 1)
    out["hashes"][name] = str(node.get_publishers_info_by_topic(topic)[0].topic_type_hash)
node.destroy_node()
rclpy.try_shutdown()
print(json.dumps(out))
"""


def test_built_messages_import_round_trip_and_carry_their_type_hash(workspace: Path) -> None:
    install = workspace / "install"
    share = install / INTERFACES / "share" / INTERFACES / "msg"
    assert sorted(p.stem for p in share.glob("*.msg")) == sorted(MESSAGES)
    env = ros_env(fresh_domain_id(), base=build_env())
    run = subprocess.run(["bash", "-c", '. install/setup.sh && exec "$0" -c "$1" "${@:2}"',
                          sys.executable, ROUND_TRIP, *MESSAGES],
                         cwd=workspace, env=env, capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stdout + run.stderr
    result = json.loads(run.stdout.strip().splitlines()[-1])
    # The workspace's build is the one imported, not the copy in the venv.
    assert result["file"].startswith(str(install / INTERFACES)), result["file"]
    for name in MESSAGES:
        described = json.loads((share / f"{name}.json").read_text(encoding="utf-8"))
        hashes = {e["type_name"]: e["hash_string"] for e in described["type_hashes"]}
        from_file = hashes[f"{INTERFACES}/msg/{name}"]
        assert re.fullmatch(r"RIHS01_[0-9a-f]{64}", from_file), from_file
        assert result["hashes"][name] == from_file, name
