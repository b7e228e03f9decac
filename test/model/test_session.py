"""TrialSession, tick by tick with the Drive, equals simulate() bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from gripper_sim.core import layout as L
from gripper_sim.core.trial import N_REC
from gripper_sim.errors import InputError
from gripper_sim.model.engine import Drive, simulate
from gripper_sim.model.params import GraspInputs
from gripper_sim.model.session import ENDED, READY, RUNNING, TrialSession

#: enveloping, non-enveloping / failed, left the workspace, time cap
STARTS = ((0.0, 0.12, {}), (0.09, 0.06, {}), (0.12, 0.13, {}), (0.0, 0.12, {"t_max": 0.3}))


def _ticked(inputs: GraspInputs) -> tuple[TrialSession, list[np.ndarray]]:
    """The trial as sim_node runs it: the controller's Drive reads the state, the session
    ticks under its command (the message round trip of lockstep, in-process)."""
    session = TrialSession(inputs)
    drive = Drive(inputs)
    engine = session.engine
    states = [engine.state]
    while session.state != ENDED:
        cmd = drive.update(engine.q, engine.effort).tolist()
        if session.tick(cmd):
            states.append(engine.state)
    return session, states


@pytest.mark.parametrize(("x", "y", "changes"), STARTS)
def test_ticks_with_the_drive_equal_simulate_bit_for_bit(x: float, y: float, changes: dict) -> None:
    inputs = GraspInputs(x_i=x, y_i=y, **changes)
    session, states = _ticked(inputs)
    trial = simulate(inputs)
    got = np.array(states)
    assert session.steps == trial.steps == len(states) - 1
    assert got[:, L.S_T].tobytes() == trial.t.tobytes()
    for column, series in ((L.S_Q, trial.q), (L.S_QD, trial.qd), (L.S_EFF, trial.effort)):
        assert got[:, column : column + 4].tobytes() == series.tobytes()
    for column, series in ((L.S_X, trial.x), (L.S_Y, trial.y), (L.S_TH, trial.theta)):
        assert got[:, column].tobytes() == series.tobytes()
    assert got[:, L.S_FN : L.S_FN + 5].tobytes() == trial.force_normal.tobytes()
    assert got[-1].tobytes() == session.engine.state.tobytes()
    assert (session.termination, *session.result()[:2]) == (
        trial.termination,
        trial.outcome,
        trial.reason,
    )
    assert session.result()[2] == trial.contacts


@pytest.mark.parametrize(("x", "y", "changes"), STARTS)
def test_drive_budgets_equal_simulate_bit_for_bit(x: float, y: float, changes: dict) -> None:
    inputs = GraspInputs(x_i=x, y_i=y, **changes)
    trial = simulate(inputs)
    session = TrialSession(inputs)
    drive = Drive(inputs)
    rec = np.zeros((trial.steps + 1, N_REC))
    taken = []
    while session.state != ENDED:
        taken.append(session.drive(drive, 97, rec))
    assert sum(taken) == trial.steps
    assert rec[1:, L.S_Q : L.S_Q + 4].tobytes() == trial.q[1:].tobytes()
    assert rec[1:, L.S_X].tobytes() == trial.x[1:].tobytes()
    phases = rec[1:, L.N_ST + L.D_PHASE : L.N_ST + L.D_PHASE + 2].astype(np.int64)
    assert (phases == trial.phase[1:]).all()
    assert session.termination == trial.termination
    assert session.result()[:2] == (trial.outcome, trial.reason)


def test_states_pause_and_budget() -> None:
    session = TrialSession(GraspInputs(x_i=0.0, y_i=0.12), first_id=7)
    assert (session.trial_id, session.state, session.steps) == (7, READY, 0)
    assert session.take_tick()
    assert session.pause() and not session.pause()
    assert not session.take_tick() and not session.may_tick
    assert session.grant(2) == 2
    assert session.take_tick() and session.take_tick() and not session.take_tick()
    assert session.resume() and not session.resume()
    assert session.tick([1.0, 1.0, 0.0, 0.0]) and session.state == RUNNING
    assert not session.tick([0.0, 0.0, 0.0, 0.0])
    assert (session.state, session.termination, session.steps) == (ENDED, "motors_off", 1)
    assert not session.tick([1.0, 0.0, 0.0, 0.0])  # after the end the hand only opens
    assert session.tick([-1.0, 0.0, 0.0, 0.0])
    assert session.steps == 1
    assert session.new_trial(GraspInputs(x_i=0.02, y_i=0.12)) == 8
    assert (session.state, session.termination, session.steps) == (READY, "running", 0)


def test_refusals_name_the_field() -> None:
    session = TrialSession(GraspInputs())
    with pytest.raises(InputError, match="command"):
        session.tick([1.0, float("nan"), 0.0, 0.0])
    with pytest.raises(InputError, match="ticks"):
        session.grant(0)
    with pytest.raises(InputError, match="x_i, y_i"):
        session.new_trial(GraspInputs(x_i=0.0, y_i=0.0))
    assert session.trial_id == 1  # the refused trial changed nothing
