# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Digests of what the package computes, independent of how its code is laid out.

Two artefacts stand for the package's behaviour: the default demo's bag (``scripts/run_demo.sh``)
and the offline study's ``kpi.json`` (``deepc-ros study``). Their digests leave out only what
varies from run to run by nature (wall-clock solve and run times); everything else, every
field of every message of every topic in recorded order and every KPI, must stay bit for bit
the same when code moves, computed with the CPU kernels pinned (MACHINE_INDEPENDENT) so that
the same code gives the same digests on any x86-64 machine.
``tests/test_behaviour_unchanged.py`` compares them with the committed
``tests/data/behaviour_digests.json``; after a change that is meant to alter behaviour, write
new digests with::

    .venv/bin/python tests/behaviour_digest.py --write
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any, Dict

ROOT = Path(__file__).resolve().parents[1]
DIGESTS = ROOT / "tests" / "data" / "behaviour_digests.json"
# Bit-for-bit results depend on the CPU: OpenBLAS and numpy pick their kernels by the CPU's
# features (an AVX-512 machine's matrix products and ufuncs round differently from an AVX2
# one's, about 1e-12 relative in kpi.json). The digests are computed with the kernels every
# x86-64 machine since Haswell / Zen has, on one BLAS thread (a threaded dot product sums in
# an order that depends on the thread count).
MACHINE_INDEPENDENT = {"OPENBLAS_CORETYPE": "Haswell", "OPENBLAS_NUM_THREADS": "1",
                       "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR"}
# Keys whose values are wall-clock measurements, not results.
TIMING_KEYS = ("solve_ms", "wall_s", "build_s", "run_s", "elapsed_s")


def _strip_timing(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _strip_timing(v) for k, v in obj.items()
                if not any(k == t or k.startswith(t) or k.startswith("solve_ms")
                           for t in TIMING_KEYS)}
    if isinstance(obj, list):
        return [_strip_timing(v) for v in obj]
    return obj


# Keys added to kpi.json after the digest was written: each run's field KPIs (deepc_ros.metrics,
# FIELD_KPI_KEYS) and the plant's weather-file settings. The digest covers exactly the keys that
# existed before (rmse, rmse_measured, smoothness, solve_ms_*, fallbacks, steps, evaluated_steps,
# steady_offset, u_min, u_max, iterations_median, arx_poles_abs_max per run; findings; config;
# wall_s), and the new keys must be present, so neither an old value nor a new key can go unseen.
NEW_RUN_KEYS = ("tdis_kh", "energy_kwh", "peak_w", "saturated_h", "saturated_max_h",
                "saturated_min_h",
                "time_ratio")
NEW_PLANT_KEYS = ("weather_file", "weather_start")
# The controller's plausibility ranges of the forecast (ControllerConfig), added later as well.
NEW_CONTROLLER_KEYS = ("ambient_min", "ambient_max", "solar_min", "solar_max",
                       # the parameters of the DeePC family beyond the paper's methods
                       "reg_lam", "reg_lam_cv", "reg_cv_folds", "reg_cv_rule", "gddpc_beta2",
                       "gddpc_beta3")


# The study's keys added later -> their value in the default study (the oracle is off).
NEW_STUDY_KEYS = {"oracle": False}


# Fields added to ControllerStatus later -> their value in the demo: the source check's and the
# step deadline's counts, and the input bounds in force (the demo keeps the defaults).
NEW_STATUS_FIELDS = {"foreign": 0, "timed_out": 0, "u_min_w": 0.0, "u_max_w": 600.0}


def _pre_existing(data: Dict[str, Any]) -> Dict[str, Any]:
    """The kpi.json without the keys added later (the NEW_*_KEYS above).

    After checking they are there.
    """
    for sc, by in data["scenarios"].items():
        for m, k in by.items():
            missing = [key for key in NEW_RUN_KEYS if key not in k]
            assert not missing, f"kpi.json {sc}/{m} lacks {missing}"
            for key in NEW_RUN_KEYS:
                del k[key]
    plant = data["config"]["plant"]
    missing = [key for key in NEW_PLANT_KEYS if key not in plant]
    assert not missing, f"kpi.json config.plant lacks {missing}"
    for key in NEW_PLANT_KEYS:
        del plant[key]
    for key, value in NEW_STUDY_KEYS.items():
        assert data["config"].get(key) == value, f"kpi.json config.{key} is not {value!r}"
        del data["config"][key]
    assert "oracle" not in data, "the default study ran the oracle"
    controller = data["config"]["controller"]
    missing = [key for key in NEW_CONTROLLER_KEYS if key not in controller]
    assert not missing, f"kpi.json config.controller lacks {missing}"
    for key in NEW_CONTROLLER_KEYS:
        del controller[key]
    return data


def study_digest(kpi_json: Path) -> str:
    """sha256 of the study's kpi.json without its timing fields and the new keys (keys sorted)."""
    data = _strip_timing(_pre_existing(json.loads(Path(kpi_json).read_text())))
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()


def _fields(msg: Any) -> Any:
    """A message's field values as plain JSON-able values (nested messages and arrays too)."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {name: _fields(getattr(msg, name)) for name in msg.get_fields_and_field_types()}
    if isinstance(msg, (list, tuple)) or hasattr(msg, "tolist"):
        return [_fields(v) for v in (msg.tolist() if hasattr(msg, "tolist") else msg)]
    return msg


def bag_digests(bag: Path) -> Dict[str, str]:
    """Per topic: sha256 over its decoded messages' field values, in recorded order.

    Decoded, not the CDR bytes: rclpy leaves the alignment padding of a serialized message (after
    a header's frame_id, before a float64) unset, so the bytes of equal messages can differ from
    run to run. Every field enters as JSON (floats by their shortest exact repr); the status
    enters without its wall-clock solve time (a JSON status without the timing keys, a typed one
    with ``solve_ms`` = 0).
    """
    from mcap.reader import make_reader
    from rclpy.serialization import deserialize_message

    from deepc_ros.ros.wire import message_type

    files = sorted(Path(bag).glob("*.mcap")) if Path(bag).is_dir() else [Path(bag)]
    hashes: Dict[str, Any] = {}
    counts: Dict[str, int] = {}
    for f in files:
        with open(f, "rb") as fh:
            for schema, channel, message in make_reader(fh).iter_messages(log_time_order=False):
                h = hashes.setdefault(channel.topic, hashlib.sha256())
                msg = deserialize_message(message.data, message_type(schema.name))
                if channel.topic.endswith("/status") and schema.name == "std_msgs/msg/String":
                    fields: Any = _strip_timing(json.loads(msg.data))
                else:
                    if schema.name == "deepc_ros_interfaces/msg/ControllerStatus":
                        msg.solve_ms = 0.0
                    fields = _fields(msg)
                    if schema.name == "deepc_ros_interfaces/msg/ControllerStatus":
                        for key, value in NEW_STATUS_FIELDS.items():
                            assert fields.pop(key) == value, (key, fields)
                data = json.dumps(fields, sort_keys=True).encode()
                h.update(len(data).to_bytes(8, "little"))
                h.update(data)
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return {t: f"{counts[t]}:{h.hexdigest()}" for t, h in sorted(hashes.items())}


def compute(workdir: Path) -> Dict[str, Any]:
    """Run the default demo and the default study into ``workdir`` and digest both."""
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", **MACHINE_INDEPENDENT)
    venv_bin = ROOT / ".venv" / "bin"
    demo_out = workdir / "demo"
    subprocess.run(["bash", str(ROOT / "scripts" / "run_demo.sh"), "--out", str(demo_out)],
                   check=True, env=env, stdout=subprocess.DEVNULL)
    study_out = workdir / "study"
    subprocess.run([str(venv_bin / "deepc-ros"), "study", "--out", str(study_out), "--quiet"],
                   check=True, env=env, stdout=subprocess.DEVNULL)
    return {"study_kpi_json": study_digest(study_out / "kpi.json"),
            "demo_bag": bag_digests(demo_out / "bag")}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--write", action="store_true", help=f"write {DIGESTS.relative_to(ROOT)}")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        got = compute(Path(tmp))
    text = json.dumps(got, indent=2, sort_keys=True) + "\n"
    if args.write:
        DIGESTS.write_text(text)
        print(f"wrote {DIGESTS}")
    else:
        print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
