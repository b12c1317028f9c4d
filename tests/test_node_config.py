"""The --params-file YAMLs in config/ hold the core's defaults and parse the way rcl parses them."""
from __future__ import annotations

from pathlib import Path
from typing import Any, Dict

import pytest
import yaml
from rosutil import fresh_domain_id, ros_context

from deepc_ros.config import ControllerConfig, PlantConfig
from deepc_ros.nodes.common import _flat_fields

CONFIG = Path(__file__).resolve().parents[1] / "config"


def flat(mapping: Dict[str, Any], prefix: str = "") -> Dict[str, Any]:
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


@pytest.mark.parametrize("file, cls", [("plant.yaml", PlantConfig),
                                       ("controller.yaml", ControllerConfig)])
def test_yaml_holds_the_core_defaults(file: str, cls: type) -> None:
    values = params(file)
    for name, default in _flat_fields(cls):
        if default is None:
            assert name not in values, f"{name} must stay unset (the core derives it)"
            continue
        assert name in values, f"{file} lacks {name}"
        assert values[name] == default and type(values[name]) is type(default), \
            f"{file}: {name} = {values[name]!r}, core default {default!r}"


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
        changed.write_text((CONFIG / "controller.yaml").read_text()
                           .replace("    tini: 6\n", "    tini: 5\n")
                           .replace("day_setpoint: 21.0", "day_setpoint: 20.5"))
        node = ControllerNode(context=context, cli_args=["--ros-args", "--params-file", str(changed)])
        try:
            assert node.config.tini == 5 and node.config.reference.day_setpoint == 20.5
            assert node.get_parameter("use_sim_time").value is True
        finally:
            node.destroy_node()
