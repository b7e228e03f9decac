"""control_msgs/GripperCommand on a running grasp_controller, from a separate process: a
plain rclpy ActionClient closes the hand and gets feedback and a result equal to
`simulate()` for the same start; a cancel stops the motors (stepped while the sim is
paused, so the cancel lands at a known tick); GraspClient.gripper_command opens the hand
again. Lockstep graph: nothing depends on wall-clock speed."""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import pytest
from ros_helpers.graph import TIMEOUT, domain
from ros_helpers.interfaces_graph import SIM, Graph, lockstep_graph

from gripper_sim.model.engine import simulate
from gripper_sim.protocol.gripper_command import CLOSE, gripper_state, opening
from gripper_sim.protocol.parameters import inputs_from_values
from gripper_sim.ros.client import GraspClient
from gripper_sim.ros.gripper_action import FEEDBACK_EVERY
from gripper_sim.ros.msgs import nanoseconds, values_of

pytestmark = pytest.mark.ros

TOL_M = 1e-12


@pytest.fixture(scope="module")
def graph(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Graph]:
    with lockstep_graph(tmp_path_factory.mktemp("action"), domain(45), "action_probe") as g:
        yield g


@dataclass
class Closed:
    """One grasp closed through GripperCommand, and simulate() of the same start."""

    status: dict[str, str]
    inputs: Any
    trial: Any
    feedback: list[Any]
    answer: Any


@pytest.fixture(scope="module")
def closed(graph: Graph) -> Closed:
    status = graph.ready_trial()
    inputs = inputs_from_values(status)
    feedback: list[Any] = []
    handle = graph.send(0.0, feedback)
    answer = graph.result(handle)
    return Closed(status, inputs, simulate(inputs), feedback, answer)


def test_gripper_command_closes_like_simulate(graph: Graph, closed: Closed) -> None:
    status, inputs, trial = closed.status, closed.inputs, closed.trial
    feedback, answer = closed.feedback, closed.answer

    def outcome_of_trial() -> dict[str, str] | None:  # may come after the action's result
        for m in graph.probe.messages["/grasp/outcome"]:
            if values_of(m)["trial_id"] == status["trial_id"]:
                return values_of(m)
        return None

    graph.probe.spin_until(lambda: outcome_of_trial() is not None, TIMEOUT, "/grasp/outcome")
    outcome = outcome_of_trial()
    assert outcome is not None
    assert outcome["outcome"] == trial.outcome
    failed = trial.outcome == "failed"
    assert answer.status == ("aborted" if failed else "succeeded")

    def expected(row: int) -> Any:
        q, effort = trial.q[row].tolist(), trial.effort[row].tolist()
        return gripper_state(inputs, q, effort, 0.0, CLOSE)

    final = expected(trial.steps)
    result = answer
    assert math.isclose(result.position, final.position, rel_tol=0.0, abs_tol=TOL_M)
    assert math.isclose(result.effort, final.effort, rel_tol=1e-12, abs_tol=1e-12)
    assert (result.stalled, result.reached_goal) == (final.stalled, final.reached_goal)
    assert final.stalled or trial.termination != "motors_off"
    # feedback i is the state of row FEEDBACK_EVERY * i (row 0: the trial's first state);
    # reliable keep-last feedback may skip some under load, never reorder them
    rows = list(range(0, trial.steps + 1, FEEDBACK_EVERY))
    assert feedback, "no feedback"
    k = 0
    for fb in feedback:
        while k < len(rows) and not math.isclose(
            fb.position, expected(rows[k]).position, rel_tol=0.0, abs_tol=TOL_M
        ):
            k += 1
        assert k < len(rows), f"feedback {fb} is no state of simulate() in order"
        want = expected(rows[k])
        assert math.isclose(fb.effort, want.effort, rel_tol=1e-12, abs_tol=1e-12)
        assert (fb.stalled, fb.reached_goal) == (want.stalled, want.reached_goal)
        k += 1
    assert feedback[0].position > feedback[-1].position  # the hand closed


def test_client_opens_the_hand_again(graph: Graph, closed: Closed) -> None:
    """After the grasp, GraspClient.gripper_command with a wide position opens the hand
    (~/open) to the trial's initial angles: succeeded, at the initial opening."""
    client = GraspClient(graph.probe.node, executor=graph.probe.executor)
    try:
        feedback: list[Any] = []
        result = client.gripper_command(1.0, timeout=TIMEOUT, on_feedback=feedback.append)
    finally:
        client.close()
    inputs = closed.inputs
    initial = opening(inputs, inputs.q_initial)
    assert result.status == "succeeded"
    assert math.isclose(result.position, initial, rel_tol=0.0, abs_tol=1e-9)
    assert not result.reached_goal  # 1 m is wider than this hand opens
    assert feedback and feedback[0].position < feedback[-1].position  # it opened
    # a second goal to the same opening: already open, nothing moves
    client = GraspClient(graph.probe.node, executor=graph.probe.executor)
    try:
        again = client.gripper_command(initial, timeout=TIMEOUT)
    finally:
        client.close()
    assert again.status == "succeeded" and again.reached_goal


def test_cancel_stops_the_motors(graph: Graph) -> None:
    graph.ok(f"{SIM}/pause")
    try:
        status = graph.ready_trial()
        inputs = inputs_from_values(status)
        full = simulate(inputs)
        feedback: list[Any] = []
        handle = graph.send(0.0, feedback)
        for _ in range(3):  # step_count ticks each (params file), well before the end
            graph.ok(f"{SIM}/step")
        trial = status["trial_id"]
        graph.probe.spin_until(
            lambda: any(
                s["trial_id"] == trial and s["state"] == "running" for s in graph.statuses()
            ),
            TIMEOUT,
            "the grasp to run",
        )
        graph.cancel(handle)  # RosError if refused
    finally:
        graph.ok(f"{SIM}/resume")
    answer = graph.result(handle)
    assert answer.status == "canceled"
    ended = graph.wait_status(int(trial), "ended")
    assert ended["termination"] == "motors_off"
    assert int(ended["tick"]) < full.steps
    final_q = [float(v) for v in ended["q"].split(",")]
    want = gripper_state(inputs, final_q, [0.0] * 4, 0.0, CLOSE)
    assert math.isclose(answer.position, want.position, rel_tol=0.0, abs_tol=TOL_M)
    # the last command the controller sent for the trial: both motors off
    commands = [
        c
        for c in graph.probe.decoded("/joint_commands")
        if nanoseconds(c.header.stamp) >= int(status["trial_start_ns"])
    ]
    assert commands and not any(commands[-1].velocity)
