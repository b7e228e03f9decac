"""The option inputs pass through every text form of the inputs: the ROS field table, the
status key-values, the YAML parameter file and the reference YAML."""

from __future__ import annotations

from pathlib import Path

import yaml

from gripper_sim.model.params import CHOICES, GraspInputs, load_inputs
from gripper_sim.protocol import parameters as pp

OPTIONS = ("end_shape_lower", "end_shape_upper", "finger_interference")
ROOT = Path(__file__).resolve().parents[2]


def test_options_are_string_fields_of_the_ros_table() -> None:
    for name in OPTIONS:
        assert name in pp.FIELDS and name in pp.STRING_FIELDS and name in pp.DOC
        for word in CHOICES[name]:
            assert pp.from_ros(name, pp.to_ros(name, word)) == word


def test_status_values_round_trip() -> None:
    inputs = GraspInputs(
        end_shape_lower="square", end_shape_upper="square", finger_interference="on"
    )
    assert pp.inputs_from_values(pp.inputs_to_values(inputs)) == inputs


def test_params_file_holds_the_defaults() -> None:
    doc = yaml.safe_load((ROOT / "config" / "gripper_sim.params.yaml").read_text("utf-8"))
    values = doc["/**"]["ros__parameters"]
    for name in OPTIONS:
        assert values[name] == getattr(GraspInputs(), name)
    assert load_inputs(ROOT / "config" / "reference.yaml") == GraspInputs()
