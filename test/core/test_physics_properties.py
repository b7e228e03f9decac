"""Property tests: random valid hands and starts never give NaN, an exception or
penetration, and the surface friction never does positive work."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from gripper_sim.core.layout import CONTACT_TOL
from gripper_sim.errors import InputError
from gripper_sim.model.engine import check_start, simulate
from gripper_sim.model.params import GraspInputs


@st.composite
def hands_and_starts(draw: st.DrawFn) -> GraspInputs:
    s = draw(st.floats(0.1, 1.0))
    l_r = draw(st.floats(0.3, 1.0))
    e_over_s = draw(st.floats(0.0, 0.05))
    p_over_s = draw(st.floats(max(0.05, 2 * e_over_s + 0.01), 0.4))
    r_over_s = draw(st.floats(0.03, 0.2))
    omega = draw(st.floats(0.1, 3.0))
    mu_l = draw(st.floats(0.0, 1.5))
    mu_s = draw(st.floats(0.0, 1.0))
    f_r = draw(st.floats(0.05, 2.0))
    radius = draw(st.floats(0.05, 0.5)) * s
    angle = draw(st.floats(0.05, math.pi - 0.05))
    try:
        inputs = GraspInputs.normalised(
            S=s,
            L_r=l_r,
            E_over_S=e_over_s,
            P_over_S=p_over_s,
            R_over_S=r_over_s,
            F_r=f_r,
            omega=omega,
            mu_L=mu_l,
            mu_S=mu_s,
            t_max=8.0,
            x_i=radius * math.cos(angle),
            y_i=radius * math.sin(angle),
        )
        check_start(inputs)
    except InputError:
        assume(False)
        raise
    return inputs


@settings(
    max_examples=60,
    deadline=None,
    suppress_health_check=[HealthCheck.filter_too_much],
    derandomize=True,
)
@given(hands_and_starts())
def test_random_trials_are_finite_and_never_penetrate(inputs: GraspInputs) -> None:
    tr = simulate(inputs)  # valid inputs: any engine error (SimulationError included) fails
    for name in ("t", "q", "x", "y", "theta", "vx", "vy", "omega", "effort", "force_normal"):
        assert np.all(np.isfinite(getattr(tr, name))), name
    assert tr.max_penetration <= CONTACT_TOL
    # the surface friction only ever takes energy out (W = F . dp + T dtheta <= 0)
    assert np.all(tr.friction_power <= 1e-12)
    assert tr.outcome in ("enveloping", "non_enveloping", "failed")
    assert np.all(np.diff(tr.t) > 0)
    assert np.all(tr.q >= -1e-12)
