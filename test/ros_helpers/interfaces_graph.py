"""A lockstep sim_node + grasp_controller graph for the tests of the standard ROS 2
interfaces (/tf, /robot_description, GripperCommand), seen from a Probe in the test
process. Every wait has a generous deadline and ends as soon as its condition holds."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from ros_helpers.graph import TIMEOUT, NodeProcs, Probe
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage

from gripper_sim.ros.client import GraspClient, GripperCommandResult
from gripper_sim.ros.msgs import latched_qos, values_of
from gripper_sim.ros.tf_publisher import TF_STATIC_QOS

SIM = "/gripper_sim"
CTL = "/grasp_controller"


@dataclass
class Graph:
    procs: NodeProcs
    probe: Probe
    client: GraspClient

    def statuses(self) -> list[dict[str, str]]:
        return [values_of(m) for m in self.probe.messages["/trial/status"]]

    def wait_status(self, trial: int, state: str) -> dict[str, str]:
        def find() -> dict[str, str] | None:
            for s in self.statuses():
                if int(s["trial_id"]) == trial and s["state"] == state:
                    return s
            return None

        self.probe.spin_until(lambda: find() is not None, TIMEOUT, f"trial {trial} {state}")
        found = find()
        assert found is not None
        return found

    def ok(self, service: str) -> str:
        success, message = self.probe.trigger(service)
        assert success, f"{service} refused: {message}"
        return message

    def ready_trial(self) -> dict[str, str]:
        """A fresh ready trial that the controller has seen; its /trial/status."""
        trial = int(self.ok(f"{SIM}/reset").split()[1].rstrip(":"))
        status = self.wait_status(trial, "ready")

        def seen() -> bool:
            phases = [values_of(m) for m in self.probe.messages["/grasp/phase"]]
            return any(p.get("sim_trial_id") == str(trial) for p in phases)

        self.probe.spin_until(seen, TIMEOUT, f"grasp_controller to see trial {trial}")
        return status

    def send(self, position: float, feedback: list[Any]) -> Any:
        """Send a GripperCommand goal (GraspClient over rclpy's ActionClient); its goal
        handle, once accepted."""
        return self.client.send_gripper_goal(position, timeout=TIMEOUT, on_feedback=feedback.append)

    def result(self, handle: Any) -> GripperCommandResult:
        return self.client.gripper_result(handle, TIMEOUT)

    def cancel(self, handle: Any) -> None:
        self.client.cancel_gripper_goal(handle, TIMEOUT)


@contextmanager
def lockstep_graph(tmp: Path, domain_id: int, name: str) -> Iterator[Graph]:
    """sim_node (lockstep) and grasp_controller in `domain_id`, a probe recording what the
    tests look at and a GraspClient on it; every process must exit with status 0."""
    procs = NodeProcs(tmp, domain_id)
    probe = Probe(domain_id, name)
    try:
        probe.record(DiagnosticStatus, "/trial/status", latched_qos(10))
        probe.record(DiagnosticStatus, "/grasp/outcome", latched_qos(10))
        probe.record(DiagnosticStatus, "/grasp/phase", latched_qos(10))
        probe.record_raw(JointState, "/joint_states")
        probe.record_raw(JointState, "/joint_commands")
        probe.record_raw(TFMessage, "/tf")  # depth 1000: lossless at lockstep rates
        probe.record(TFMessage, "/tf_static", TF_STATIC_QOS)
        procs.node("sim_node", "mode:=lockstep")
        procs.node("grasp_controller")
        probe.spin_until(
            lambda: bool(probe.messages["/trial/status"]) and bool(probe.messages["/grasp/phase"]),
            TIMEOUT,
            "sim_node and grasp_controller",
        )
        client = GraspClient(probe.node, executor=probe.executor)
        yield Graph(procs, probe, client)
        client.close()
    finally:
        procs.close()
        probe.close()
    for proc in procs.procs:
        assert proc.returncode == 0, f"exit status {proc.returncode}:\n{procs.output(proc)}"
