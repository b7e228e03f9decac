"""sim_node and grasp_controller as processes: parameters, services, topics, exit status.

Real nodes in separate processes, in ROS domains private to this module, on loopback.
The shared graph runs in lockstep, so nothing depends on wall-clock speed; a trial is
held "running" by pausing the sim and stepping it. Every wait has a generous timeout.
"""

from __future__ import annotations

import signal
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.srv import GetParameters
from ros_helpers.graph import REPO, TIMEOUT, NodeProcs, Probe, domain, node_env
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import UInt32
from visualization_msgs.msg import MarkerArray

from gripper_sim.model.params import GraspInputs
from gripper_sim.ros.client import GraspClient
from gripper_sim.ros.msgs import latched_qos, nanoseconds, values_of

pytestmark = pytest.mark.ros

SIM = "/gripper_sim"
CTL = "/grasp_controller"


@dataclass
class Graph:
    procs: NodeProcs
    probe: Probe
    client: GraspClient
    sim: subprocess.Popen[bytes]
    controller: subprocess.Popen[bytes]

    def statuses(self) -> list[dict[str, str]]:
        return [values_of(m) for m in self.probe.messages["/trial/status"]]

    def status(self) -> dict[str, str]:
        return self.statuses()[-1]

    def wait_status(self, trial: int, state: str) -> dict[str, str]:
        def found() -> bool:
            return any(int(s["trial_id"]) == trial and s["state"] == state for s in self.statuses())

        self.probe.spin_until(found, TIMEOUT, f"trial {trial} {state}")
        return next(
            s for s in self.statuses() if int(s["trial_id"]) == trial and s["state"] == state
        )

    def outcome(self, trial: int) -> dict[str, str]:
        def get() -> dict[str, str] | None:
            for m in self.probe.messages["/grasp/outcome"]:
                v = values_of(m)
                if int(v["trial_id"]) == trial:
                    return v
            return None

        self.probe.spin_until(lambda: get() is not None, TIMEOUT, f"outcome of trial {trial}")
        found = get()
        assert found is not None
        return found

    def ok(self, service: str) -> str:
        success, message = self.probe.trigger(service)
        assert success, f"{service} refused: {message}"
        return message

    def refused(self, service: str) -> str:
        success, message = self.probe.trigger(service)
        assert not success, f"{service} should have been refused, answered {message!r}"
        assert message, "a refusal must say why"
        return message

    def new_trial(self) -> int:
        """Controller idle, sim unpaused, lockstep, a fresh ready trial; its id."""
        self.probe.trigger(f"{CTL}/stop")
        status = self.status()
        if status["paused"] == "True":
            self.ok(f"{SIM}/resume")
        results = self.probe.set_params(SIM, {"mode": "lockstep", "real_time_factor": 1.0})
        assert all(ok for ok, _ in results), results
        self.probe.spin_until(
            lambda: self.status()["state"] != "running", TIMEOUT, "the running trial to end"
        )
        trial = int(self.ok(f"{SIM}/reset").split()[1].rstrip(":"))
        self.wait_status(trial, "ready")
        return trial

    def controller_sees(self, trial: int) -> None:
        def seen() -> bool:
            phases = [values_of(m) for m in self.probe.messages["/grasp/phase"]]
            return any(p.get("sim_trial_id") == str(trial) for p in phases)

        self.probe.spin_until(seen, TIMEOUT, f"grasp_controller to see trial {trial}")


@pytest.fixture(scope="module")
def graph(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Graph]:
    dom = domain(71)
    procs = NodeProcs(tmp_path_factory.mktemp("nodes"), dom)
    probe = Probe(dom, "nodes_probe")
    try:
        probe.record(DiagnosticStatus, "/trial/status", latched_qos(10))
        probe.record(DiagnosticStatus, "/grasp/outcome", latched_qos(10))
        probe.record(DiagnosticStatus, "/grasp/phase", latched_qos(10))
        probe.record(UInt32, "/trial_id", latched_qos(1))
        probe.record(MarkerArray, "/hand/markers", latched_qos(1))
        probe.record(JointState, "/joint_states")
        probe.record(Clock, "/clock")
        sim = procs.node("sim_node", "mode:=lockstep")
        controller = procs.node("grasp_controller")
        probe.spin_until(
            lambda: (
                bool(probe.messages["/trial/status"])
                and probe.node.count_publishers("/grasp/outcome") > 0
            ),
            TIMEOUT,
            "sim_node and grasp_controller",
        )
        probe.spin_for(1.0)
        client = GraspClient(probe.node, executor=probe.executor)
        yield Graph(procs, probe, client, sim, controller)
    finally:
        procs.close()
        probe.close()
    for proc in procs.procs:
        assert proc.returncode == 0, f"exit status {proc.returncode}:\n{procs.output(proc)}"


# ---------------------------------------------------------------------- start-up and exit
@pytest.fixture
def lone(tmp_path: Path) -> Iterator[NodeProcs]:
    """Processes in a domain of their own (not the shared graph's)."""
    procs = NodeProcs(tmp_path, domain(72))
    try:
        yield procs
    finally:
        procs.close()


@pytest.mark.parametrize("module", ["sim_node", "grasp_controller"])
@pytest.mark.parametrize(
    ("override", "field"),
    [("L_L:=-1", "L_L"), ("F_r:=-2.0", "F_r"), ("x_i:=0.5", "x_i, y_i"), ("R:=abc", "R")],
)
def test_bad_startup_parameter_is_one_line(
    lone: NodeProcs, module: str, override: str, field: str
) -> None:
    proc = lone.node(module, override, params_file=not override.startswith("R:="))
    status = lone.wait(proc)
    out = lone.output(proc)
    lines = [ln for ln in out.splitlines() if ln.strip()]
    assert status == 2, out
    assert "Traceback" not in out, out
    assert len(lines) == 1, out
    assert field in lines[0] and "invalid parameter" in lines[0], out


@pytest.mark.parametrize(
    ("module", "override", "field", "allowed"),
    [
        # rclpy refuses another type than the declared one
        ("sim_node", "with_controller:=1", "with_controller = 1", "must be true or false"),
        ("grasp_controller", "executor:=1", "executor = 1", "must be a string"),
        # an integer becomes a double only when exactly
        (
            "sim_node",
            "t_max:=9007199254740993",
            "t_max = 9007199254740993",
            "must be a number in s (this integer is no double)",
        ),
    ],
)
def test_override_of_another_type_is_one_line(
    lone: NodeProcs, module: str, override: str, field: str, allowed: str
) -> None:
    """A -p value of the wrong type ends the node with one line naming the parameter, the
    value and what is allowed."""
    proc = lone.node(module, override)
    status = lone.wait(proc)
    out = lone.output(proc)
    lines = [ln for ln in out.splitlines() if ln.strip()]
    assert status == 2, out
    assert len(lines) == 1 and "Traceback" not in out, out
    assert f"invalid parameter {field}: {allowed}" in lines[0], out


def test_integer_override_of_a_double_is_coerced(lone: NodeProcs) -> None:
    """`-p t_max:=5` (an integer) on the command line is the double 5.0 in the node."""
    proc = lone.node("grasp_controller", "t_max:=5", "y_i:=1e-1")
    probe = Probe(lone.domain_id, "coerce_probe")
    try:
        request = GetParameters.Request(names=["t_max", "y_i"])
        t_max, y_i = probe.call(GetParameters, f"{CTL}/get_parameters", request).values
    finally:
        probe.close()
    assert (t_max.type, t_max.double_value) == (3, 5.0)  # ParameterType.PARAMETER_DOUBLE
    assert (y_i.type, y_i.double_value) == (3, 0.1)
    assert lone.stop(proc) == 0, lone.output(proc)


def test_bad_sim_mode_at_startup(lone: NodeProcs) -> None:
    proc = lone.node("sim_node", "mode:=fast")
    assert lone.wait(proc) == 2
    out = lone.output(proc)
    assert "Traceback" not in out and "mode" in out and "lockstep" in out, out


@pytest.mark.parametrize("module", ["sim_node", "grasp_controller"])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_exit_status_zero_on_signal(lone: NodeProcs, module: str, sig: int) -> None:
    proc = lone.node(module)
    probe = Probe(lone.domain_id, "exit_probe")
    try:
        node = "gripper_sim" if module == "sim_node" else "grasp_controller"
        probe.spin_until(lambda: node in probe.node.get_node_names(), TIMEOUT, f"node {node}")
        probe.spin_for(0.5)
    finally:
        probe.close()
    assert proc.poll() is None, lone.output(proc)
    assert lone.stop(proc, sig) == 0, lone.output(proc)
    assert "Traceback" not in lone.output(proc)


# ---------------------------------------------------------------------- parameters
def test_runtime_bad_parameters_are_refused(graph: Graph) -> None:
    probe = graph.probe
    cases: list[tuple[dict[str, Any], str]] = [
        ({"L_L": -1.0}, "L_L"),
        ({"L_L": "long"}, "L_L"),
        ({"dt": 0.5}, "dt"),
        ({"mu_S": -0.1}, "mu_S"),
        ({"first_contact": "soft"}, "first_contact"),
        ({"mode": "fast"}, "mode"),
        ({"real_time_factor": 1000.0}, "real_time_factor"),
        ({"recorder_window": 5}, "recorder_window"),  # 0 or 20..100000
    ]
    for values, field in cases:
        ((ok, reason),) = probe.set_params(SIM, values)
        assert not ok and field in reason, (values, reason)
    ((ok, reason),) = probe.set_params(SIM, {"recorder_window": 5})
    assert "0 (never wait) or 20..100000" in reason, reason
    ok, reason = probe.set_params_atomically(SIM, {"x_i": 0.5, "y_i": 0.1})
    assert not ok and "x_i, y_i" in reason and "workspace" in reason, reason
    ok, reason = probe.set_params_atomically(SIM, {"x_i": 0.0, "y_i": 0.0})
    assert not ok and "overlaps" in reason, reason
    ((ok, reason),) = probe.set_params(SIM, {"L_L": 0.01})  # the start (y = 0.12) now outside
    assert not ok and "L_L" in reason and "x_i, y_i" in reason, reason
    ((ok, reason),) = probe.set_params(CTL, {"L_L": 0.1})
    assert not ok and "/gripper_sim" in reason, reason
    assert graph.sim.poll() is None and graph.controller.poll() is None
    request = GetParameters.Request(names=["L_L", "x_i", "y_i"])
    values = [
        v.double_value for v in probe.call(GetParameters, f"{SIM}/get_parameters", request).values
    ]
    assert values == [0.12, 0.0, 0.12]


def test_integer_parameter_is_stored_as_double(graph: Graph) -> None:
    ((ok, reason),) = graph.probe.set_params(SIM, {"t_max": 10})
    assert ok, reason
    request = GetParameters.Request(names=["t_max"])
    (value,) = graph.probe.call(GetParameters, f"{SIM}/get_parameters", request).values
    assert value.double_value == 10.0


def test_geometry_change_refused_while_running(graph: Graph) -> None:
    probe = graph.probe
    trial = graph.new_trial()
    graph.controller_sees(trial)
    graph.ok(f"{SIM}/pause")
    graph.ok(f"{CTL}/start_grasp")
    graph.ok(f"{SIM}/step")
    graph.wait_status(trial, "running")
    ((ok, reason),) = probe.set_params(SIM, {"L_L": 0.1})
    assert not ok and "L_L" in reason and "running" in reason, reason
    ok, reason = probe.set_params_atomically(SIM, {"x_i": 0.01, "y_i": 0.12})
    assert ok, reason  # the start may change: it applies at the next reset
    graph.ok(f"{SIM}/resume")
    outcome = graph.outcome(trial)
    assert outcome["start_x"] == "0.0", outcome  # this trial kept its start
    ((ok, reason),) = probe.set_params(SIM, {"L_L": 0.1})
    assert ok, reason
    assert graph.status()["pending"], graph.status()
    changed = graph.new_trial()
    status = graph.wait_status(changed, "ready")
    assert status["input.L_L"] == "0.1" and status["input.x_i"] == "0.01"
    graph.controller_sees(changed)
    request = GetParameters.Request(names=["L_L"])
    (value,) = probe.call(GetParameters, f"{CTL}/get_parameters", request).values
    assert value.double_value == 0.1  # the controller follows the sim's trial inputs
    ok, reason = probe.set_params_atomically(SIM, {"L_L": 0.12, "x_i": 0.0, "y_i": 0.12})
    assert ok, reason
    graph.new_trial()


# ---------------------------------------------------------------------- services
def test_bad_service_calls_are_refused(graph: Graph) -> None:
    assert "not paused" in graph.refused(f"{SIM}/resume")
    assert "not paused" in graph.refused(f"{SIM}/step")
    graph.ok(f"{SIM}/pause")
    assert "already paused" in graph.refused(f"{SIM}/pause")
    graph.ok(f"{SIM}/resume")
    assert "nothing to stop" in graph.refused(f"{CTL}/stop")

    trial = graph.new_trial()
    graph.controller_sees(trial)
    graph.ok(f"{SIM}/pause")
    graph.ok(f"{CTL}/start_grasp")
    assert "running" in graph.refused(f"{CTL}/start_grasp")
    assert "running" in graph.refused(f"{CTL}/open")
    graph.ok(f"{SIM}/step")
    graph.wait_status(trial, "running")
    # slow real time: the trial stays running, unpaused, for a long time
    results = graph.probe.set_params(SIM, {"real_time_factor": 0.02})
    results += graph.probe.set_params(SIM, {"mode": "realtime"})
    assert all(ok for ok, _ in results), results
    graph.ok(f"{SIM}/resume")
    assert "running" in graph.refused(f"{SIM}/reset")
    graph.ok(f"{CTL}/stop")
    graph.refused(f"{CTL}/stop")  # motors already off (or the trial already over)
    ended = graph.wait_status(trial, "ended")
    assert ended["termination"] == "motors_off"
    outcome = graph.outcome(trial)
    assert outcome["termination"] == "motors_off" and outcome["outcome"] in (
        "enveloping",
        "non_enveloping",
        "failed",
    )
    assert "not ready" in graph.refused(f"{CTL}/start_grasp")
    # the stopped hand opens back to its initial angles
    results = graph.probe.set_params(SIM, {"mode": "lockstep", "real_time_factor": 1.0})
    assert all(ok for ok, _ in results), results
    graph.ok(f"{CTL}/open")

    def opened() -> bool:
        return any(
            values_of(m).get("finger_1") == "open" for m in graph.probe.messages["/grasp/phase"]
        )

    graph.probe.spin_until(opened, TIMEOUT, "the hand to open")
    q0 = list(GraspInputs().q_initial)

    def at_q0() -> bool:  # the last state may arrive after the phase message
        last = graph.probe.messages["/joint_states"][-1]
        return bool(list(last.position) == pytest.approx(q0, abs=1e-9))

    graph.probe.spin_until(at_q0, TIMEOUT, "the joints back at their initial angles")
    assert graph.sim.poll() is None and graph.controller.poll() is None


def test_pause_and_step_run_exact_ticks(graph: Graph) -> None:
    probe = graph.probe
    trial = graph.new_trial()
    graph.controller_sees(trial)
    start_ns = int(graph.wait_status(trial, "ready")["trial_start_ns"])
    graph.ok(f"{SIM}/pause")
    ((ok, reason),) = probe.set_params(SIM, {"step_count": 7})
    assert ok, reason
    graph.ok(f"{CTL}/start_grasp")
    graph.ok(f"{SIM}/step")

    def ticks() -> int:
        return sum(nanoseconds(m.header.stamp) > start_ns for m in probe.messages["/joint_states"])

    probe.spin_until(lambda: ticks() >= 7, TIMEOUT, "7 ticks")
    probe.spin_for(1.0)
    assert ticks() == 7
    graph.ok(f"{SIM}/resume")
    assert graph.outcome(trial)["outcome"] == "enveloping"
    ((ok, reason),) = probe.set_params(SIM, {"step_count": 1})
    assert ok, reason


# ---------------------------------------------------------------------- topics
def test_trial_id_clock_and_markers(graph: Graph) -> None:
    probe = graph.probe
    trial = graph.new_trial()
    probe.spin_until(
        lambda: any(m.data == trial for m in probe.messages["/trial_id"]),
        TIMEOUT,
        f"/trial_id {trial}",
    )
    markers = probe.messages["/hand/markers"][-1].markers
    by_ns = {(m.ns, m.id): m for m in markers}
    inputs = GraspInputs()
    frames = {ns: m.header.frame_id for (ns, _), m in by_ns.items()}
    assert frames == {
        "palm": "palm",
        "workspace": "palm",
        "link_A": "link_A",
        "link_B": "link_B",
        "link_C": "link_C",
        "link_D": "link_D",
        "object": "object",
    }
    assert all(m.frame_locked for m in markers if m.header.frame_id != "palm")
    assert by_ns[("link_A", 0)].scale.x == pytest.approx(inputs.L_L)  # the link's real length
    assert by_ns[("link_A", 0)].pose.position.x == pytest.approx(0.5 * inputs.L_L)
    assert by_ns[("link_A", 0)].scale.y == pytest.approx(2 * inputs.E_1)
    assert by_ns[("object", 0)].scale.x == pytest.approx(2 * inputs.R)
    assert {m.ns for m in markers} >= {"palm", "link_A", "link_B", "link_C", "link_D", "object"}
    clocks = [nanoseconds(m.clock) for m in probe.messages["/clock"]]
    assert clocks == sorted(clocks) and clocks, "sim time never goes back"


def test_example_client_prints_enveloping(graph: Graph) -> None:
    graph.new_trial()
    proc = subprocess.run(
        [sys.executable, str(REPO / "examples" / "grasp_client.py"), "--timeout", "100"],
        cwd=REPO,
        env=node_env(graph.procs.domain_id),
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
        check=False,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "at (0, 0.12) m: enveloping" in proc.stdout, proc.stdout


def test_realtime_grasp_completes(graph: Graph) -> None:
    graph.new_trial()
    results = graph.probe.set_params(SIM, {"mode": "realtime"})
    assert all(ok for ok, _ in results), results
    try:
        result = graph.client.grasp_at(0.0, 0.12, timeout=TIMEOUT)
    finally:
        graph.probe.set_params(SIM, {"mode": "lockstep"})
    assert result.outcome in ("enveloping", "non_enveloping", "failed")
    assert result.termination in ("motors_off", "left_workspace", "time_cap")


# ---------------------------------------------------------------------- CDR
def test_packed_messages_decode_with_rclpy_and_rosbags() -> None:
    """The per-tick messages are packed by hand: rclpy and rosbags must read them."""
    from geometry_msgs.msg import PointStamped, PoseStamped, TwistStamped, WrenchStamped
    from rclpy.serialization import deserialize_message, serialize_message
    from rosbags.typesys import Stores, get_typestore
    from std_msgs.msg import UInt8

    from gripper_sim.model.engine import Engine
    from gripper_sim.protocol import messages as m
    from gripper_sim.protocol import scene

    store = get_typestore(Stores.ROS2_JAZZY)
    engine = Engine(GraspInputs(x_i=0.0, y_i=0.09))
    engine.reset()
    for _ in range(3000):  # close the lower links until they touch the disk
        engine.step([1.0, 1.0, 0.0, 0.0])
        if engine.contact:
            break
    t = m.split_ns(12_345_678_901)
    pose, twist = m.object_cdr(engine, t)
    packed = [
        (m.joint_state_cdr(engine, t), JointState, "sensor_msgs/msg/JointState"),
        (m.joint_command_cdr(t, [1.0, 0.0, 0.0, -0.5]), JointState, "sensor_msgs/msg/JointState"),
        (m.clock_cdr(t), Clock, "rosgraph_msgs/msg/Clock"),
        (pose, PoseStamped, "geometry_msgs/msg/PoseStamped"),
        (twist, TwistStamped, "geometry_msgs/msg/TwistStamped"),
        (m.contact_state_cdr(engine.contact), UInt8, "std_msgs/msg/UInt8"),
    ]
    contact = scene.contact_markers_cdr(
        GraspInputs(),
        t,
        engine.contact,
        engine.contact_forces.tolist(),
        engine.contact_points.tolist(),
        engine.contact_normals.tolist(),
        "finger 1: lower, finger 2: lower",
    )
    for markers in (scene.hand_markers_cdr(GraspInputs(), t), contact):
        packed.append((markers, MarkerArray, "visualization_msgs/msg/MarkerArray"))
    for _, wrench, point in m.contact_cdr(engine, t, range(5)):
        packed += [(wrench, WrenchStamped, "geometry_msgs/msg/WrenchStamped")]
        packed += [(point, PointStamped, "geometry_msgs/msg/PointStamped")]
    for data, cls, name in packed:
        msg = deserialize_message(data, cls)
        store.deserialize_cdr(data, name)  # raises on a size or layout mismatch
        stamp = msg.clock if cls is Clock else getattr(getattr(msg, "header", None), "stamp", None)
        if stamp is not None:
            assert (stamp.sec, stamp.nanosec) == t
    js = deserialize_message(packed[0][0], JointState)
    assert list(js.name) == ["joint_A", "joint_B", "joint_C", "joint_D"]
    assert list(js.position) == engine.q.tolist() and list(js.effort) == engine.effort.tolist()
    assert engine.contact != 0  # the disk is touched: the wrenches carry forces
    assert m.JOINT_STATE_CDR.unpack(serialize_message(js)) is not None  # rclpy's padding
