"""`GraspClient`: run grasps on a running sim_node + grasp_controller from any rclpy node.

    client = GraspClient(node)
    result = client.grasp_at(0.0, 0.12, timeout=60.0)
    print(result.outcome, result.reason, result.final, result.time)

`grasp_at` asks the sim for a new trial at (x_i, y_i) under a request id of its own (one
SetParametersAtomically call: x_i, y_i and `trial_request`), waits until the controller
has seen that trial, starts the grasp and waits for the trial's /grasp/outcome. Every
call uses `call_async`; by default the client spins the node's executor (or a private
one) until the answer is in. If another thread spins the node already, pass
`spin=False`. Failures raise `RosError` (service missing, timeout, refused call, a trial
replaced before its end) or `InputError` (the sim refused the start position).

No request is ever sent twice. A DDS server can drop its response right after discovery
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
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from ..errors import InputError, RosError
from ..protocol.messages import GRASP_OUTCOME, GRASP_PHASE, TRIAL_STATUS
from ..protocol.status import GraspOutcome, GraspPhase, TrialStatus
from .msgs import latched_qos, values_of

__all__ = ["GraspResult", "GraspClient", "TRIAL_REQUEST"]

TRIAL_REQUEST = "trial_request"  # sim_node's parameter (ros.sim_parameters)
_GRASPING = ("grasping", "finishing")


class GraspResult(GraspOutcome):
    """The outcome of one grasp, as /grasp/outcome reports it (SI units, frame `palm`)."""

    @classmethod
    def from_status(cls, msg: DiagnosticStatus) -> GraspResult:
        o = GraspOutcome.from_values(values_of(msg))
        return cls(**{f: getattr(o, f) for f in o.__dataclass_fields__})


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

    def close(self) -> None:
        """Destroy the clients and subscriptions this object created on the node."""
        for sub in self._subs:
            self._node.destroy_subscription(sub)
        for client in (self._params, self._start):
            self._node.destroy_client(client)
