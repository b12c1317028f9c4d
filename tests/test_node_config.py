# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The --params-file YAMLs in config/ are generated from the node-params dataclasses.

They hold the core's defaults and parse the way rcl parses them.
"""
from __future__ import annotations

import re
from pathlib import Path
from typing import Any, Dict

import pytest
import yaml
from rosutil import fresh_domain_id, ros_context

from deepc_ros.config import ConfigError, PlantConfig
from deepc_ros.control import methods
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.ros import node_params as N
from deepc_ros.ros import params as P
from deepc_ros.ros.node_params import ControllerNodeParams, PlantNodeParams, RecorderNodeParams

CONFIG = Path(__file__).resolve().parents[1] / "config"


def flat(mapping: Dict[str, Any], prefix: str = "") -> Dict[str, Any]:
    # Written out here rather than taken from deepc_ros.ros.params, whose flatten is under test.
    out: Dict[str, Any] = {}
    for key, value in mapping.items():
        if isinstance(value, dict):
            out.update(flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def params(name: str) -> Dict[str, Any]:
    data = yaml.safe_load((CONFIG / name).read_text())
    assert list(data) == ["/**"] and list(data["/**"]) == ["ros__parameters"]
    return flat(data["/**"]["ros__parameters"])


def core_fields(obj: Any, prefix: str = "") -> Dict[str, Any]:
    """Dotted name -> default of every leaf field of a core config, read from the dataclass."""
    import dataclasses

    out: Dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            out.update(core_fields(value, f"{prefix}{f.name}."))
        else:
            out[f"{prefix}{f.name}"] = value
    return out


@pytest.mark.parametrize("file, cls", [("plant.yaml", PlantConfig),
                                       ("controller.yaml", ControllerConfig)])
def test_yaml_holds_the_core_defaults(file: str, cls: type) -> None:
    values = params(file)
    for name, default in core_fields(cls()).items():
        if default is None:
            assert name not in values, f"{name} must stay unset (the core derives it)"
            continue
        assert name in values, f"{file} lacks {name}"
        assert values[name] == default and type(values[name]) is type(default), \
            f"{file}: {name} = {values[name]!r}, core default {default!r}"


@pytest.mark.parametrize("file, cls", [("plant.yaml", PlantNodeParams),
                                       ("controller.yaml", ControllerNodeParams),
                                       ("recorder.yaml", RecorderNodeParams)])
def test_yaml_sets_every_node_parameter_but_the_unset_ones(file: str, cls: type) -> None:
    values = params(file)
    declared = {s.name: s for s in N.parameters(cls)}
    builtins = set(getattr(cls, "ros_builtins", {}))
    assert set(values) - builtins == {n for n, s in declared.items() if s.in_file}, file
    # The commented-out ones are still there, as comments, to show they exist.
    text = (CONFIG / file).read_text()
    for name, spec in declared.items():
        if not spec.in_file:
            assert f"# {name.split('.')[-1]}:" in text, name
    # ... and the file builds the dataclass's defaults.
    assert N.from_flat(cls, {k: v for k, v in values.items() if k not in builtins}) == cls()


def test_committed_params_files_are_current(tmp_path: Path) -> None:
    """config/*.yaml are what `deepc-ros params --write` generates from the dataclasses."""
    assert N.main(["--write", str(tmp_path)]) == 0
    for name in ("plant.yaml", "controller.yaml", "recorder.yaml"):
        assert (tmp_path / name).read_text() == (CONFIG / name).read_text(), \
            f"config/{name} is stale: run `deepc-ros params --write config/`"
    assert N.main(["--check", str(CONFIG)]) == 0
    (tmp_path / "plant.yaml").write_text((CONFIG / "plant.yaml").read_text().replace(
        "seed: 0 ", "seed: 1 "))
    assert N.main(["--check", str(tmp_path)]) == 1


def test_every_parameter_is_documented_and_the_doc_is_its_yaml_comment() -> None:
    for cls in (PlantNodeParams, ControllerNodeParams, RecorderNodeParams):
        text = N.render(cls)
        for spec in N.parameters(cls):
            assert spec.doc, f"{cls.__name__}: {spec.name} has no docstring or comment"
            assert spec.doc in " ".join(line.strip().lstrip("# ") for line in text.splitlines()) \
                or spec.doc in text, spec.name
    assert "tini" in N.field_docs(ControllerConfig)
    spec = {s.name: s for s in N.parameters(ControllerNodeParams)}
    assert {n for n, s in spec.items() if s.writable} == {"method", "u_min", "u_max", "tini", "tf",
                                                          *methods.method_params()}
    assert set(methods.method_params()) == {"reg_lam", "reg_lam_cv", "reg_cv_folds",
                                            "reg_cv_rule", "gddpc_beta2", "gddpc_beta3"}
    assert spec["osqp.eps_abs"].default == ControllerConfig().osqp.eps_abs
    assert spec["eps_g"].kind == "optional_float" and not spec["eps_g"].in_file


@pytest.mark.parametrize("cls, flat, message", [
    (PlantNodeParams, {"timing": "fast"}, "timing='fast': expected one of lockstep, realtime"),
    (PlantNodeParams, {"command_timeout": 0}, "command_timeout=0.0: expected a number > 0 s"),
    (PlantNodeParams, {"qos_depth": 0}, "qos_depth=0: expected an integer >= 1"),
    (PlantNodeParams, {"weather.solar_peak": -1.0}, "solar_peak=-1.0: expected >= 0"),
    (PlantNodeParams, {"seed": "one"}, "key 'seed' has 'one' of type str; expected int"),
    (PlantNodeParams, {"n_stepz": 3}, "unknown key 'n_stepz'; did you mean 'n_steps'?"),
    (ControllerNodeParams, {"schedule": "arx,mpc"}, "unknown method 'mpc'"),
    (ControllerNodeParams, {"ack_timeout": -1.0}, "ack_timeout=-1.0: expected a number >= 0 s"),
    (ControllerNodeParams, {"tini": 0}, "tini=0: expected an integer >= 1"),
    (RecorderNodeParams, {"flush_interval": 0.0}, "flush_interval=0.0: expected a number > 0 s"),
    (RecorderNodeParams, {"topics": [1]}, "topics entry 1: expected topic names (strings)"),
])
def test_node_params_reject_bad_values_naming_them(cls: type, flat: Dict[str, Any],
                                                   message: str) -> None:
    with pytest.raises(ConfigError, match=re.escape(message)):
        N.from_flat(cls, flat, "test")


def test_node_params_embed_the_core_configs() -> None:
    p = N.from_flat(ControllerNodeParams, {"tini": 5, "reference.day_setpoint": 20.5,
                                           "schedule": "arx, op", "qos_depth": 10})
    assert p.controller == ControllerConfig(
        tini=5, reference=ControllerConfig().reference.__class__(day_setpoint=20.5))
    assert (p.schedule_methods, p.qos_depth) == (("arx", "op"), 10)
    plant = N.from_flat(PlantNodeParams, {"seed": 3, "weather.solar_peak": 400, "n_steps": 10})
    assert plant.plant.seed == 3 and plant.plant.weather.solar_peak == 400.0 and plant.n_steps == 10
    assert N.values(plant)["weather.solar_peak"] == 400.0 and N.values(plant)["n_steps"] == 10


def test_one_reader_for_params_files(tmp_path: Path) -> None:
    f = tmp_path / "p.yaml"
    f.write_text("/**:\n  ros__parameters:\n    seed: 1\n    osqp:\n      max_iter: 9\n"
                 "/zone_02/plant:\n  ros__parameters:\n    seed: 2\n"
                 "zone_03:\n  plant:\n    ros__parameters:\n      seed: 3\n")
    assert P.params_for_node(f, "/plant") == {"seed": 1, "osqp.max_iter": 9}
    assert P.params_for_node(f, "/zone_02/plant")["seed"] == 2
    assert P.params_for_node(f, "/zone_03/plant")["seed"] == 3  # the nested form
    assert P.params_for_node(f, "/zone_02/controller") == {"seed": 1, "osqp.max_iter": 9}
    assert P.nest({"a.b": 1, "a.c": 2, "d": 3}) == {"a": {"b": 1, "c": 2}, "d": 3}
    assert P.flatten(P.nest({"a.b": 1, "d": [1, 2]})) == {"a.b": 1, "d": [1, 2]}
    with pytest.raises(ConfigError, match="conflicts"):
        P.nest({"a": 1, "a.b": 2})
    for text, message in (("[1, 2]", "expected a mapping of node names"),
                          ("a: [", "is not valid YAML")):
        f.write_text(text)
        with pytest.raises(ConfigError, match=re.escape(message)):
            P.check_params_file(f)
    with pytest.raises(ConfigError, match="not found"):
        P.check_params_file(tmp_path / "none.yaml")
    assert P.parse_assignment("osqp.eps_abs:=1e-5") == ("osqp.eps_abs", 1e-5)


def test_plant_horizon_and_steps_agree_with_the_controller() -> None:
    plant, ctrl = params("plant.yaml"), params("controller.yaml")
    assert plant["horizon"] == ctrl["tf"]
    assert plant["n_steps"] == ctrl["ident_steps"] + 4 * 144


def test_nodes_built_from_the_params_files_have_the_core_defaults(tmp_path: Path) -> None:
    """Through rcl's own YAML parser (the one --params-file uses), not PyYAML."""
    from deepc_ros.nodes.controller_node import ControllerNode
    from deepc_ros.nodes.plant_node import PlantNode

    with ros_context(fresh_domain_id()) as context:
        for cls, file, expected in ((ControllerNode, "controller.yaml", ControllerConfig()),
                                    (PlantNode, "plant.yaml", PlantConfig())):
            node = cls(context=context,
                       cli_args=["--ros-args", "--params-file", str(CONFIG / file)])
            try:
                assert node.config == expected, file
            finally:
                node.destroy_node()
        # ... and the file is really what the node read:
        changed = tmp_path / "controller.yaml"
        text = (CONFIG / "controller.yaml").read_text()
        text = re.sub(r"^    tini: 6\b", "    tini: 5", text, count=1, flags=re.M)
        changed.write_text(text.replace("day_setpoint: 21.0", "day_setpoint: 20.5"))
        node = ControllerNode(context=context,
                              cli_args=["--ros-args", "--params-file", str(changed)])
        try:
            assert node.config.tini == 5 and node.config.reference.day_setpoint == 20.5
            assert node.get_parameter("use_sim_time").value is True
        finally:
            node.destroy_node()
