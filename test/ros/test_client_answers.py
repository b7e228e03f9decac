"""GraspClient sends every request once: a lost answer is read from the latched topics
(/trial/status names the trial opened for the client's request id, /grasp/phase the trial
the controller grasps), and a replaced trial is an error, never an outcome.

The services are stand-ins whose answers the test controls; the node is real, in a context
of its own, with nothing else in the graph."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.task import Future
from ros_helpers.graph import domain
from std_srvs.srv import Trigger

from gripper_sim.errors import InputError, RosError
from gripper_sim.ros.client import TRIAL_REQUEST, GraspClient

pytestmark = pytest.mark.ros


class FakeService:
    """A client stand-in: `answer(n, request)` gives the response to the n-th request
    (0-based) or None (its answer lost); it may also publish the request's effects."""

    def __init__(self, name: str, answer: Callable[[int, Any], Any]) -> None:
        self.srv_name = name
        self._answer = answer
        self.sent = 0
        self.abandoned: list[Future] = []

    def service_is_ready(self) -> bool:
        return True

    def call_async(self, request: Any) -> Future:
        future = Future()
        n, self.sent = self.sent, self.sent + 1
        response = self._answer(n, request)
        if response is not None:
            future.set_result(response)
        return future

    def remove_pending_request(self, future: Future) -> None:
        self.abandoned.append(future)


def _status(**values: str) -> DiagnosticStatus:
    return DiagnosticStatus(values=[KeyValue(key=k, value=v) for k, v in values.items()])


def _outcome(trial: int, *, termination: str = "motors_off", x: str = "0.0") -> DiagnosticStatus:
    return _status(
        trial_id=str(trial),
        outcome="enveloping",
        reason="translational form closure",
        termination=termination,
        start_x=x,
        start_y="0.12",
        final_x="0.0",
        final_y="0.12",
        final_theta="0.0",
        time="1.628",
        steps="1628",
        contacts="A,B,C,D",
    )


def _request_id(request: SetParametersAtomically.Request) -> str:
    (p,) = [p for p in request.parameters if p.name == TRIAL_REQUEST]
    assert isinstance(p, ParameterMsg)
    return str(p.value.string_value)


@pytest.fixture
def client() -> Iterator[GraspClient]:
    context = Context()
    rclpy.init(context=context, domain_id=domain(86))
    node = Node("answers_probe", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    grasp = GraspClient(node, executor=executor)
    grasp._on_status(_status(trial_id="6", state="ended"))  # the sim's latched status
    try:
        yield grasp
    finally:
        grasp.close()
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def _sim(client: GraspClient, trial: int = 7, *, answer: bool = True) -> FakeService:
    """The sim's set_parameters_atomically: opens `trial` for the request id (its
    /trial/status, the controller's phase); answers unless `answer` is false."""

    def run(n: int, request: Any) -> Any:
        rid = _request_id(request)
        client._on_status(_status(trial_id=str(trial), state="ready", request_id=rid))
        client._on_phase(
            _status(state="idle", trial_id="6", sim_trial_id=str(trial), sim_request_id=rid)
        )
        if not answer:
            return None
        response = SetParametersAtomically.Response()
        response.result.successful = True
        return response

    fake = FakeService("/gripper_sim/set_parameters_atomically", run)
    client._params = fake  # type: ignore[assignment]
    return fake


def _controller(
    client: GraspClient, trial: int = 7, *, answer: bool = True, **outcome: Any
) -> FakeService:
    def run(n: int, request: Any) -> Any:
        client._on_phase(_status(state="grasping", trial_id=str(trial), sim_trial_id=str(trial)))
        client._on_outcome(_outcome(trial, **outcome))
        return Trigger.Response(success=True, message="grasping") if answer else None

    fake = FakeService("/grasp_controller/start_grasp", run)
    client._start = fake  # type: ignore[assignment]
    return fake


def test_answered_requests_are_sent_once(client: GraspClient) -> None:
    sim, ctl = _sim(client), _controller(client)
    result = client.grasp_at(0.0, 0.12, timeout=20.0)
    assert (result.trial_id, result.start) == (7, (0.0, 0.12))
    assert (sim.sent, ctl.sent) == (1, 1)


def test_a_lost_trial_answer_is_read_from_the_trial_status(client: GraspClient) -> None:
    sim, ctl = _sim(client, answer=False), _controller(client)
    assert client.grasp_at(0.0, 0.12, timeout=20.0).trial_id == 7
    assert (sim.sent, ctl.sent) == (1, 1) and len(sim.abandoned) == 1


def test_a_lost_start_answer_is_read_from_the_phase(client: GraspClient) -> None:
    sim, ctl = _sim(client), _controller(client, answer=False)
    assert client.grasp_at(0.0, 0.12, timeout=20.0).trial_id == 7
    assert (sim.sent, ctl.sent) == (1, 1) and len(ctl.abandoned) == 1


def test_each_trial_has_its_own_request_id(client: GraspClient) -> None:
    seen: list[str] = []

    def run(n: int, request: Any) -> Any:
        seen.append(_request_id(request))
        client._on_status(_status(trial_id=str(7 + n), state="ready", request_id=seen[-1]))
        response = SetParametersAtomically.Response()
        response.result.successful = True
        return response

    client._params = FakeService("/x/set_parameters_atomically", run)  # type: ignore[assignment]
    assert client.open_trial(0.0, 0.12) == 7
    assert client.reset() == 8
    assert len(set(seen)) == 2 and all(seen)


def test_a_status_of_another_request_is_no_answer(client: GraspClient) -> None:
    def run(n: int, request: Any) -> Any:  # someone else's trial, and no answer
        client._on_status(_status(trial_id="7", state="ready", request_id="other"))
        return None

    client._params = FakeService("/x/set_parameters_atomically", run)  # type: ignore[assignment]
    with pytest.raises(RosError, match="its effect"):
        client.open_trial(0.0, 0.12, timeout=1.0)


def test_a_replaced_trial_raises(client: GraspClient) -> None:
    _sim(client)
    _controller(client, termination="reset")
    with pytest.raises(RosError, match=r"trial 7 .* replaced"):
        client.grasp_at(0.0, 0.12, timeout=20.0)


def test_an_outcome_of_another_start_raises(client: GraspClient) -> None:
    _sim(client)
    _controller(client, x="0.01")
    with pytest.raises(RosError, match="another start"):
        client.grasp_at(0.0, 0.12, timeout=20.0)


def test_refusals_raise(client: GraspClient) -> None:
    def refuse(n: int, request: Any) -> Any:
        response = SetParametersAtomically.Response()
        response.result.successful = False
        response.result.reason = "x_i, y_i = (0.0, 0.0): the disk overlaps the palm"
        return response

    client._params = FakeService("/x/set_parameters_atomically", refuse)  # type: ignore[assignment]
    with pytest.raises(InputError, match="overlaps"):
        client.grasp_at(0.0, 0.0, timeout=5.0)
    _sim(client)
    client._start = FakeService(  # type: ignore[assignment]
        "/grasp_controller/start_grasp",
        lambda n, r: Trigger.Response(success=False, message="the hand is opening"),
    )
    with pytest.raises(RosError, match="refused: the hand is opening"):
        client.grasp_at(0.0, 0.12, timeout=5.0)
    assert client._start.sent == 1  # type: ignore[attr-defined]


def test_no_answer_and_no_effect_times_out_naming_the_service(client: GraspClient) -> None:
    client._params = FakeService("/gripper_sim/set_parameters_atomically", lambda n, r: None)  # type: ignore[assignment]
    with pytest.raises(RosError, match="set_parameters_atomically"):
        client.grasp_at(0.0, 0.12, timeout=1.0)
