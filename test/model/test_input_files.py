"""Input files that are almost right are refused with the input named.

Each class runs once through `load_inputs` (the field of the InputError) and once through
`gripper-sim simulate --config` in-process (exit status 2, one line); one process per
class checks the status and the absence of a traceback at the real command line.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from bad_input_checks import one_line, run_cli

from gripper_sim.cli import main
from gripper_sim.errors import InputError
from gripper_sim.model.params import GraspInputs, load_inputs

#: (file text, field named, words of the reason)
CASES: dict[str, tuple[str, str, str]] = {
    "empty": ("", "file", "is empty"),
    "only comments": ("# nothing here\n", "file", "is empty"),
    "only units": ("units: paper\n", "file", "gives no input"),
    "a list": ("- L_L: 0.1\n", "file", "mapping"),
    "not YAML": ("hand: [1, 2\n", "file", "not valid YAML"),
    "bool for a number": ("L_L: true\n", "L_L", "not true/false"),
    "bool in a section": ("friction:\n  mu_S: no\n", "mu_S", "not true/false"),
    "string for a number": ("hand:\n  L_L: '0.1'\n", "L_L", "not a string"),
    "list for a number": ("R: [0.04]\n", "R", "must be a number"),
    "section and top level": ("hand:\n  L_L: 0.1\nL_L: 0.1\n", "L_L", "given twice"),
    "two sections": ("object:\n  x_i: 0.0\nstart:\n  x_i: 0.01\n", "x_i", "given twice"),
    "field and alias": ("hand:\n  omega_A: 1.0\n  omega: 2.0\n", "omega_A", "through omega"),
    "wrong section": ("object:\n  L_L: 0.1\n", "object.L_L", "belongs in section hand"),
    "wrong section, friction": ("hand:\n  mu_S: 0.3\n", "hand.mu_S", "section friction"),
    "section not a mapping": ("hand: 3\n", "hand", "must be a mapping"),
    "empty section": ("hand: {}\n", "hand", "section is empty"),
    "unknown key": ("hand:\n  L_X: 0.1\n", "L_X", "unknown input"),
    "misspelt key": ("mu_s: 0.3\n", "mu_s", "did you mean mu_S"),
    "bad units": ("units: imperial\nL_L: 0.1\n", "units", "'si' or 'paper'"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_loader_names_the_field(tmp_path: Path, case: str) -> None:
    text, field, reason = CASES[case]
    path = tmp_path / "inputs.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(InputError) as info:
        load_inputs(path)
    assert info.value.field == field, str(info.value)
    assert reason in str(info.value), str(info.value)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("case", list(CASES))
def test_simulate_config_is_exit_2_and_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], case: str
) -> None:
    text, field, reason = CASES[case]
    monkeypatch.chdir(tmp_path)
    Path("inputs.yaml").write_text(text, encoding="utf-8")
    assert main(["simulate", "--config", "inputs.yaml", "--out", "out"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert (field if field != "file" else "--config") in err and reason in err, err
    assert not Path("out").exists()


@pytest.mark.parametrize(
    "case", ["empty", "bool for a number", "section and top level", "wrong section"]
)
def test_at_the_command_line(tmp_path: Path, case: str) -> None:
    text, field, reason = CASES[case]
    (tmp_path / "inputs.yaml").write_text(text, encoding="utf-8")
    done = run_cli(["simulate", "--config", "inputs.yaml", "--out", "out"], tmp_path)
    one_line(done, 2, field if field != "file" else "--config", reason)
    assert not (tmp_path / "out").exists()


def test_a_good_file_still_loads(tmp_path: Path) -> None:
    path = tmp_path / "inputs.yaml"
    path.write_text(
        "units: paper\nhand:\n  L_L: 100\n  omega: 2.0\nobject:\n  x_i: 0\nstart:\n  y_i: 110\n"
    )
    got = load_inputs(path)
    assert got == GraspInputs(
        L_L=0.1, omega_A=2.0, omega_B=2.0, omega_C=2.0, omega_D=2.0, x_i=0.0, y_i=0.11
    )


def test_every_input_field_has_a_section_of_the_input_file() -> None:
    """A field added to GraspInputs must be placeable in a file (a section names it)."""
    import dataclasses

    from gripper_sim.model.params import SECTIONS, GraspInputs

    placed = {name for names in SECTIONS.values() for name in names}
    missing = [f.name for f in dataclasses.fields(GraspInputs) if f.name not in placed]
    assert missing == []
