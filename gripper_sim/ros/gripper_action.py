"""control_msgs/action/GripperCommand on grasp_controller (`~/gripper_cmd`).

The action MoveIt's gripper controllers and ros2_control's gripper action controller
send, mapped onto the controller's own commands (the Trigger services stay):

- a goal whose position is below the current opening runs ~/start_grasp (the triggered
  drive: it closes until the torque thresholds switch both fingers off); one at or above
  it runs ~/open (back to the initial angles). A refused command aborts the goal (the
  refusal in the log); a second goal while one runs is rejected;
- feedback every FEEDBACK_EVERY-th new /joint_states of the goal's trial: position (the
  opening, m), effort (N m), stalled, reached_goal (protocol/gripper_command.py);
- the result is the final joint state's fields; the goal succeeds when the grasp ends
  enveloping or non-enveloping (or the hand is open), and aborts when the grasp fails,
  the trial is reset, or the opening is blocked; /grasp/outcome says why;
- a cancel runs ~/stop (both motors off, the trial ends where it is) and the goal ends
  canceled with the state the motors stopped in.

`max_effort` is not applied: the drive's torque thresholds are the trial's parameters
(T_A..T_D or F_r); feedback and result report the torque reached instead.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from control_msgs.action import GripperCommand
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.node import Node
from rclpy.task import Future
from std_srvs.srv import Trigger

from ..errors import InputError
from ..model.params import GraspInputs
from ..protocol import messages as m
from ..protocol.gripper_command import CLOSE, OPEN, GripperState, direction, gripper_state
from ..protocol.parameters import inputs_from_values
from . import msgs as rm

__all__ = ["ACTION_NAME", "FEEDBACK_EVERY", "GripperActionServer"]

ACTION_NAME = "~/gripper_cmd"
#: Feedback on every N-th state of the goal's trial (N = 10: every 10 ms at dt = 1 ms).
FEEDBACK_EVERY = 10
TriggerHandler = Callable[[Trigger.Request, Trigger.Response], Any]


@dataclass
class _Goal:
    """The goal being executed."""

    handle: ServerGoalHandle
    position: float  # m
    kind: str  # CLOSE or OPEN
    inputs: GraspInputs
    trial: int
    start_ns: int
    done: Future = field(default_factory=Future)
    last: GripperState | None = None
    last_ns: int = -1
    states: int = 0
    final_ns: int | None = None  # stamp of the trial's last state (its ended status)
    ended: tuple[str, dict[str, str]] | None = None  # how, and the message that said so
    opening_seen: bool = False
    canceling: bool = False

    def settle(self) -> None:
        """Complete `done` once the end is known and its last state has arrived."""
        if self.ended is None or self.done.done():
            return
        if self.final_ns is not None and self.last_ns < self.final_ns:
            return
        how, values = self.ended
        self.done.set_result(("canceled" if self.canceling else how, values))


class GripperActionServer:
    """The GripperCommand action server on `node`, driving it through its Trigger
    handlers (start a grasp, stop the motors, open the hand); the node hands it every
    /joint_states message it parses (`joint_state`)."""

    def __init__(
        self, node: Node, *, start: TriggerHandler, stop: TriggerHandler, open_: TriggerHandler
    ) -> None:
        self._node = node
        self._start, self._stop, self._open = start, stop, open_
        self._goal: _Goal | None = None
        self._sim: dict[str, str] | None = None
        self._joints: tuple[int, tuple[float, ...], tuple[float, ...]] | None = None
        node.create_subscription(
            DiagnosticStatus, m.TRIAL_STATUS, self._on_status, rm.latched_qos(10)
        )
        node.create_subscription(
            DiagnosticStatus, m.GRASP_OUTCOME, self._on_outcome, rm.latched_qos(10)
        )
        node.create_subscription(
            DiagnosticStatus, m.GRASP_PHASE, self._on_phase, rm.latched_qos(10)
        )
        warm = GraspInputs()  # compile (or load) the drive's check now, not on a goal
        gripper_state(warm, warm.q_initial, (0.0,) * 4, 0.0, CLOSE)
        self._server = ActionServer(
            node,
            GripperCommand,
            ACTION_NAME,
            execute_callback=self._execute,
            goal_callback=self._on_goal,
            cancel_callback=self._on_cancel,
        )

    def destroy(self) -> None:
        self._server.destroy()

    # ------------------------------------------------------------------ topics
    def _on_status(self, msg: DiagnosticStatus) -> None:
        values = rm.values_of(msg)
        self._sim = values
        goal = self._goal
        mine = goal is not None and goal.kind == CLOSE and values.get("trial_id") == str(goal.trial)
        if goal is not None and mine and values.get("state") == "ended":
            goal.final_ns = int(values["stamp_ns"])
            goal.settle()

    def joint_state(self, ns: int, q: tuple[float, ...], effort: tuple[float, ...]) -> None:
        """A /joint_states message (stamp ns, positions rad, efforts N m), as the
        controller parsed it: feedback for the running goal."""
        self._joints = (ns, q, effort)
        goal = self._goal
        if goal is None or ns <= goal.last_ns or ns < goal.start_ns:
            return
        goal.last_ns = ns
        goal.last = gripper_state(goal.inputs, q, effort, goal.position, goal.kind)
        goal.states += 1
        if (goal.states - 1) % FEEDBACK_EVERY == 0:
            goal.handle.publish_feedback(_feedback(goal.last))
        goal.settle()

    def _on_outcome(self, msg: DiagnosticStatus) -> None:
        goal = self._goal
        if goal is None or goal.kind != CLOSE:
            return
        values = rm.values_of(msg)
        if values.get("trial_id") == str(goal.trial) and goal.ended is None:
            goal.ended = ("outcome", values)
            goal.settle()

    def _on_phase(self, msg: DiagnosticStatus) -> None:
        goal = self._goal
        if goal is None or goal.kind != OPEN or goal.ended is not None:
            return
        values = rm.values_of(msg)
        state = values.get("state")
        if state == "opening":
            goal.opening_seen = True  # an earlier "idle" still queued is not this goal's end
        elif state == "idle" and goal.opening_seen:
            goal.ended = ("opened" if values.get("finger_1") == "open" else "blocked", values)
            goal.settle()

    # ------------------------------------------------------------------ action
    def _on_goal(self, request: GripperCommand.Goal) -> GoalResponse:
        if self._goal is not None:
            self._node.get_logger().warning("GripperCommand rejected: a goal is running")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _on_cancel(self, goal_handle: ServerGoalHandle) -> CancelResponse:
        goal = self._goal
        if goal is None or goal.handle is not goal_handle:
            return CancelResponse.REJECT
        goal.canceling = True
        _, message = _call(self._stop)
        self._node.get_logger().info(f"GripperCommand canceled: {message}")
        goal.settle()  # else when the trial has ended (or the opening stopped)
        return CancelResponse.ACCEPT

    async def _execute(self, goal_handle: ServerGoalHandle) -> GripperCommand.Result:
        target = float(goal_handle.request.command.position)
        sim, joints = self._sim, self._joints
        if sim is None or joints is None:
            return self._refused(goal_handle, f"no {m.TRIAL_STATUS} and {m.JOINT_STATES} yet")
        try:
            inputs = inputs_from_values(sim)
        except (KeyError, ValueError, InputError) as exc:
            return self._refused(goal_handle, f"malformed {m.TRIAL_STATUS}: {exc}")
        kind = direction(inputs, joints[1], target)
        goal = _Goal(goal_handle, target, kind, inputs, int(sim["trial_id"]), 0)
        if kind == CLOSE:
            goal.start_ns = int(sim["trial_start_ns"])
        else:
            goal.start_ns = joints[0]
        goal.last = gripper_state(inputs, joints[1], joints[2], target, kind)
        if joints[0] >= goal.start_ns:  # the state the command will answer: feedback 0
            goal.last_ns, goal.states = joints[0], 1
            goal_handle.publish_feedback(_feedback(goal.last))
        self._goal = goal
        try:
            ok, message = _call(self._start if kind == CLOSE else self._open)
            if not ok:
                return self._refused(goal_handle, message)
            if kind == OPEN and message == "already open":
                goal.ended = ("opened", {})
                goal.settle()
            how, values = await goal.done
            result = _result(goal.last)
            if how == "canceled":
                goal_handle.canceled()
            elif how == "opened" or (how == "outcome" and values["outcome"] != "failed"):
                goal_handle.succeed()
            else:
                reason = values.get("reason", "the hand is blocked")
                self._node.get_logger().info(f"GripperCommand aborted: {reason}")
                goal_handle.abort()
            return result
        finally:
            self._goal = None

    def _refused(self, goal_handle: ServerGoalHandle, why: str) -> GripperCommand.Result:
        self._node.get_logger().warning(f"GripperCommand aborted: {why}")
        goal_handle.abort()
        return _result(self._goal.last if self._goal is not None else None)


def _call(handler: TriggerHandler) -> tuple[bool, str]:
    response = handler(Trigger.Request(), Trigger.Response())
    return bool(response.success), str(response.message)


def _feedback(state: GripperState) -> GripperCommand.Feedback:
    return GripperCommand.Feedback(
        position=state.position,
        effort=state.effort,
        stalled=state.stalled,
        reached_goal=state.reached_goal,
    )


def _result(state: GripperState | None) -> GripperCommand.Result:
    if state is None:
        return GripperCommand.Result()
    return GripperCommand.Result(
        position=state.position,
        effort=state.effort,
        stalled=state.stalled,
        reached_goal=state.reached_goal,
    )
