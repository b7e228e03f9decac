"""GraspClient sends a request again when its answer does not come (a DDS server can drop
its response right after discovery), and never starts a grasp twice.

The services are stand-ins whose answers the test controls; the node is real, in a context
of its own, with nothing else in the graph."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.task import Future
from ros_helpers.graph import domain
from std_srvs.srv import Trigger

from gripper_sim.errors import RosError
from gripper_sim.ros.client import GraspClient

pytestmark = pytest.mark.ros

RESEND_S = 0.2


class FakeService:
    """A client stand-in: `answer(n)` gives the response to the n-th request (0-based) or
    None (lost); `side_effect(n)` runs when the n-th request is sent."""

    def __init__(
        self,
        name: str,
        answer: Callable[[int], Any],
        side_effect: Callable[[int], None] = lambda n: None,
    ) -> None:
        self.srv_name = name
        self._answer = answer
        self._side_effect = side_effect
        self.sent = 0
        self.abandoned: list[Future] = []

    def service_is_ready(self) -> bool:
        return True

    def call_async(self, request: Any) -> Future:
        future = Future()
        n, self.sent = self.sent, self.sent + 1
        self._side_effect(n)
        response = self._answer(n)
        if response is not None:
            future.set_result(response)
        return future

    def remove_pending_request(self, future: Future) -> None:
        self.abandoned.append(future)


def _params_ok(n: int) -> Any:
    response = SetParametersAtomically.Response()
    response.result.successful = True
    return response


def _trigger(success: bool, message: str) -> Trigger.Response:
    return Trigger.Response(success=success, message=message)


def _status(**values: str) -> DiagnosticStatus:
    return DiagnosticStatus(values=[KeyValue(key=k, value=v) for k, v in values.items()])


def _outcome(trial: int) -> DiagnosticStatus:
    return _status(
        trial_id=str(trial),
        outcome="enveloping",
        reason="translational form closure",
        termination="motors_off",
        start_x="0.0",
        start_y="0.12",
        final_x="0.0",
        final_y="0.12",
        final_theta="0.0",
        time="1.628",
        steps="1628",
        contacts="A,B,C,D",
    )


@pytest.fixture
def client() -> Iterator[GraspClient]:
    context = Context()
    rclpy.init(context=context, domain_id=domain(86))
    node = Node("resend_probe", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    grasp = GraspClient(node, executor=executor, resend_after=RESEND_S)
    grasp._on_status(_status(trial_id="6", state="ended"))  # the sim's latched status
    try:
        yield grasp
    finally:
        grasp.close()
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def _install(
    client: GraspClient, start: FakeService, lost_resets: int = 1, lost_answers: int = 0
) -> dict[str, Any]:
    """Stand-ins for the three services: set_start answers; reset loses its first
    `lost_resets` requests on the way, then runs (trial 7: its /trial/status, the
    controller's phase) but loses `lost_answers` answers."""
    params = FakeService("/gripper_sim/set_parameters_atomically", _params_ok)

    def reset_effect(n: int) -> None:
        if n >= lost_resets:
            client._on_status(_status(trial_id="7", state="ready"))
            client._on_phase(_status(state="idle", sim_trial_id="7", sim_state="ready"))

    def reset_answer(n: int) -> Any:
        if n < lost_resets + lost_answers:
            return None
        return _trigger(True, "trial 7 ready: object at x=0.0 y=0.12 m")

    reset = FakeService("/gripper_sim/reset", reset_answer, reset_effect)
    client._params, client._reset, client._start = params, reset, start  # type: ignore[assignment]
    return {"params": params, "reset": reset, "start": start}


def test_lost_answers_of_set_start_and_reset_are_requested_again(client: GraspClient) -> None:
    def start_answer(n: int) -> Any:
        client._on_outcome(_outcome(7))
        return _trigger(True, "grasping trial 7")

    fakes = _install(client, FakeService("/grasp_controller/start_grasp", start_answer))
    lost_params = FakeService(
        "/gripper_sim/set_parameters_atomically", lambda n: None if n == 0 else _params_ok(n)
    )
    client._params = lost_params  # type: ignore[assignment]
    result = client.grasp_at(0.0, 0.12, timeout=20.0)
    assert result.trial_id == 7
    assert (lost_params.sent, fakes["reset"].sent, fakes["start"].sent) == (2, 2, 1)
    assert len(lost_params.abandoned) == 1 and len(fakes["reset"].abandoned) == 1


def test_a_reset_that_ran_but_whose_answer_was_lost_is_not_sent_again(
    client: GraspClient,
) -> None:
    """A second reset would make another, empty trial: the new trial's /trial/status
    tells the client the first one ran."""

    def start_answer(n: int) -> Any:
        client._on_outcome(_outcome(7))
        return _trigger(True, "grasping trial 7")

    fakes = _install(
        client, FakeService("/grasp_controller/start_grasp", start_answer), 0, lost_answers=5
    )
    assert client.grasp_at(0.0, 0.12, timeout=20.0).trial_id == 7
    assert fakes["reset"].sent == 1


def test_a_start_whose_answer_is_lost_but_whose_grasp_runs_is_not_sent_again(
    client: GraspClient,
) -> None:
    def start_effect(n: int) -> None:  # the controller starts; only its answer is lost
        client._on_phase(_status(state="grasping", trial_id="7", sim_trial_id="7"))
        client._on_outcome(_outcome(7))

    start = FakeService("/grasp_controller/start_grasp", lambda n: None, start_effect)
    _install(client, start)
    assert client.grasp_at(0.0, 0.12, timeout=20.0).trial_id == 7
    assert start.sent == 1


def test_a_start_that_never_arrived_is_sent_again(client: GraspClient) -> None:
    def start_answer(n: int) -> Any:
        if n == 0:
            return None  # lost on the way: the controller never started
        client._on_outcome(_outcome(7))
        return _trigger(True, "grasping trial 7")

    start = FakeService("/grasp_controller/start_grasp", start_answer)
    _install(client, start)
    assert client.grasp_at(0.0, 0.12, timeout=20.0).trial_id == 7
    assert start.sent == 2


def test_a_repeated_start_refused_because_the_first_one_runs_is_a_success(
    client: GraspClient,
) -> None:
    def start_answer(n: int) -> Any:
        if n == 0:
            return None  # the grasp started, its answer and first phase are late
        client._on_phase(_status(state="grasping", trial_id="7", sim_trial_id="7"))
        client._on_outcome(_outcome(7))
        return _trigger(False, "a grasp of trial 7 is running; call ~/stop first")

    start = FakeService("/grasp_controller/start_grasp", start_answer)
    _install(client, start)
    assert client.grasp_at(0.0, 0.12, timeout=20.0).trial_id == 7
    assert start.sent == 2


def test_a_real_refusal_still_raises(client: GraspClient) -> None:
    start = FakeService(
        "/grasp_controller/start_grasp",
        lambda n: _trigger(False, "the hand is opening; wait until it is open"),
    )
    _install(client, start, lost_resets=0)
    with pytest.raises(RosError, match="refused: the hand is opening"):
        client.grasp_at(0.0, 0.12, timeout=20.0)
    assert start.sent == 1


def test_no_answer_at_all_times_out_naming_the_service(client: GraspClient) -> None:
    _install(client, FakeService("/grasp_controller/start_grasp", lambda n: None))
    client._reset = FakeService("/gripper_sim/reset", lambda n: None)  # type: ignore[assignment]
    with pytest.raises(RosError, match="/gripper_sim/reset"):
        client.grasp_at(0.0, 0.12, timeout=1.0)


def test_resend_after_must_be_positive() -> None:
    from gripper_sim.errors import InputError

    with pytest.raises(InputError, match="resend_after"):
        GraspClient(None, resend_after=0.0)  # type: ignore[arg-type]
