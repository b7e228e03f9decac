"""sim_node's publication mode comes from the mode it starts in (ros/publication.py)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from gripper_sim.ros import publication
from gripper_sim.ros.publication import choose_publication_mode, startup_value

REPO = Path(__file__).resolve().parents[2]


def _file(tmp_path: Path, name: str, text: str) -> str:
    path = tmp_path / name
    path.write_text(text)
    return str(path)


NODE_FILE = "gripper_sim:\n  ros__parameters:\n    mode: {}\n"
WILD_FILE = "/**:\n  ros__parameters:\n    mode: {}\n"
LAB_FILE = "lab:\n  gripper_sim:\n    ros__parameters:\n      mode: lockstep\n"

#: Command lines (a params file given by its text as `F:<yaml>`) and the start-up `mode`
#: they give node gripper_sim; test_startup_value_equals_rclpy checks each against rclpy.
CASES: list[tuple[list[str], str | None]] = [
    ([], None),
    (["-p", "mode:=lockstep"], "lockstep"),
    (["-p", "gripper_sim:mode:=lockstep"], "lockstep"),
    (["-p", "other:mode:=lockstep"], None),
    (["-p", "mode:=lockstep", "-p", "mode:=realtime"], "realtime"),
    (["--params-file", "F:" + NODE_FILE.format("lockstep")], "lockstep"),
    (["--params-file", "F:" + WILD_FILE.format("lockstep")], "lockstep"),
    (["--params-file", "F:/" + NODE_FILE.format("lockstep")], "lockstep"),
    # a later value replaces an earlier one inside its entry: command-line order
    (["-p", "mode:=lockstep", "--params-file", "F:" + WILD_FILE.format("realtime")], "realtime"),
    (["--params-file", "F:" + WILD_FILE.format("realtime"), "-p", "mode:=lockstep"], "lockstep"),
    # entries apply in the order they were first created: a wildcard made later wins
    (["--params-file", "F:" + NODE_FILE.format("realtime"), "-p", "mode:=lockstep"], "lockstep"),
    (["-p", "mode:=lockstep", "--params-file", "F:" + NODE_FILE.format("realtime")], "realtime"),
    (["--params-file", "F:" + NODE_FILE.format("lockstep") + WILD_FILE.format("realtime")],
     "realtime"),
    (["--params-file", "F:" + WILD_FILE.format("realtime") + NODE_FILE.format("lockstep")],
     "lockstep"),
    # namespaces: /lab/gripper_sim is another node than /gripper_sim
    (["--params-file", "F:" + LAB_FILE], None),
    (["--params-file", "F:/lab/" + NODE_FILE.format("lockstep")], None),
    (["-r", "__ns:=/lab", "--params-file", "F:" + LAB_FILE], "lockstep"),
    # a renamed node (launch's name=) reads its new name's entry
    (["-r", "__node:=sim", "-p", "sim:mode:=lockstep"], "lockstep"),
    (["-r", "__node:=sim", "-p", "gripper_sim:mode:=lockstep"], None),
    (["-r", "gripper_sim:__node:=sim", "-p", "sim:mode:=lockstep"], "lockstep"),
]  # fmt: skip


def _argv(tmp_path: Path, ros_args: list[str]) -> list[str]:
    argv = ["sim_node", "--ros-args"]
    for k, a in enumerate(ros_args):
        argv.append(_file(tmp_path, f"p{k}.yaml", a[2:]) if a.startswith("F:") else a)
    return argv


@pytest.mark.parametrize(("ros_args", "expected"), CASES)
def test_startup_value(tmp_path: Path, ros_args: list[str], expected: str | None) -> None:
    assert startup_value(_argv(tmp_path, ros_args), "gripper_sim", "mode") == expected


@pytest.mark.ros
def test_startup_value_equals_rclpy(tmp_path: Path) -> None:
    """For each command line of CASES, what rclpy declares is what startup_value says."""
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from ros_helpers.graph import domain

    for ros_args, _ in CASES:
        argv = _argv(tmp_path, ros_args)
        context = Context()
        rclpy.init(args=argv, context=context, domain_id=domain(87))
        try:
            node = Node("gripper_sim", context=context)
            declared = node.declare_parameter("mode", "unset").value
            node.destroy_node()
        finally:
            rclpy.try_shutdown(context=context)
        got = startup_value(argv, "gripper_sim", "mode")
        assert (got if got is not None else "unset") == declared, (ros_args, got, declared)


def test_a_p_outside_ros_args_is_the_programs_own() -> None:
    assert startup_value(["sim_node", "-p", "mode:=lockstep"], "gripper_sim", "mode") is None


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
