"""Cases checkable by hand: one-link push, the first-contact jump, the two-link
equilibrium threshold, form closure."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gripper_sim.core.grasp_checks import form_closure, friction_equilibrium, psi_angle
from gripper_sim.model.engine import simulate

R = 0.040
E = 0.008
J_A = np.array([0.040, 0.0])


def _link_frame(tr):  # type: ignore[no-untyped-def]
    a = tr.q[:, 0]
    dx = tr.x - J_A[0]
    dy = tr.y - J_A[1]
    along = dx * np.cos(a) + dy * np.sin(a)  # l_A
    off = -dx * np.sin(a) + dy * np.cos(a)  # distance from the link axis
    return a, along, off


@pytest.mark.parametrize("omega", [1.0, 0.3])
@pytest.mark.parametrize(
    ("first_contact", "rate"), [("impulse", R + 2 * E / 3), ("paper", R + 2 * E)]
)
def test_one_link_push_without_surface_friction(
    omega: float, first_contact: str, rate: float
) -> None:
    """mu_S = 0, rolling on link A: Eqs. 7-8 give l'' = (2/3) l in the link angle, so
    l = l0 cosh(k a) + (l'0/k) sinh(k a), k = sqrt(2/3), whatever omega is; l'0 = R + 2E/3
    after the derived jump, R + 2E with Eqs. 9-10 as printed."""
    tr = simulate(
        x_i=0.12,
        y_i=0.06,
        mu_S=0.0,
        mu_L=2.0,
        first_contact=first_contact,
        omega_A=omega,
        omega_B=omega,
        omega_C=omega,
        omega_D=omega,
    )
    a, along, off = _link_frame(tr)
    i0 = int(np.argmax(tr.contact > 0))
    assert tr.contact[i0] == 0b00001  # link A first
    k = math.sqrt(2.0 / 3.0)
    da = a - a[i0]
    closed = along[i0] * np.cosh(k * da) + rate / k * np.sinh(k * da)
    sel = (np.arange(len(a)) >= i0) & (tr.contact == 1) & (along < 0.105)
    assert sel.sum() > 200
    assert np.max(np.abs(along - closed)[sel]) < 2e-5  # m
    assert np.max(np.abs(off - (R + E))[sel]) < 1e-12  # stays on the face
    if first_contact == "impulse":  # rolling: theta = theta0 + a - (l - l0)/R
        theta = tr.theta[i0] + da - (along - along[i0]) / R
        assert np.max(np.abs(tr.theta - theta)[sel]) < 1e-6


def test_first_contact_jump_matches_the_derivation() -> None:
    """Plastic impulse with rolling at the contact: the disk leaves at -omega E/3 along the
    link and omega l across it, spinning at -2 omega E/(3R); Eqs. 9-10 as printed give
    +omega E, omega l and -omega E/R."""
    for first_contact, v_along, spin in (
        ("impulse", -E / 3, -2 * E / (3 * R)),
        ("paper", E, -E / R),
    ):
        tr = simulate(x_i=0.12, y_i=0.06, mu_S=0.0, mu_L=2.0, first_contact=first_contact)
        a, along, _ = _link_frame(tr)
        i0 = int(np.argmax(tr.contact > 0))
        ca, sa = math.cos(a[i0]), math.sin(a[i0])
        v_l = tr.vx[i0] * ca + tr.vy[i0] * sa
        v_n = -tr.vx[i0] * sa + tr.vy[i0] * ca
        assert v_l == pytest.approx(v_along, abs=2e-4)
        assert v_n == pytest.approx(along[i0], abs=2e-4)
        assert tr.omega[i0] == pytest.approx(spin, abs=5e-3)


def test_quasi_static_push_is_geometric() -> None:
    """At low omega with surface friction the path of the disk in the link angle does not
    depend on omega (section 6.2.4)."""
    paths = []
    for omega in (0.05, 0.1):
        tr = simulate(
            x_i=0.12, y_i=0.06, omega_A=omega, omega_B=omega, omega_C=omega, omega_D=omega
        )
        a, along, _ = _link_frame(tr)
        sel = (tr.contact == 1) & (along < 0.11)
        paths.append((a[sel], along[sel]))
    grid = np.linspace(max(p[0][0] for p in paths) + 0.01, min(p[0][-1] for p in paths) - 0.01, 50)
    l1 = np.interp(grid, *paths[0])
    l2 = np.interp(grid, *paths[1])
    assert np.max(np.abs(l1 - l2)) < 2e-4  # m


def _centred_contact_psi() -> float:
    # lower links touching a disk centred at (0, 0.12): 0.04 sin a + 0.12 cos a = R + E
    amp = math.hypot(0.04, 0.12)
    alpha = math.atan2(0.04, 0.12) + math.acos((R + E) / amp)
    return math.pi - 2.0 * alpha


def test_two_link_equilibrium_threshold_without_surface_friction() -> None:
    """Eq. 14 at mu_S = 0: the lower links hold the disk iff tan(Psi/2) <= mu_L."""
    psi = _centred_contact_psi()
    threshold = math.tan(psi / 2.0)
    # torque limits high enough never to stop the squeeze (F_r = 100)
    held = simulate(x_i=0.0, y_i=0.12, mu_S=0.0, mu_L=threshold * 1.05, F_r=100.0)
    slips = simulate(x_i=0.0, y_i=0.12, mu_S=0.0, mu_L=threshold * 0.95, F_r=100.0)
    first_held = next(e for e in held.routine_log if e.contacts)
    first_slip = next(e for e in slips.routine_log if "two_contact_slip" in e.routine)
    assert first_held.contacts == ("A", "B") and "equilibrium_stall" in first_held.routine
    assert "equilibrium_stall" not in first_slip.routine
    assert held.outcome == "enveloping" and held.final["y"] == pytest.approx(0.12, abs=1e-9)
    # the slipping disk is squeezed out along the centreline (configuration 1)
    assert slips.final["y"] > 0.121 and slips.final["x"] == 0.0


def test_squeeze_beyond_the_threshold_torque_switches_the_drives() -> None:
    """Section 2.3.2: if the force Eq. 16 needs would exceed the threshold torques, both
    drives switch over and the object does not slip."""
    threshold = math.tan(_centred_contact_psi() / 2.0)
    tr = simulate(x_i=0.0, y_i=0.12, mu_S=0.0, mu_L=threshold * 0.95, F_r=1e-3)
    entry = next(e for e in tr.routine_log if e.contacts)
    assert entry.contacts == ("A", "B")
    assert tr.final["y"] == pytest.approx(0.12, abs=1e-9)


def test_psi_and_friction_cone() -> None:
    n_a = (-math.sin(1.5), math.cos(1.5))
    n_b = (math.sin(1.5), math.cos(1.5))
    psi = psi_angle(n_a[0], n_a[1], n_b[0], n_b[1])
    assert psi == pytest.approx(math.pi - 3.0)
    assert friction_equilibrium(psi, math.tan(psi / 2) + 1e-9)
    assert not friction_equilibrium(psi, math.tan(psi / 2) - 1e-6)


def _ct(angles_deg: list[float]) -> tuple[np.ndarray, np.ndarray]:
    ct = np.zeros((5, 6))
    for b, ang in enumerate(angles_deg):
        ct[b, 1] = math.cos(math.radians(ang))
        ct[b, 2] = math.sin(math.radians(ang))
    return ct, np.arange(5, dtype=np.int64)


def test_form_closure_constructed() -> None:
    ct, members = _ct([10.0, 130.0, 250.0])  # gaps of 120 deg: closure
    closure, _, _ = form_closure(ct, members, 3)
    assert closure
    ct, members = _ct([0.0, 90.0, 179.0])  # a gap of 181 deg: no closure
    closure, oi, oj = form_closure(ct, members, 3)
    assert not closure and {oi, oj} == {0, 2}
    ct, members = _ct([4.0, 176.0, 184.6, 355.4])  # the centred four-link grasp
    assert form_closure(ct, members, 4)[0]
    ct, members = _ct([0.0, 180.0])  # two contacts never close
    assert not form_closure(ct, members, 2)[0]
