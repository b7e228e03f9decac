"""config/gripper_sim.params.yaml (the nodes' ROS parameters) holds GraspInputs' defaults."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from gripper_sim.model.params import GraspInputs
from gripper_sim.protocol.parameters import FIELDS, from_ros

PARAMS_FILE = Path(__file__).resolve().parents[2] / "config" / "gripper_sim.params.yaml"


def _parameters() -> dict[str, Any]:
    doc = yaml.safe_load(PARAMS_FILE.read_text(encoding="utf-8"))
    params = doc["/**"]["ros__parameters"]
    assert isinstance(params, dict)
    return params


def test_params_file_lists_every_grasp_input() -> None:
    missing = [name for name in FIELDS if name not in _parameters()]
    assert not missing, f"fields of GraspInputs missing from {PARAMS_FILE.name}: {missing}"


def test_params_file_values_equal_the_grasp_inputs_defaults() -> None:
    params = _parameters()
    defaults = GraspInputs()
    differ = {
        name: (params[name], getattr(defaults, name))
        for name in FIELDS
        if from_ros(name, params[name]) != getattr(defaults, name)
    }
    assert not differ, f"{PARAMS_FILE.name} (file value, GraspInputs default): {differ}"
