"""Node parameters the nodes do not declare: refused by name, at start-up and at run time.

Each class of bad input runs as a process of its own (one per case) in a private domain on
loopback; a start-up refusal must end the process with exit status 2 and exactly one line
naming the parameter and the nearest declared name, without a traceback, and before the
sim starts (no "mode realtime" line: the real-time loop is never started).
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from rcl_interfaces.srv import GetParameters
from ros_helpers.graph import PARAMS, NodeProcs, Probe, domain

pytestmark = pytest.mark.ros

CTL = "/grasp_controller"
SIM = "/gripper_sim"


@pytest.fixture
def procs(tmp_path: Path) -> Iterator[NodeProcs]:
    procs = NodeProcs(tmp_path, domain(85))
    try:
        yield procs
    finally:
        procs.close()


def _refused(procs: NodeProcs, name: str, argv: list[str]) -> str:
    """Run `argv` to its end; assert exit 2, one line, no traceback; that line."""
    proc = procs.start(name, argv)
    status = procs.wait(proc)
    out = procs.output(proc)
    lines = [ln for ln in out.splitlines() if ln.strip()]
    assert status == 2, out
    assert "Traceback" not in out, out
    assert len(lines) == 1, out
    return lines[0]


def _node(module: str, *ros_args: str) -> list[str]:
    return [sys.executable, "-m", f"gripper_sim.ros.{module}", "--ros-args", *ros_args]


@pytest.mark.parametrize(
    ("module", "entry", "name", "nearest"),
    [
        # a misspelt mode in a params file's wildcard entry: never a real-time start
        ("sim_node", "/**", "mdoe: lockstep", "mode"),
        # an unknown name in the node's own entry of a params file
        ("grasp_controller", "grasp_controller", "bogus_param: 3.0", None),
    ],
)
def test_unknown_parameter_in_a_params_file(
    procs: NodeProcs, tmp_path: Path, module: str, entry: str, name: str, nearest: str | None
) -> None:
    params = tmp_path / "bad.params.yaml"
    params.write_text(f"{entry}:\n  ros__parameters:\n    {name}\n")
    argv = _node(module, "--params-file", str(PARAMS), "--params-file", str(params))
    line = _refused(procs, module, argv)
    key = name.split(":")[0]
    assert f"invalid parameter {key} = " in line and "unknown parameter" in line, line
    if nearest is not None:
        assert f"did you mean {nearest}?" in line, line
    assert "mode realtime" not in line


def test_unknown_parameter_on_the_command_line(procs: NodeProcs) -> None:
    line = _refused(procs, "sim_node", _node("sim_node", "-p", "t_mx:=5.0"))
    assert "invalid parameter t_mx = 5.0" in line and "did you mean t_max?" in line, line


@pytest.mark.parametrize(
    ("ros_args", "reason"),
    [(["--foo"], "--foo"), (["-p"], "trailing -p"), (["-p", "L_L:=[1,"], "L_L")],
)
def test_malformed_ros_arguments_end_the_start_up(
    procs: NodeProcs, ros_args: list[str], reason: str
) -> None:
    """rcl refuses them in rclpy.init: exit 2 and rcl's reason on one line, no traceback."""
    proc = procs.start("grasp_controller", _node("grasp_controller", *ros_args))
    status = procs.wait(proc)
    out = procs.output(proc)
    assert status == 2 and "Traceback" not in out, out
    (line,) = [ln for ln in out.splitlines() if ln.startswith("grasp_controller: error: ")]
    assert reason in line, line


def test_recorder_refuses_an_output_that_is_a_bag(procs: NodeProcs, tmp_path: Path) -> None:
    bag = tmp_path / "old_bag"
    bag.mkdir()
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    (bag / "old_bag_0.mcap").write_bytes(b"")
    line = _refused(procs, "recorder", _node("recorder", "-p", f"output:={bag}"))
    assert "output" in line and "is itself a bag" in line, line
    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", "old_bag_0.mcap"]


def test_runtime_set_of_an_undeclared_parameter_names_it(procs: NodeProcs) -> None:
    """SetParameters and SetParametersAtomically of an undeclared name: refused with the
    name and the nearest declared one (rclpy's own reason names nothing); the node runs on
    and a declared parameter still sets."""
    proc = procs.start("ctl", _node("grasp_controller", "--params-file", str(PARAMS)))
    probe = Probe(procs.domain_id, "undeclared_probe")
    try:
        ((ok, reason),) = probe.set_params(CTL, {"t_mx": 5.0})
        assert not ok and "'t_mx'" in reason and "did you mean t_max?" in reason, reason
        ok, reason = probe.set_params_atomically(CTL, {"t_max": 5.0, "bogus": 1})
        assert not ok and "'bogus'" in reason, reason
        ((ok, reason),) = probe.set_params(CTL, {"t_max": 5.0})
        assert ok, reason
        request = GetParameters.Request(names=["t_max"])
        (value,) = probe.call(GetParameters, f"{CTL}/get_parameters", request).values
        assert value.double_value == 5.0
    finally:
        probe.close()
    assert proc.poll() is None, procs.output(proc)
    assert procs.stop(proc) == 0, procs.output(proc)


def test_a_name_another_node_of_the_process_declares_is_known(procs: NodeProcs) -> None:
    """sim_node with its controller in one process: `-p mode:=lockstep` reaches both
    nodes (global arguments), and the controller, which declares no `mode`, accepts it
    because its process's other node does."""
    argv = _node("sim_node", "--params-file", str(PARAMS), "-p", "mode:=lockstep")
    proc = procs.start("sim", [*argv, "-p", "with_controller:=true"])
    probe = Probe(procs.domain_id, "with_controller_probe")
    try:
        request = GetParameters.Request(names=["mode"])
        (value,) = probe.call(GetParameters, f"{SIM}/get_parameters", request).values
        assert value.string_value == "lockstep"
        request = GetParameters.Request(names=["t_max"])
        (value,) = probe.call(GetParameters, f"{CTL}/get_parameters", request).values
        assert value.double_value == 10.0
    finally:
        probe.close()
    assert procs.stop(proc) == 0, procs.output(proc)
