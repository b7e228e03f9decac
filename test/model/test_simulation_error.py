"""The engine raises SimulationError on a non-finite state or a penetration past the tolerance."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from gripper_sim.core import layout as L
from gripper_sim.core.trial import initial_state
from gripper_sim.errors import GripperSimError, SimulationError
from gripper_sim.model import engine
from gripper_sim.model.params import GraspInputs


def _state() -> np.ndarray:
    return initial_state(engine.pack_params(GraspInputs()))


def test_a_valid_state_passes() -> None:
    engine.check_state(_state(), GraspInputs())


def test_a_non_finite_state_is_a_simulation_error() -> None:
    st = _state()
    st[L.S_VX] = np.nan
    with pytest.raises(SimulationError, match="non-finite state"):
        engine.check_state(st, GraspInputs())


def test_a_penetration_past_the_tolerance_is_a_simulation_error() -> None:
    rows = np.stack([_state(), _state()])
    rows[1, L.S_MAXPEN] = 10 * L.CONTACT_TOL
    with pytest.raises(SimulationError, match="penetration"):
        engine.check_state(rows, GraspInputs())


def test_simulate_raises_when_the_kernel_returns_a_broken_state(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    real = engine.run_trial

    def broken(prm: np.ndarray, rec: np.ndarray) -> Any:
        out = real(prm, rec)
        rec[out[0] // 2, L.S_Y] = np.inf  # a state the kernel should never produce
        return out

    monkeypatch.setattr(engine, "run_trial", broken)
    with pytest.raises(SimulationError) as info:
        engine.simulate(GraspInputs(t_max=0.5))
    assert isinstance(info.value, GripperSimError)


def test_engine_step_raises_on_a_broken_state() -> None:
    eng = engine.Engine(GraspInputs())
    eng.reset()
    eng._st[L.S_MAXPEN] = 1.0  # as if a body had entered the disk by 1 m
    with pytest.raises(SimulationError, match="penetration"):
        eng.step(np.zeros(4))
