"""config/reference.yaml holds the paper's reference inputs; the YAML loader refuses bad input."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from gripper_sim.errors import InputError
from gripper_sim.model.params import GraspInputs, load_inputs

REFERENCE_YAML = Path(__file__).resolve().parents[2] / "config" / "reference.yaml"


def test_reference_yaml_equals_defaults() -> None:
    loaded = load_inputs(REFERENCE_YAML)
    default = GraspInputs()
    for field in dataclasses.fields(GraspInputs):
        got, want = getattr(loaded, field.name), getattr(default, field.name)
        if isinstance(want, float) and not isinstance(want, bool):
            assert isinstance(got, float), field.name
            assert got == pytest.approx(want, rel=0.0, abs=1e-12), field.name
        else:
            assert got == want, field.name


def test_reference_yaml_lists_every_field() -> None:
    text = REFERENCE_YAML.read_text(encoding="utf-8")
    for field in dataclasses.fields(GraspInputs):
        assert f"\n  {field.name}:" in text, f"{field.name} missing from reference.yaml"


def test_unknown_key_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("units: paper\nhand:\n  L_X: 10.0\n", encoding="utf-8")
    with pytest.raises(InputError) as info:
        load_inputs(path)
    assert info.value.field == "L_X"
    assert "L_X" in str(info.value)


def test_negative_length_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("units: paper\nhand:\n  L_U: -5.0\n", encoding="utf-8")
    with pytest.raises(InputError) as info:
        load_inputs(path)
    assert info.value.field == "L_U"
    assert "L_U" in str(info.value)
