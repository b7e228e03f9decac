"""Invariances the paper relies on: mirror symmetry, scale, mass, determinism, dt."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gripper_sim.model.engine import simulate
from gripper_sim.model.params import GraspInputs

STARTS = [(0.05, 0.08), (0.09, 0.06), (0.03, 0.10), (0.12, 0.05), (0.08, 0.13)]


def test_centred_start_is_symmetric_and_ends_enveloping_on_the_centreline() -> None:
    tr = simulate(x_i=0.0, y_i=0.12)
    assert tr.outcome == "enveloping"
    assert tr.contacts == ["A", "B", "C", "D"]
    np.testing.assert_array_equal(tr.q[:, 0], tr.q[:, 1])  # mirror-exact kinematics
    np.testing.assert_array_equal(tr.q[:, 2], tr.q[:, 3])
    assert np.all(tr.x == 0.0)
    assert np.all(tr.theta == 0.0)
    # the geometry of the issue: lower links touch at alpha_A of about 86 deg
    first_two = np.argmax(tr.contact == 0b11)
    assert math.degrees(tr.q[first_two, 0]) == pytest.approx(86.1, abs=0.2)


@pytest.mark.parametrize(("x", "y"), STARTS)
def test_mirrored_start_gives_the_mirror_image(x: float, y: float) -> None:
    a = simulate(x_i=x, y_i=y)
    b = simulate(x_i=-x, y_i=y)
    assert a.outcome == b.outcome
    assert len(a.t) == len(b.t)
    np.testing.assert_allclose(a.q[:, [1, 0, 3, 2]], b.q, atol=1e-9)
    np.testing.assert_allclose(a.x, -b.x, atol=1e-9)
    np.testing.assert_allclose(a.y, b.y, atol=1e-9)
    np.testing.assert_allclose(a.theta, -b.theta, atol=1e-8)
    swap = [1, 0, 3, 2, 4]
    np.testing.assert_allclose(a.force_normal[:, swap], b.force_normal, atol=1e-6)


def test_deterministic() -> None:
    a = simulate(x_i=0.09, y_i=0.06)
    b = simulate(x_i=0.09, y_i=0.06)
    for name in ("t", "q", "x", "y", "theta", "effort", "force_normal", "contact"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.routine_log == b.routine_log


def _scaled(k: float, g_scale: float, omega: float, **kw: float) -> GraspInputs:
    base = GraspInputs(omega_A=omega, omega_B=omega, omega_C=omega, omega_D=omega, **kw)
    lengths = ("P", "P_O", "L_L", "L_U", "E_1", "E_2", "R", "x_i", "y_i")
    return base.replace(**{n: getattr(base, n) * k for n in lengths}, g=base.g * g_scale)


@pytest.mark.parametrize(("x", "y"), [(0.05, 0.08), (0.09, 0.06)])
def test_scale_invariance_at_equal_froude_number(x: float, y: float) -> None:
    """Lengths x k with g x k (the same omega^2 S / (mu_S g)) and T = F_r m g S: the same
    outcome and the same trajectory in units of S, to the contact tolerance."""
    k = 2.5
    a = simulate(_scaled(1.0, 1.0, 1.0, x_i=x, y_i=y))
    b = simulate(_scaled(k, k, 1.0, x_i=x, y_i=y))
    assert a.outcome == b.outcome
    n = min(len(a.t), len(b.t))
    assert abs(len(a.t) - len(b.t)) <= 2
    s_a, s_b = a.inputs.S, b.inputs.S
    np.testing.assert_allclose(a.x[:n] / s_a, b.x[:n] / s_b, atol=2e-5)
    np.testing.assert_allclose(a.y[:n] / s_a, b.y[:n] / s_b, atol=2e-5)
    np.testing.assert_allclose(a.q[:n], b.q[:n], atol=1e-3)


@pytest.mark.parametrize(("x", "y"), [(0.05, 0.08), (0.12, 0.05)])
def test_scale_invariance_in_the_quasi_static_regime(x: float, y: float) -> None:
    """The paper's claim (section 5) with g fixed holds where inertia is negligible."""
    k = 2.0
    a = simulate(_scaled(1.0, 1.0, 0.1, x_i=x, y_i=y))
    b = simulate(_scaled(k, 1.0, 0.1, x_i=x, y_i=y))
    assert a.outcome == b.outcome
    assert b.final["x"] / b.inputs.S == pytest.approx(a.final["x"] / a.inputs.S, abs=2e-3)
    assert b.final["y"] / b.inputs.S == pytest.approx(a.final["y"] / a.inputs.S, abs=2e-3)


@pytest.mark.parametrize(("x", "y"), STARTS[:3])
def test_mass_invariance_with_torque_limits_in_units_of_m_g_S(x: float, y: float) -> None:
    a = simulate(x_i=x, y_i=y)
    b = simulate(x_i=x, y_i=y, rho=2700.0 * 3.7)
    assert a.outcome == b.outcome
    # identical up to round-off, which may move a stall decision by one tick
    np.testing.assert_allclose(a.x, b.x, atol=1e-7)
    np.testing.assert_allclose(a.y, b.y, atol=1e-7)
    same = np.all(np.isclose(b.force_normal, 3.7 * a.force_normal, rtol=1e-6, atol=1e-9), axis=1)
    assert same.mean() > 0.99


STARTS_DT = [(0.0, 0.12), (0.05, 0.08), (0.09, 0.06), (-0.07, 0.07), (0.12, 0.05), (0.0, 0.17)]


@pytest.mark.parametrize(("x", "y"), STARTS_DT)
def test_time_step_convergence(x: float, y: float) -> None:
    """dt = 1 ms and 0.25 ms: same outcome, final pose within 0.1 mm and 0.005 rad, grasp
    time within 3 ms (the drive reacts one tick after a stall)."""
    a = simulate(x_i=x, y_i=y, dt=1e-3)
    b = simulate(x_i=x, y_i=y, dt=2.5e-4)
    assert a.outcome == b.outcome
    assert math.hypot(a.final["x"] - b.final["x"], a.final["y"] - b.final["y"]) < 1e-4
    assert abs(a.final["theta"] - b.final["theta"]) < 5e-3
    assert abs(a.time - b.time) < 3e-3
