"""`colcon build` of the package in a temporary workspace, and a built executable runs."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from rosutil import fresh_domain_id, ros_env

ROOT = Path(__file__).resolve().parents[1]
PACKAGE_FILES = ("setup.py", "setup.cfg", "package.xml", "resource", "deepc_ros", "config")
EXECUTABLES = ("plant_node", "controller_node", "recorder_node", "set_method")


def colcon() -> str:
    found = shutil.which("colcon", path=f"{Path(sys.executable).parent}{os.pathsep}"
                                        f"{os.environ.get('PATH', '')}")
    if found is None:
        pytest.skip("colcon is not installed (pip install -r requirements-dev.txt brings it)")
    return found


def test_colcon_build_installs_runnable_executables(tmp_path: Path) -> None:
    exe = colcon()
    src = tmp_path / "ws" / "src" / "deepc_ros"
    src.mkdir(parents=True)
    for name in PACKAGE_FILES:
        source = ROOT / name
        if source.is_dir():
            shutil.copytree(source, src / name,
                            ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info"))
        else:
            shutil.copy2(source, src / name)
    ws = tmp_path / "ws"
    env = {k: v for k, v in os.environ.items()
           if k not in ("AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH", "PYTHONPATH")}
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    build = subprocess.run([exe, "build", "--event-handlers", "console_direct-"], cwd=ws, env=env,
                           capture_output=True, text=True, timeout=50)
    assert build.returncode == 0, build.stdout + build.stderr
    install = ws / "install" / "deepc_ros"
    lib = install / "lib" / "deepc_ros"
    for name in EXECUTABLES:
        assert (lib / name).is_file() and os.access(lib / name, os.X_OK), name
    assert (install / "share" / "ament_index" / "resource_index" / "packages" / "deepc_ros").is_file()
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
