"""`grasp_controller`: the triggered drive of both fingers on the measured joint states.

Runs the engine's `Drive` on every /joint_states message (efforts are the resisting
torques) and answers it on /joint_commands, stamped with the state's stamp; a state it has
answered already (lockstep republishes an unanswered one) gets the same command again, the
drive stepping once per tick. When both
motors are off and the sim reports the trial's end on /trial/status, the outcome is
classified with `classify_pose` (the check `simulate()` ends with) and published on
/grasp/outcome. Services and topics: docs/ROS.md ("grasp_controller").
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any, NamedTuple

from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from ..core import layout as L
from ..errors import InputError
from ..model.engine import REASONS, Drive, classify_pose
from ..model.params import JOINT_NAMES, GraspInputs
from ..protocol import messages as m
from ..protocol import status as ps
from ..protocol.parameters import FIELDS, START_FIELDS, differing, inputs_from_values, to_ros
from . import msgs as rm
from .gripper_action import GripperActionServer
from .parameters import (
    apply_changes,
    coerce_numbers,
    declare_grasp_parameters,
    grasp_inputs,
    refusal,
)
from .spin import declare_executor_parameter, run_nodes

__all__ = ["GraspController", "IDLE", "GRASPING", "FINISHING", "OPENING", "main"]

IDLE, GRASPING, FINISHING, OPENING = "idle", "grasping", "finishing", "opening"
#: Reasons of the trial ends the sim detects (the same text as `simulate()`).
END_REASONS = {
    "left_workspace": REASONS[L.REASON_LEFT_WORKSPACE],
    "time_cap": REASONS[L.REASON_TIME_CAP],
}
OPEN_TOL = 1e-9  # rad: a joint this close to its initial angle is open
OPEN_STALL_TICKS = 200  # opening gives up after this many states without progress
_LEVEL = {
    "enveloping": DiagnosticStatus.OK,
    "non_enveloping": DiagnosticStatus.WARN,
    "failed": DiagnosticStatus.ERROR,
}


class Joints(NamedTuple):
    """One /joint_states message: stamp (ns and (sec, nanosec)), positions, efforts."""

    ns: int
    stamp: m.Stamp
    position: tuple[float, ...]
    effort: tuple[float, ...]


class GraspController(Node):
    """Drives the joints from /joint_states; publishes phases and the grasp outcome."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("grasp_controller", **kwargs)
        declare_grasp_parameters(self)
        declare_executor_parameter(self)
        self._inputs = grasp_inputs(self)  # InputError: exit 2
        self._drive = Drive(self._inputs)
        self._warm_up()
        self._state = IDLE
        self._adopting = False
        self._sim: dict[str, str] | None = None  # last /trial/status key-values
        self._trial = 0  # the trial being grasped (or opened)
        self._request_id = ""  # the client's request id of that trial (protocol.status)
        self._trial_inputs = self._inputs
        self._start_ns = 0
        self._answered_ns = -1
        self._sent: tuple[int, bytes] = (-1, b"")  # stamp (ns) and CDR of the last command
        self._last: Joints | None = None  # the latest /joint_states
        self._last_ns = -1
        self._phases = self._drive.phases
        self._open_best = 0.0
        self._open_idle = 0

        self._cmd_pub = self.create_publisher(JointState, m.JOINT_COMMANDS, rm.DATA_QOS)
        self._phase_pub = self.create_publisher(DiagnosticStatus, m.GRASP_PHASE, rm.latched_qos(10))
        self._outcome_pub = self.create_publisher(
            DiagnosticStatus, m.GRASP_OUTCOME, rm.latched_qos(10)
        )
        self.create_subscription(JointState, m.JOINT_STATES, self._on_joints, rm.DATA_QOS, raw=True)
        self.create_subscription(
            DiagnosticStatus, m.TRIAL_STATUS, self._on_status, rm.latched_qos(10)
        )
        self.create_service(Trigger, "~/start_grasp", self._on_start)
        self.create_service(Trigger, "~/stop", self._on_stop)
        self.create_service(Trigger, "~/open", self._on_open)
        self._gripper_action = GripperActionServer(  # control_msgs GripperCommand
            self, start=self._on_start, stop=self._on_stop, open_=self._on_open
        )
        self.add_pre_set_parameters_callback(coerce_numbers)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._publish_phase()
        self.get_logger().info("ready: waiting for /trial/status from gripper_sim")

    def _warm_up(self) -> None:
        """Compile the drive and the classification now, not during the first grasp."""
        q0 = self._inputs.q_initial
        self._drive.update(q0, (0.0, 0.0, 0.0, 0.0))
        self._drive.reset()
        classify_pose(self._inputs, q0, self._inputs.x_i, self._inputs.y_i)

    # ------------------------------------------------------------------ parameters
    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        grasp = [p for p in params if p.name in FIELDS]
        if not grasp:
            return SetParametersResult(successful=True)
        if not self._adopting:
            if self._sim is not None:
                return SetParametersResult(
                    successful=False,
                    reason=(
                        f"{grasp[0].name}: the controller follows the inputs of gripper_sim's "
                        "trial; set it on /gripper_sim and call /gripper_sim/reset"
                    ),
                )
            moving = [p.name for p in grasp if p.name not in START_FIELDS]
            if moving and self._state != IDLE:
                return SetParametersResult(
                    successful=False,
                    reason=f"{moving[0]} cannot change while the controller is {self._state}",
                )
        try:
            self._inputs = apply_changes(self._inputs, grasp)
        except InputError as exc:
            return refusal(exc)
        return SetParametersResult(successful=True)

    def _adopt(self, inputs: GraspInputs) -> None:
        """Make this node's GraspInputs parameters equal to the sim's trial inputs."""
        changed = differing(self._inputs, inputs)
        if not changed:
            return
        self._adopting = True
        try:
            result = self.set_parameters_atomically(
                [Parameter(n, value=to_ros(n, getattr(inputs, n))) for n in changed]
            )
        finally:
            self._adopting = False
        if not result.successful:  # cannot happen: the sim validated the same inputs
            self.get_logger().error(f"cannot follow gripper_sim's inputs: {result.reason}")
        self._inputs = inputs
        self.get_logger().info(f"following gripper_sim's trial inputs: {', '.join(changed)}")

    # ------------------------------------------------------------------ sim status
    def _on_status(self, msg: DiagnosticStatus) -> None:
        values = rm.values_of(msg)
        try:
            trial = int(values["trial_id"])
            inputs = inputs_from_values(values)
        except (KeyError, ValueError, InputError) as exc:
            self.get_logger().error(f"ignoring a malformed {m.TRIAL_STATUS}: {exc}")
            return
        previous = self._sim
        self._sim = values
        seen = previous is not None and (previous["trial_id"], previous["state"]) == (
            values["trial_id"],
            values["state"],
        )
        if self._state in (GRASPING, FINISHING):
            if trial != self._trial:
                self._finish_aborted(trial)
            elif values["state"] == "ended":
                self._finish(values)
        elif self._state == OPENING and trial != self._trial:
            self._set_state(IDLE)
        if self._state == IDLE:
            self._adopt(inputs)
        if not seen:
            self._publish_phase()

    # ------------------------------------------------------------------ joint states
    def _on_joints(self, data: bytes) -> None:
        joints = self._parse(data)
        if joints is None:
            return
        ns = joints.ns
        self._last, self._last_ns = joints, ns
        self._gripper_action.joint_state(ns, joints.position, joints.effort)
        if ns == self._sent[0] and self._state != IDLE:
            # The same state again: in lockstep the sim republishes a state it has no answer
            # to (the command was lost, e.g. before discovery completed). Send the same
            # command again; stepping the drive a second time would break the equivalence
            # with simulate() (one drive update per tick).
            self._cmd_pub.publish(self._sent[1])
            return
        if ns <= self._answered_ns or ns < self._start_ns:
            return
        if self._state in (GRASPING, FINISHING):
            self._answer_grasp(joints)
        elif self._state == OPENING:
            self._answer_open(joints)

    def _parse(self, data: bytes) -> Joints | None:
        parsed = m.JOINT_STATE_CDR.unpack(data)
        if parsed is not None:  # the layout sim_node publishes
            (sec, nanosec), position, _, effort = parsed
            t = (int(sec), int(nanosec))
            ns = t[0] * 1_000_000_000 + t[1]
            return Joints(ns, t, tuple(map(float, position)), tuple(map(float, effort)))
        msg = deserialize_message(data, JointState)
        names = list(msg.name)
        try:
            idx = [names.index(j) for j in JOINT_NAMES]
            position = tuple(float(msg.position[i]) for i in idx)
            effort = tuple(float(msg.effort[i]) for i in idx)
        except (ValueError, IndexError):
            self.get_logger().warning(
                f"{m.JOINT_STATES} lacks positions/efforts of {list(JOINT_NAMES)}",
                throttle_duration_sec=5.0,
            )
            return None
        t = (int(msg.header.stamp.sec), int(msg.header.stamp.nanosec))
        return Joints(rm.nanoseconds(msg.header.stamp), t, position, effort)

    def _command(self, joints: Joints, velocities: Sequence[float]) -> None:
        """Publish the command answering `joints` and keep it for a republished state."""
        data = m.joint_command_cdr(joints.stamp, velocities)
        self._cmd_pub.publish(data)
        self._sent = (joints.ns, data)

    def _answer_grasp(self, joints: Joints) -> None:
        cmd = self._drive.update(joints.position, joints.effort)
        self._command(joints, cmd.tolist())
        self._answered_ns = joints.ns
        ns = joints.ns
        phases = self._drive.phases
        if phases != self._phases:
            self._phases = phases
            if self._drive.motors_off:
                self._state = FINISHING
            self._publish_phase(ns)

    def _answer_open(self, joints: Joints) -> None:
        q0 = self._trial_inputs.q_initial
        dt = self._trial_inputs.dt
        omegas = self._trial_inputs.omegas
        q = joints.position
        ns = joints.ns
        cmd = [0.0, 0.0, 0.0, 0.0]
        for lower, upper in ((0, 2), (1, 3)):  # upper link first: closing in reverse
            for j in (upper, lower):
                gap = q[j] - q0[j]
                if gap > OPEN_TOL:
                    cmd[j] = -min(omegas[j], gap / dt)
                    break
        self._command(joints, cmd)
        self._answered_ns = ns
        left = sum(max(0.0, q[j] - q0[j]) for j in range(4))
        if left < self._open_best - 1e-12:
            self._open_best, self._open_idle = left, 0
        else:
            self._open_idle += 1
        if not any(cmd):
            self._set_state(IDLE, ns, opened=True)
        elif self._open_idle > OPEN_STALL_TICKS:
            self._command(joints, [0.0] * 4)
            self.get_logger().warning("opening made no progress: the joints are blocked")
            self._set_state(IDLE, ns)

    # ------------------------------------------------------------------ outcome
    def _finish(self, values: dict[str, str]) -> None:
        termination = values["termination"]
        q = [float(v) for v in values["q"].split(",")]
        x, y, theta = (float(values[k]) for k in ("x", "y", "theta"))
        outcome, reason, contacts = classify_pose(self._trial_inputs, q, x, y)
        if termination in END_REASONS:
            outcome, reason = "failed", END_REASONS[termination]
        self._publish_outcome(
            outcome,
            reason,
            termination,
            final=(x, y, theta),
            time=float(values["t"]),
            steps=int(values["tick"]),
            contacts=contacts,
        )

    def _finish_aborted(self, new_trial: int) -> None:
        self._publish_outcome(
            "failed",
            f"trial {self._trial} was reset (now trial {new_trial}) before the grasp ended",
            "reset",
            final=(float("nan"),) * 3,
            time=float("nan"),
            steps=0,
            contacts=[],
        )

    def _publish_outcome(
        self,
        outcome: str,
        reason: str,
        termination: str,
        *,
        final: tuple[float, float, float],
        time: float,
        steps: int,
        contacts: list[str],
    ) -> None:
        if not self._drive.motors_off:
            self._drive.stop()
        start = self._trial_inputs
        values: dict[str, Any] = {
            "outcome": outcome,
            "reason": reason,
            "termination": termination,
            ps.TRIAL_ID: self._trial,
            ps.REQUEST_ID: self._request_id,
            "start_x": start.x_i,
            "start_y": start.y_i,
            "final_x": final[0],
            "final_y": final[1],
            "final_theta": final[2],
            "time": time,
            "steps": steps,
            "contacts": ",".join(contacts),
        }
        level = _LEVEL.get(outcome, DiagnosticStatus.ERROR)
        self._outcome_pub.publish(rm.status("grasp_controller: outcome", outcome, values, level))
        self.get_logger().info(
            f"trial {self._trial}: {outcome} ({reason}) after {time:.3f} s, "
            f"object at ({final[0]:.4f}, {final[1]:.4f}) m"
        )
        self._set_state(IDLE)

    # ------------------------------------------------------------------ phases
    def _set_state(self, state: str, ns: int = -1, *, opened: bool = False) -> None:
        self._state = state
        self._phases = self._drive.phases
        self._publish_phase(ns, opened=opened)

    def _publish_phase(self, ns: int = -1, *, opened: bool = False) -> None:
        f1, f2 = ("opening", "opening") if self._state == OPENING else self._phases
        if opened:
            f1 = f2 = "open"
        sim = self._sim or {}
        values = {
            "state": self._state,
            "finger_1": f1,
            "finger_2": f2,
            "trial_id": self._trial,
            "stamp_ns": ns if ns >= 0 else self._last_ns,
            ps.SIM_TRIAL_ID: sim.get(ps.TRIAL_ID, ""),
            ps.SIM_STATE: sim.get(ps.STATE, ""),
            ps.SIM_REQUEST_ID: sim.get(ps.REQUEST_ID, ""),
        }
        msg = rm.status("grasp_controller: phase", f"{f1}/{f2}", values)
        self._phase_pub.publish(msg)

    # ------------------------------------------------------------------ services
    def _refuse(self, response: Trigger.Response, why: str) -> Trigger.Response:
        response.success = False
        response.message = why
        return response

    def _on_start(self, request: Trigger.Request, response: Trigger.Response) -> Any:
        # A start is executed only on a READY trial: a repeated one is refused, never run twice.
        sim = self._sim
        if self._state in (GRASPING, FINISHING):
            return self._refuse(
                response, f"a grasp of trial {self._trial} is running; call ~/stop first"
            )
        if self._state == OPENING:
            return self._refuse(response, "the hand is opening; wait until it is open")
        if sim is None:
            return self._refuse(
                response, f"no {m.TRIAL_STATUS} from gripper_sim yet: is sim_node running?"
            )
        trial, state = int(sim["trial_id"]), sim["state"]
        if state != "ready":
            return self._refuse(
                response,
                f"gripper_sim's trial {trial} is {state}, not ready; call /gripper_sim/reset "
                "for a new trial",
            )
        if sim.get("pending"):
            return self._refuse(
                response,
                f"gripper_sim's parameters changed since trial {trial} was set up "
                f"({sim['pending']}); call /gripper_sim/reset first",
            )
        inputs = inputs_from_values(sim)
        if inputs != self._trial_inputs:
            self._drive = Drive(inputs)
        self._drive.reset()
        self._trial_inputs = inputs
        self._trial = trial
        self._request_id = sim.get(ps.REQUEST_ID, "")
        self._start_ns = int(sim["trial_start_ns"])
        self._answered_ns = -1
        self._sent = (-1, b"")
        self._set_state(GRASPING)
        last = self._last
        if last is not None and last.ns >= self._start_ns:
            self._answer_grasp(last)
        response.success = True
        response.message = f"grasping trial {trial}"
        return response

    def _on_stop(self, request: Trigger.Request, response: Trigger.Response) -> Any:
        if self._state == GRASPING:
            self._drive.stop()
            self._set_state(FINISHING)
            last = self._last
            if last is not None and last.ns >= self._start_ns:
                self._command(last, [0.0] * 4)
            response.success = True
            response.message = f"motors off: trial {self._trial} ends where it is"
            return response
        if self._state == OPENING:
            if self._last is not None:
                self._command(self._last, [0.0] * 4)
            self._set_state(IDLE)
            response.success, response.message = True, "opening stopped"
            return response
        if self._state == FINISHING:
            return self._refuse(response, "both motors are already off; the trial is ending")
        return self._refuse(response, "nothing to stop: no grasp is running")

    def _on_open(self, request: Trigger.Request, response: Trigger.Response) -> Any:
        if self._state in (GRASPING, FINISHING):
            return self._refuse(
                response, f"a grasp of trial {self._trial} is running; call ~/stop first"
            )
        if self._state == OPENING:
            return self._refuse(response, "already opening")
        last, sim = self._last, self._sim
        if last is None or sim is None:
            return self._refuse(response, f"no {m.JOINT_STATES} from gripper_sim yet")
        inputs = inputs_from_values(sim)
        q0 = inputs.q_initial
        if all(q - q0[j] <= OPEN_TOL for j, q in enumerate(last.position)):
            response.success, response.message = True, "already open"
            return response
        self._trial_inputs = inputs
        self._trial = int(sim["trial_id"])
        self._request_id = sim.get(ps.REQUEST_ID, "")
        self._start_ns = 0
        self._open_best = float("inf")
        self._open_idle = 0
        self._set_state(OPENING)
        self._answer_open(last)
        response.success, response.message = True, "opening to the initial angles"
        return response


def main(args: Sequence[str] | None = None) -> int:
    """Run `grasp_controller` until SIGINT/SIGTERM; the exit status."""
    return run_nodes([GraspController], "grasp_controller", args)


if __name__ == "__main__":
    sys.exit(main())
