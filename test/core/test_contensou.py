"""Support-surface friction with the Contensou effect against the closed forms in
docs/MODEL.md section 6, scipy's elliptic integrals and direct quadrature over the disk."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.special import ellipe, ellipk

from gripper_sim.core.contensou import ellipke, friction_ratios, surface_friction

CHECK_VALUES = [  # u, F/(mu N), M/(mu N R)  (docs/MODEL.md section 6)
    (0.0, 0.0, 2.0 / 3.0),
    (0.5, 0.48384, 0.54775),
    (1.0, 8.0 / (3.0 * math.pi), 8.0 / (9.0 * math.pi)),
    (2.0, 0.96769, 0.12781),
    (10.0, 0.99875, 0.025021),
]


@pytest.mark.parametrize(("u", "f", "m"), CHECK_VALUES)
def test_check_values(u: float, f: float, m: float) -> None:
    got_f, got_m = friction_ratios(u)
    assert got_f == pytest.approx(f, abs=1e-5)
    assert got_m == pytest.approx(m, abs=1e-5)


@pytest.mark.parametrize("k", [0.0, 0.1, 0.5, 0.9, 0.99, 0.999999])
def test_agm_elliptic_integrals_match_scipy(k: float) -> None:
    kk, ee = ellipke(k)
    assert kk == pytest.approx(float(ellipk(k * k)), rel=1e-13)
    assert ee == pytest.approx(float(ellipe(k * k)), rel=1e-13)


def test_limits() -> None:
    for u in (1e-3, 1e-2):
        f, m = friction_ratios(u)
        assert f == pytest.approx(u, rel=1e-3)  # F ~ u
        assert m == pytest.approx(2.0 / 3.0 - u * u / 2.0, abs=1e-7)
    for u in (50.0, 200.0, 2e4):
        f, m = friction_ratios(u)
        assert f == pytest.approx(1.0 - 1.0 / (8.0 * u * u), abs=1e-8)
        assert m == pytest.approx(1.0 / (4.0 * u), rel=1e-3)


@pytest.mark.parametrize("u", [1.5, 3.0, 9.99, 10.0, 30.0, 3000.0])
def test_high_precision_reference(u: float) -> None:
    """Against the closed forms evaluated in 40-digit arithmetic (no cancellation)."""
    mpmath = pytest.importorskip("mpmath")
    mpmath.mp.dps = 40
    uu = mpmath.mpf(u)
    k2 = 1 / uu**2
    kk = mpmath.ellipk(k2)
    ee = mpmath.ellipe(k2)
    f_ref = 4 / (3 * mpmath.pi) * ((1 + uu**2) * ee - (uu**2 - 1) * kk)
    m_ref = (
        4 / (9 * mpmath.pi) * (2 * uu * (2 - uu**2) * ee + (2 * uu**2 - 3) * (uu**2 - 1) * kk / uu)
    )
    f, m = friction_ratios(u)
    assert f == pytest.approx(float(f_ref), rel=1e-10)
    assert m == pytest.approx(float(m_ref), rel=1e-9)
    assert friction_ratios(math.inf) == (1.0, 0.0)


def test_continuous_at_u_equal_one() -> None:
    below = friction_ratios(1.0 - 1e-7)
    above = friction_ratios(1.0 + 1e-7)
    at = friction_ratios(1.0)
    for a, b in ((below, at), (above, at)):
        assert a[0] == pytest.approx(b[0], abs=1e-6)
        assert a[1] == pytest.approx(b[1], abs=1e-6)


def _quadrature(u: float, n: int = 600) -> tuple[float, float]:
    """Direct integration over a unit disk spinning at 1 and sliding at u along x."""
    r = (np.arange(n) + 0.5) / n
    phi = (np.arange(2 * n) + 0.5) * math.pi / n
    rr, pp = np.meshgrid(r, phi, indexing="ij")
    x = rr * np.cos(pp)
    y = rr * np.sin(pp)
    vx = u - y  # sliding u along x plus spin 1 (counter-clockwise)
    vy = x
    speed = np.hypot(vx, vy)
    w = rr * (1.0 / n) * (math.pi / n) / math.pi  # area element r dr dphi / pi
    fx = -(vx / speed * w).sum()
    torque = -((x * vy - y * vx) / speed * w).sum()
    return abs(fx), abs(torque)


@pytest.mark.parametrize("u", [0.3, 0.8, 1.5, 4.0])
def test_against_quadrature(u: float) -> None:
    f_q, m_q = _quadrature(u)
    f, m = friction_ratios(u)
    assert f == pytest.approx(f_q, abs=2e-4)
    assert m == pytest.approx(m_q, abs=2e-4)


@settings(max_examples=200, deadline=None)
@given(
    vx=st.floats(-1.0, 1.0),
    vy=st.floats(-1.0, 1.0),
    w=st.floats(-20.0, 20.0),
)
def test_friction_never_does_positive_work(vx: float, vy: float, w: float) -> None:
    fx, fy, torque = surface_friction(vx, vy, w, 0.04, 1.0)
    assert fx * vx + fy * vy + torque * w <= 1e-15
    # the force and torque lie on the limit surface: never above the pure cases
    assert math.hypot(fx, fy) <= 1.0 + 1e-12
    assert abs(torque) <= 2.0 / 3.0 * 0.04 + 1e-12
