"""`GraspClient`: run grasps on a running sim_node + grasp_controller from any rclpy node.

    client = GraspClient(node)
    result = client.grasp_at(0.0, 0.12, timeout=60.0)
    print(result.outcome, result.reason, result.final, result.time)

`grasp_at` asks the sim for a new trial at (x_i, y_i) under a request id of its own (one
SetParametersAtomically call: x_i, y_i and `trial_request`), waits until the controller
has seen that trial, starts the grasp and waits for the trial's /grasp/outcome. Every
call uses `call_async`; by default the client spins the node's executor (or a private
one) until the answer is in. If another thread spins the node already, pass
`spin=False`. `gripper_command` sends the controller's control_msgs/GripperCommand
action instead (docs/ROS.md, "GripperCommand") and returns its result and status.
Failures raise `RosError` (service missing, timeout, refused call, a trial replaced
before its end) or `InputError` (the sim refused the start position).

No trial request is ever sent twice (a goal's result and cancel requests are, being
safe to repeat). A DDS server can drop its response right after discovery
(its response writer has not matched this client's reader yet), so an answer may not
come: then the latched topics are the answer. /trial/status names the trial opened for
the request id (`request_id`, `trial_id`), /grasp/phase the trial the controller grasps;
both carry the ids in fields (gripper_sim.protocol.status). A repeated request id is
recognised by the sim (answered, never a second trial).
"""

from __future__ import annotations

import math
import os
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
from ..protocol.status import GraspOutcome, GraspPhase, TrialStatus
from .msgs import latched_qos, values_of

__all__ = ["GraspResult", "GripperCommandResult", "GraspClient", "TRIAL_REQUEST"]

TRIAL_REQUEST = "trial_request"  # sim_node's parameter (ros.sim_parameters)
_GRASPING = ("grasping", "finishing")


class GraspResult(GraspOutcome):
    """The outcome of one grasp, as /grasp/outcome reports it (SI units, frame `palm`)."""

    @classmethod
    def from_status(cls, msg: DiagnosticStatus) -> GraspResult:
        o = GraspOutcome.from_values(values_of(msg))
        return cls(**{f: getattr(o, f) for f in o.__dataclass_fields__})


@dataclass(frozen=True)
class GripperCommandResult:
    """How a GripperCommand goal ended: its status and the result's fields."""

    status: str  # succeeded | aborted | canceled
    position: float  # m, the opening
    effort: float  # N m
    stalled: bool
    reached_goal: bool


#: s between requests for a goal's result or cancel: both are safe to repeat (a result
#: request only asks; a second cancel of a canceling goal changes nothing), unlike a
#: trial's request, which is never re-sent.
ACTION_RESEND_S = 1.0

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
    ) -> None:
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
        self._start = node.create_client(Trigger, f"{controller}/start_grasp")
        self._action: ActionClient | None = None  # GripperCommand, created when first used
        self._goal_status: dict[bytes, int] = {}  # goal id -> latest GoalStatus.status
        self._prefix = f"{node.get_fully_qualified_name()}:{os.getpid()}:{uuid.uuid4().hex[:12]}"
        self._requests = 0
        self._outcomes: dict[int, GraspResult] = {}
        self._opened: dict[str, int] = {}  # request id -> the trial the sim opened for it
        self._sim_trial = 0  # the latest trial the sim's /trial/status has reported
        self._phase: GraspPhase | None = None  # the controller's latest /grasp/phase
        self._driving = 0  # the latest trial the controller has reported grasping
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

    @property
    def latest_sim_trial(self) -> int:
        """The newest trial id the sim's /trial/status has shown (0: none yet)."""
        return self._sim_trial

    # ------------------------------------------------------------------ callbacks
    def _on_outcome(self, msg: DiagnosticStatus) -> None:
        try:
            result = GraspResult.from_status(msg)
        except (KeyError, ValueError):
            self._node.get_logger().warning(f"ignoring a malformed {GRASP_OUTCOME}")
            return
        self._outcomes[result.trial_id] = result

    def _on_status(self, msg: DiagnosticStatus) -> None:
        try:
            status = TrialStatus.from_values(values_of(msg))
        except ValueError:
            self._node.get_logger().warning(f"ignoring a malformed {TRIAL_STATUS}")
            return
        self._sim_trial = max(self._sim_trial, status.trial_id)
        if status.request_id:
            self._opened.setdefault(status.request_id, status.trial_id)

    def _on_phase(self, msg: DiagnosticStatus) -> None:
        try:
            phase = GraspPhase.from_values(values_of(msg))
        except ValueError:
            self._node.get_logger().warning(f"ignoring a malformed {GRASP_PHASE}")
            return
        self._phase = phase
        if phase.state in _GRASPING:
            self._driving = max(self._driving, phase.trial_id)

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

    def _call(self, client: Any, request: Any, deadline: float, settled: Callable[[], bool]) -> Any:
        """Send `request` once; its answer, or None once `settled()` shows its effect
        without one (the answer was lost). RosError at the deadline."""
        name = client.srv_name
        self._spin_until(client.service_is_ready, deadline, f"service {name}")
        future = client.call_async(request)
        try:
            self._spin_until(
                lambda: future.done() or settled(), deadline, f"the answer of {name} or its effect"
            )
        finally:
            if not future.done():
                client.remove_pending_request(future)
        if not future.done():
            return None
        exc = future.exception()
        if exc is not None:
            raise RosError(f"{name} failed: {exc}")
        return future.result()

    # ------------------------------------------------------------------ trials
    def new_request_id(self) -> str:
        """A request id no other client (nor an earlier one of this) uses."""
        self._requests += 1
        return f"{self._prefix}:{self._requests}"

    def open_trial(
        self, x: float | None = None, y: float | None = None, timeout: float = 10.0
    ) -> int:
        """A new trial on the sim (at start (x, y) m when given); returns its id, as
        /trial/status reports it for this request's id. InputError if the sim refuses
        the start, RosError if it refuses the trial."""
        deadline = time.monotonic() + timeout
        request_id = self.new_request_id()
        request = SetParametersAtomically.Request()
        params: list[tuple[str, Any]] = []
        if x is not None and y is not None:
            params = [("x_i", float(x)), ("y_i", float(y))]
        params.append((TRIAL_REQUEST, request_id))
        request.parameters = [Parameter(n, value=v).to_parameter_msg() for n, v in params]
        response = self._call(self._params, request, deadline, lambda: request_id in self._opened)
        if response is not None and not response.result.successful:
            reason = str(response.result.reason)
            if x is not None and y is not None and reason.startswith("x_i"):
                raise InputError("x_i, y_i", (x, y), reason)
            raise RosError(f"{self._params.srv_name} refused the trial: {reason}")
        self._spin_until(
            lambda: request_id in self._opened,
            deadline,
            f"{TRIAL_STATUS} of the trial opened for request {request_id}",
        )
        return self._opened[request_id]

    def reset(self, timeout: float = 10.0) -> int:
        """A new trial at the sim's current start; its id (see `open_trial`)."""
        return self.open_trial(timeout=timeout)

    def _start_grasp(self, trial: int, deadline: float) -> None:
        """start_grasp for `trial`, sent once; a lost answer is read from /grasp/phase."""

        def started() -> bool:
            return self._driving >= trial or trial in self._outcomes

        response = self._call(self._start, Trigger.Request(), deadline, started)
        if response is not None and not response.success:
            raise RosError(f"{self._start.srv_name} refused: {response.message}")
        self._spin_until(started, deadline, f"{self._controller} grasping trial {trial}")
        if self._driving > trial and trial not in self._outcomes:
            raise RosError(f"{self._controller} grasps trial {self._driving}, not {trial}")

    def grasp_at(self, x: float, y: float, timeout: float = 60.0) -> GraspResult:
        """Grasp the disk starting at (x, y) m (frame `palm`); waits for the outcome.
        RosError when the trial was replaced before its end or reports another start."""
        if not (math.isfinite(x) and math.isfinite(y)):
            raise InputError("x_i, y_i", (x, y), "must be finite numbers in m")
        deadline = time.monotonic() + timeout
        trial = self.open_trial(x, y, timeout)

        def seen() -> bool:
            phase = self._phase
            return phase is not None and (phase.sim_trial_id or 0) >= trial

        self._spin_until(seen, deadline, f"{self._controller} to see trial {trial}")
        self._start_grasp(trial, deadline)
        self._spin_until(lambda: trial in self._outcomes, deadline, f"the outcome of trial {trial}")
        result = self._outcomes[trial]
        if result.termination == "reset" or not result.starts_at((x, y)):
            raise RosError(
                f"trial {trial} (start ({x!r}, {y!r}) m) was replaced or reports another "
                f"start: {result.termination}, start {result.start} ({result.reason})"
            )
        return result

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
        every ACTION_RESEND_S s without an answer (it is safe to repeat)."""
        deadline = time.monotonic() + timeout
        futures = [handle.get_result_async()]

        def done() -> bool:
            return any(f.done() for f in futures)

        while not done():
            try:
                resend_at = min(deadline, time.monotonic() + ACTION_RESEND_S)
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
        ACTION_RESEND_S s until the answer or the goal's canceling status is in."""
        deadline = time.monotonic() + timeout
        key = bytes(handle.goal_id.uuid)
        futures = [handle.cancel_goal_async()]

        def done() -> bool:
            status = self._goal_status.get(key)
            return any(f.done() for f in futures) or status in _CANCEL_SEEN

        while not done():
            try:
                self._spin_until(done, min(deadline, time.monotonic() + ACTION_RESEND_S), "")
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
        for client in (self._params, self._start):
            self._node.destroy_client(client)
        if self._action is not None:
            self._action.destroy()
