"""`GraspClient`: run grasps on a running sim_node + grasp_controller from any rclpy node.

    client = GraspClient(node)
    result = client.grasp_at(0.0, 0.12, timeout=60.0)
    print(result.outcome, result.reason, result.final, result.time)

`grasp_at` sets x_i, y_i on the sim (one SetParametersAtomically call), resets it,
waits until the controller has seen the new trial, starts the grasp and waits for the
trial's /grasp/outcome. `gripper_command` sends the controller's
control_msgs/GripperCommand action instead (docs/ROS.md, "GripperCommand") and returns
its result and status. Every call uses `call_async`; by default the client spins the
node's executor (or a private one) until the answer is in. If another thread spins the
node already, pass `spin=False`. Failures raise `RosError` (service missing, timeout,
refused call) or `InputError` (the sim refused the start position).

A request without an answer after `resend_after` s is sent again: right after discovery
a DDS server can drop its response because its response writer has not matched this
client's reader yet (rmw_fastrtps waits 100 ms for that, less than discovery takes on a
loaded machine). Setting the start is safe to repeat; a reset is repeated only while the
sim's /trial/status shows no new trial, start_grasp only while the controller's
/grasp/phase shows no grasp of the trial.
"""

from __future__ import annotations

import math
import re
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from action_msgs.msg import GoalStatus, GoalStatusArray
from control_msgs.action import GripperCommand
from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.action import ActionClient
from rclpy.action.client import ClientGoalHandle
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger
from unique_identifier_msgs.msg import UUID

from ..errors import InputError, RosError
from ..protocol.messages import GRASP_OUTCOME, GRASP_PHASE, TRIAL_STATUS
from .msgs import latched_qos, values_of

__all__ = ["GraspResult", "GripperCommandResult", "GraspClient"]

_TRIAL = re.compile(r"^trial (\d+)\b")
_GRASPING = re.compile(r"^grasping trial (\d+)\b")


@dataclass(frozen=True)
class GraspResult:
    """The outcome of one grasp, as /grasp/outcome reports it (SI units, frame `palm`)."""

    trial_id: int
    outcome: str  # enveloping | non_enveloping | failed
    reason: str
    termination: str  # motors_off | left_workspace | time_cap | reset
    start: tuple[float, float]  # m
    final: tuple[float, float, float]  # x, y (m), theta (rad)
    time: float  # s of sim time
    steps: int
    contacts: tuple[str, ...]

    @classmethod
    def from_status(cls, msg: DiagnosticStatus) -> GraspResult:
        v = values_of(msg)
        return cls(
            trial_id=int(v["trial_id"]),
            outcome=v["outcome"],
            reason=v["reason"],
            termination=v["termination"],
            start=(float(v["start_x"]), float(v["start_y"])),
            final=(float(v["final_x"]), float(v["final_y"]), float(v["final_theta"])),
            time=float(v["time"]),
            steps=int(v["steps"]),
            contacts=tuple(c for c in v["contacts"].split(",") if c),
        )


@dataclass(frozen=True)
class GripperCommandResult:
    """How a GripperCommand goal ended: its status and the result's fields."""

    status: str  # succeeded | aborted | canceled
    position: float  # m, the opening
    effort: float  # N m
    stalled: bool
    reached_goal: bool


#: rcl_action's goal status QoS: reliable, transient local, keep last 1.
STATUS_QOS = QoSProfile(
    depth=1,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
_CANCEL_SEEN = (GoalStatus.STATUS_CANCELING, GoalStatus.STATUS_CANCELED)
_GOAL_STATUS = {
    GoalStatus.STATUS_SUCCEEDED: "succeeded",
    GoalStatus.STATUS_ABORTED: "aborted",
    GoalStatus.STATUS_CANCELED: "canceled",
}


class GraspClient:
    """Grasps through the sim's and the controller's services (see the module docstring)."""

    def __init__(
        self,
        node: Node,
        *,
        sim: str = "/gripper_sim",
        controller: str = "/grasp_controller",
        executor: Executor | None = None,
        spin: bool = True,
        resend_after: float = 2.0,
    ) -> None:
        if not (math.isfinite(resend_after) and resend_after > 0.0):
            raise InputError("resend_after", resend_after, "a positive number of s")
        self._resend_s = float(resend_after)
        self._node = node
        self._sim = sim
        self._controller = controller
        self._executor: Executor | None = None
        if spin:
            self._executor = executor or node.executor
            if self._executor is None:
                self._executor = SingleThreadedExecutor(context=node.context)
                self._executor.add_node(node)
        self._params = node.create_client(
            SetParametersAtomically, f"{sim}/set_parameters_atomically"
        )
        self._reset = node.create_client(Trigger, f"{sim}/reset")
        self._start = node.create_client(Trigger, f"{controller}/start_grasp")
        self._action: ActionClient | None = None  # GripperCommand, created when first used
        self._goal_status: dict[bytes, int] = {}  # goal id -> latest GoalStatus.status
        self._outcomes: dict[int, GraspResult] = {}
        self._seen: tuple[int, str] = (0, "")  # (sim trial, sim state) the controller saw
        self._driving = 0  # the latest trial the controller has reported grasping
        self._sim_trial = 0  # the latest trial the sim's /trial/status has reported
        self._subs = [
            node.create_subscription(
                DiagnosticStatus, GRASP_OUTCOME, self._on_outcome, latched_qos(10)
            ),
            node.create_subscription(
                DiagnosticStatus, GRASP_PHASE, self._on_phase, latched_qos(10)
            ),
            node.create_subscription(
                DiagnosticStatus, TRIAL_STATUS, self._on_status, latched_qos(10)
            ),
        ]

    # ------------------------------------------------------------------ callbacks
    def _on_outcome(self, msg: DiagnosticStatus) -> None:
        try:
            result = GraspResult.from_status(msg)
        except (KeyError, ValueError):
            self._node.get_logger().warning(f"ignoring a malformed {GRASP_OUTCOME}")
            return
        self._outcomes[result.trial_id] = result

    def _on_status(self, msg: DiagnosticStatus) -> None:
        trial = values_of(msg).get("trial_id", "")
        if trial.isdigit():
            self._sim_trial = max(self._sim_trial, int(trial))

    def _on_phase(self, msg: DiagnosticStatus) -> None:
        v = values_of(msg)
        if v.get("sim_trial_id"):
            self._seen = (int(v["sim_trial_id"]), v.get("sim_state", ""))
        if v.get("state") in ("grasping", "finishing") and v.get("trial_id"):
            self._driving = max(self._driving, int(v["trial_id"]))

    # ------------------------------------------------------------------ waiting
    def _spin_until(self, done: Callable[[], bool], deadline: float, what: str) -> None:
        while not done():
            left = deadline - time.monotonic()
            if left <= 0.0:
                raise RosError(f"timed out waiting for {what}")
            if self._executor is not None:
                self._executor.spin_once(timeout_sec=min(0.05, left))
            else:
                time.sleep(min(0.005, left))

    def _call(
        self,
        client: Any,
        request: Any,
        deadline: float,
        settled: Callable[[], bool] | None = None,
    ) -> tuple[Any, int]:
        """The first answer to `request` and the number of requests sent. The request is
        sent again every `resend_after` s without an answer; with `settled`, only while
        `settled()` is false, and the answer is None once `settled()` is true without one
        (its effect has been seen: the answer itself was lost)."""
        name = client.srv_name
        self._spin_until(client.service_is_ready, deadline, f"service {name}")
        futures = [client.call_async(request)]

        def answered() -> bool:
            return any(f.done() for f in futures) or (settled is not None and settled())

        try:
            while not answered():
                if time.monotonic() >= deadline:
                    raise RosError(f"timed out waiting for {name} ({len(futures)} requests)")
                try:
                    resend_at = min(deadline, time.monotonic() + self._resend_s)
                    self._spin_until(answered, resend_at, f"the answer of {name}")
                except RosError:
                    if time.monotonic() < deadline:
                        futures.append(client.call_async(request))
        finally:
            for f in futures:
                if not f.done():
                    client.remove_pending_request(f)
        first = next((f for f in futures if f.done()), None)
        if first is None:
            return None, len(futures)
        exc = first.exception()
        if exc is not None:
            raise RosError(f"{name} failed: {exc}")
        return first.result(), len(futures)

    def _start_grasp(self, trial: int, deadline: float) -> int:
        """start_grasp for `trial` or later, repeated while the controller reports no such
        grasp; returns the trial the controller grasps."""

        def started() -> bool:
            return self._driving >= trial or trial in self._outcomes

        response, sent = self._call(self._start, Trigger.Request(), deadline, started)
        if response is None:  # the grasp runs: only the answer was lost
            return max(self._driving, trial)
        match = _GRASPING.match(str(response.message))
        if response.success and match is not None:
            return int(match.group(1))
        if response.success:
            raise RosError(f"{self._start.srv_name} answered {response.message!r}: no trial id")
        if sent > 1:  # an earlier request may have started it: its phase is on its way
            try:
                self._spin_until(started, min(deadline, time.monotonic() + self._resend_s), "")
                return max(self._driving, trial)
            except RosError:
                pass
        raise RosError(f"{self._start.srv_name} refused: {response.message}")

    # ------------------------------------------------------------------ grasps
    def set_start(self, x: float, y: float, timeout: float = 10.0) -> None:
        """Set x_i, y_i (m) on the sim in one atomic call; InputError if it refuses them."""
        deadline = time.monotonic() + timeout
        request = SetParametersAtomically.Request()
        request.parameters = [
            Parameter("x_i", value=float(x)).to_parameter_msg(),
            Parameter("y_i", value=float(y)).to_parameter_msg(),
        ]
        response, _ = self._call(self._params, request, deadline)
        if not response.result.successful:
            raise InputError("x_i, y_i", (x, y), response.result.reason)

    def reset(self, timeout: float = 10.0) -> int:
        """A new trial on the sim; returns its id. Sent again only while /trial/status
        (latched: the sim's current trial is known first) shows no newer trial, so a reset
        whose answer was lost is not repeated."""
        deadline = time.monotonic() + timeout
        self._spin_until(lambda: self._sim_trial > 0, deadline, f"{TRIAL_STATUS} of the sim")
        before = self._sim_trial
        response, _ = self._call(
            self._reset, Trigger.Request(), deadline, lambda: self._sim_trial > before
        )
        if response is None:  # the new trial's status came, its answer did not
            return self._sim_trial
        if not response.success:
            raise RosError(f"{self._reset.srv_name} refused: {response.message}")
        message = str(response.message)
        match = _TRIAL.match(message)
        if match is None:
            raise RosError(f"{self._reset.srv_name} answered {message!r}: no trial id")
        return int(match.group(1))

    def grasp_at(self, x: float, y: float, timeout: float = 60.0) -> GraspResult:
        """Grasp the disk starting at (x, y) m (frame `palm`); waits for the outcome."""
        if not (math.isfinite(x) and math.isfinite(y)):
            raise InputError("x_i, y_i", (x, y), "must be finite numbers in m")
        deadline = time.monotonic() + timeout
        self.set_start(x, y, timeout)
        trial = self.reset(max(0.0, deadline - time.monotonic()))
        self._spin_until(
            lambda: self._seen[0] >= trial,
            deadline,
            f"{self._controller} to see trial {trial}",
        )
        trial = self._start_grasp(trial, deadline)
        self._spin_until(lambda: trial in self._outcomes, deadline, f"the outcome of trial {trial}")
        return self._outcomes[trial]

    def _gripper(self) -> ActionClient:
        """The GripperCommand client and a subscription to its goals' status (created on
        first use)."""
        if self._action is None:
            name = f"{self._controller}/gripper_cmd"
            self._action = ActionClient(self._node, GripperCommand, name)
            self._subs.append(
                self._node.create_subscription(
                    GoalStatusArray, f"{name}/_action/status", self._on_goal_status, STATUS_QOS
                )
            )
        return self._action

    def _on_goal_status(self, msg: GoalStatusArray) -> None:
        for status in msg.status_list:
            self._goal_status[bytes(status.goal_info.goal_id.uuid)] = int(status.status)

    def send_gripper_goal(
        self,
        position: float,
        max_effort: float = 0.0,
        *,
        timeout: float = 60.0,
        on_feedback: Callable[[Any], None] | None = None,
    ) -> Any:
        """Send a GripperCommand goal (position: the opening in m; below the current one
        closes, at or above opens) to the controller's ~/gripper_cmd; the accepted goal's
        rclpy ClientGoalHandle. `on_feedback` gets every GripperCommand.Feedback. The goal
        is sent once; should its answer be lost, the goal's entry in the server's status
        topic stands for it. RosError when it is rejected or nothing says so in time."""
        if not (math.isfinite(position) and math.isfinite(max_effort)):
            raise InputError("position, max_effort", (position, max_effort), "finite numbers")
        deadline = time.monotonic() + timeout
        action = self._gripper()
        name = f"{self._controller}/gripper_cmd"
        self._spin_until(action.server_is_ready, deadline, f"action server {name}")
        goal = GripperCommand.Goal()
        goal.command.position = float(position)
        goal.command.max_effort = float(max_effort)
        goal_id = UUID(uuid=list(uuid.uuid4().bytes))
        key = bytes(goal_id.uuid)

        def feedback(msg: Any) -> None:
            if on_feedback is not None:
                on_feedback(msg.feedback)

        sent = action.send_goal_async(goal, feedback_callback=feedback, goal_uuid=goal_id)
        self._spin_until(
            lambda: sent.done() or key in self._goal_status, deadline, f"{name} to take the goal"
        )
        if not sent.done():  # accepted (its status is out), the answer was lost
            response = GripperCommand.Impl.SendGoalService.Response(accepted=True)
            return ClientGoalHandle(action, goal_id, response)
        handle = sent.result()
        if handle is None or not handle.accepted:
            raise RosError(f"{name} rejected the goal (position {position} m)")
        return handle

    def gripper_result(self, handle: Any, timeout: float = 60.0) -> GripperCommandResult:
        """Wait for the result of a goal of `send_gripper_goal`; the request is sent again
        every `resend_after` s without an answer (it is safe to repeat)."""
        deadline = time.monotonic() + timeout
        futures = [handle.get_result_async()]

        def done() -> bool:
            return any(f.done() for f in futures)

        while not done():
            try:
                resend_at = min(deadline, time.monotonic() + self._resend_s)
                self._spin_until(done, resend_at, "")
            except RosError:
                if time.monotonic() >= deadline:
                    raise RosError(
                        f"timed out waiting for the result of {self._controller}/gripper_cmd "
                        f"({len(futures)} requests)"
                    ) from None
                futures.append(handle.get_result_async())
        answer = next(f for f in futures if f.done()).result()
        result = answer.result
        return GripperCommandResult(
            status=_GOAL_STATUS.get(answer.status, f"status {answer.status}"),
            position=float(result.position),
            effort=float(result.effort),
            stalled=bool(result.stalled),
            reached_goal=bool(result.reached_goal),
        )

    def cancel_gripper_goal(self, handle: Any, timeout: float = 60.0) -> None:
        """Cancel a goal of `send_gripper_goal` (the motors stop); sent again every
        `resend_after` s until the answer or the goal's canceling status is in."""
        deadline = time.monotonic() + timeout
        key = bytes(handle.goal_id.uuid)
        futures = [handle.cancel_goal_async()]

        def done() -> bool:
            status = self._goal_status.get(key)
            return any(f.done() for f in futures) or status in _CANCEL_SEEN

        while not done():
            try:
                self._spin_until(done, min(deadline, time.monotonic() + self._resend_s), "")
            except RosError:
                if time.monotonic() >= deadline:
                    raise RosError(
                        f"timed out canceling a {GripperCommand.__name__} goal"
                    ) from None
                futures.append(handle.cancel_goal_async())
        canceling = any(f.done() and f.result().goals_canceling for f in futures)
        if not canceling and self._goal_status.get(key) not in _CANCEL_SEEN:
            raise RosError("the controller refused to cancel the goal (it has ended)")

    def gripper_command(
        self,
        position: float,
        max_effort: float = 0.0,
        *,
        timeout: float = 60.0,
        on_feedback: Callable[[Any], None] | None = None,
    ) -> GripperCommandResult:
        """`send_gripper_goal` and `gripper_result`: the goal's status and result fields;
        `timeout` (s) bounds the whole call."""
        deadline = time.monotonic() + timeout
        handle = self.send_gripper_goal(
            position, max_effort, timeout=timeout, on_feedback=on_feedback
        )
        return self.gripper_result(handle, max(0.0, deadline - time.monotonic()))

    def close(self) -> None:
        """Destroy the clients and subscriptions this object created on the node."""
        for sub in self._subs:
            self._node.destroy_subscription(sub)
        for client in (self._params, self._reset, self._start):
            self._node.destroy_client(client)
        if self._action is not None:
            self._action.destroy()
