"""sim_node's publication mode comes from the mode it starts in (nodes/publication.py)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from gripper_sim.nodes import publication
from gripper_sim.nodes.publication import choose_publication_mode, startup_value

REPO = Path(__file__).resolve().parents[1]


def _file(tmp_path: Path, name: str, text: str) -> str:
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def test_command_line_rules_win_and_the_last_one_counts(tmp_path: Path) -> None:
    f = _file(tmp_path, "p.yaml", "gripper_sim:\n  ros__parameters:\n    mode: realtime\n")
    args = ["sim_node", "--ros-args", "--params-file", f, "-p", "mode:=lockstep"]
    assert startup_value(args, "gripper_sim", "mode") == "lockstep"
    args += ["-p", "gripper_sim:mode:=realtime"]
    assert startup_value(args, "gripper_sim", "mode") == "realtime"
    assert startup_value([*args, "-p", "other:mode:=lockstep"], "gripper_sim", "mode") == (
        "realtime"
    )
    # outside --ros-args a "-p" is the program's own argument
    assert startup_value(["sim_node", "-p", "mode:=lockstep"], "gripper_sim", "mode") is None


@pytest.mark.parametrize(
    "text",
    [
        "gripper_sim:\n  ros__parameters:\n    mode: lockstep\n",
        "/gripper_sim:\n  ros__parameters:\n    mode: lockstep\n",
        "/**:\n  ros__parameters:\n    mode: lockstep\n",
        "lab:\n  gripper_sim:\n    ros__parameters:\n      mode: lockstep\n",
        "/lab/gripper_sim:\n  ros__parameters:\n    mode: lockstep\n",
        # the node's own entry wins over a wildcard, in either order
        "/**:\n  ros__parameters:\n    mode: realtime\n"
        "gripper_sim:\n  ros__parameters:\n    mode: lockstep\n",
        "gripper_sim:\n  ros__parameters:\n    mode: lockstep\n"
        "/**:\n  ros__parameters:\n    mode: realtime\n",
    ],
)
def test_params_file_spellings(tmp_path: Path, text: str) -> None:
    args = ["--ros-args", "--params-file", _file(tmp_path, "p.yaml", text)]
    assert startup_value(args, "gripper_sim", "mode") == "lockstep"


def test_later_files_override_earlier_ones_and_other_nodes_do_not_count(tmp_path: Path) -> None:
    a = _file(tmp_path, "a.yaml", "gripper_sim:\n  ros__parameters:\n    mode: lockstep\n")
    b = _file(tmp_path, "b.yaml", "recorder:\n  ros__parameters:\n    mode: realtime\n")
    c = _file(tmp_path, "c.yaml", "gripper_sim:\n  ros__parameters:\n    mode: realtime\n")
    assert (
        startup_value(["--ros-args", "--params-file", a, "--params-file", b], "gripper_sim", "mode")
        == "lockstep"
    )
    assert (
        startup_value(["--ros-args", "--params-file", a, "--params-file", c], "gripper_sim", "mode")
        == "realtime"
    )


def test_the_shipped_params_file_starts_in_real_time() -> None:
    args = ["--ros-args", "--params-file", str(REPO / "config" / "gripper_sim.params.yaml")]
    assert startup_value(args, "gripper_sim", "mode") == "realtime"


def test_unreadable_or_missing_files_give_no_value(tmp_path: Path) -> None:
    bad = _file(tmp_path, "bad.yaml", "gripper_sim: [unclosed\n")
    assert startup_value(["--ros-args", "--params-file", bad], "gripper_sim", "mode") is None
    missing = str(tmp_path / "nope.yaml")
    assert startup_value(["--ros-args", "--params-file", missing], "gripper_sim", "mode") is None


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        ([], "ASYNCHRONOUS"),  # the default mode is realtime
        (["--ros-args", "-p", "mode:=realtime"], "ASYNCHRONOUS"),
        (["--ros-args", "-p", "mode:=lockstep"], "SYNCHRONOUS"),
    ],
)
def test_choose_sets_the_variable_for_the_start_up_mode(
    monkeypatch: pytest.MonkeyPatch, args: list[str], expected: str
) -> None:
    monkeypatch.setenv(publication.ENV, "")  # restored (to unset) after the test
    monkeypatch.delenv(publication.ENV)
    assert choose_publication_mode(["sim_node", *args], "gripper_sim", "realtime") == expected

    assert os.environ[publication.ENV] == expected


def test_a_variable_the_user_set_is_kept(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(publication.ENV, "SYNCHRONOUS")
    args = ["sim_node", "--ros-args", "-p", "mode:=realtime"]
    assert choose_publication_mode(args, "gripper_sim", "realtime") == "SYNCHRONOUS"
