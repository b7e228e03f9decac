"""The physics options: link end shapes, finger interference and joint travel limits.

Closed-form contact geometry of the flat-ended bars (corners included), no overlap of the
hand's bodies with interference on, the grid engine equal to simulate() start by start
and mirror symmetry for every option.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from gripper_sim.core import layout as L
from gripper_sim.core.geometry import CT_GAP, CT_KAPPA, CT_NX, CT_NY, body_segments, disk_contacts
from gripper_sim.core.interference import hand_min_gap
from gripper_sim.core.trial import run_grid
from gripper_sim.errors import GripperSimError, InputError
from gripper_sim.model.engine import check_start, pack_params, simulate
from gripper_sim.model.params import GraspInputs

OPTIONS = [
    {"end_shape_lower": "square", "end_shape_upper": "square"},
    {"end_shape_lower": "round", "end_shape_upper": "square"},
    {"finger_interference": "on"},
    {"finger_interference": "on", "end_shape_lower": "square", "end_shape_upper": "square"},
]
SHAPES = st.sampled_from(["round", "square"])


def _contacts(inputs: GraspInputs, q: tuple[float, ...], x: float, y: float) -> np.ndarray:
    prm = pack_params(inputs)
    seg = np.zeros((5, 5))
    body_segments(prm, np.asarray(q, dtype=np.float64), seg)
    ct = np.zeros((5, 6))
    disk_contacts(prm, seg, x, y, ct)
    return ct


@given(
    angle=st.floats(0.0, 1.2),
    q_a=st.floats(0.0, 1.5),
    gap=st.floats(1e-4, 0.02),
    corner_dir=st.floats(0.05, 0.5 * math.pi - 0.05),
)
@settings(max_examples=60, deadline=None)
def test_square_corner_normal_closed_form(
    angle: float, q_a: float, gap: float, corner_dir: float
) -> None:
    """A disk beyond link C's outer tip corner touches the corner: its normal is the
    direction from the corner to the centre, the gap the distance less R, kappa 1/R."""
    inputs = GraspInputs(end_shape_upper="square")
    e = inputs.E_1
    r = inputs.R
    phi = q_a + angle  # absolute angle of link C
    ux, uy = math.cos(phi), math.sin(phi)
    vx, vy = -uy, ux  # left of the link (the closing side of finger 1)
    jx = inputs.P / 2 + inputs.L_L * math.cos(q_a)
    jy = inputs.L_L * math.sin(q_a)
    cx = jx + inputs.L_U * ux + e * vx  # the tip corner on the grasping side
    cy = jy + inputs.L_U * uy + e * vy
    # a direction in the corner's outer quadrant (between +u and +v)
    dx = math.cos(corner_dir) * ux + math.sin(corner_dir) * vx
    dy = math.cos(corner_dir) * uy + math.sin(corner_dir) * vy
    px, py = cx + (r + gap) * dx, cy + (r + gap) * dy
    ct = _contacts(inputs, (q_a, 0.0, angle, 0.0), px, py)
    assert ct[L.BODY_C, CT_GAP] == pytest.approx(gap, abs=1e-12)
    assert ct[L.BODY_C, CT_NX] == pytest.approx(dx, abs=1e-9)
    assert ct[L.BODY_C, CT_NY] == pytest.approx(dy, abs=1e-9)
    assert ct[L.BODY_C, CT_KAPPA] == pytest.approx(1.0 / r)
    # the round tip of the same link gives the normal from the tip's axis point instead
    ct_round = _contacts(GraspInputs(), (q_a, 0.0, angle, 0.0), px, py)
    tx, ty = jx + inputs.L_U * ux, jy + inputs.L_U * uy
    dist = math.hypot(px - tx, py - ty)
    assert ct_round[L.BODY_C, CT_NX] == pytest.approx((px - tx) / dist, abs=1e-9)
    assert ct_round[L.BODY_C, CT_GAP] == pytest.approx(dist - e - r, abs=1e-12)


@given(along=st.floats(0.05, 0.95), gap=st.floats(-0.004, 0.02), q_a=st.floats(0.0, 1.5))
@settings(max_examples=40, deadline=None)
def test_square_side_and_flat_end(along: float, gap: float, q_a: float) -> None:
    """On a side the normal is the side's normal (kappa 0); in front of the flat tip it
    is the link axis, the gap measured from the tip face at L_U (not L_U + E)."""
    inputs = GraspInputs(end_shape_lower="square", end_shape_upper="square")
    e, r = inputs.E_1, inputs.R
    ux, uy = math.cos(q_a), math.sin(q_a)
    vx, vy = -uy, ux
    ox = inputs.P / 2
    s = along * inputs.L_L
    px = ox + s * ux + (e + r + gap) * vx
    py = s * uy + (e + r + gap) * vy
    ct = _contacts(inputs, (q_a, 0.0, 0.0, 0.0), px, py)
    assert ct[L.BODY_A, CT_GAP] == pytest.approx(gap, abs=1e-12)
    assert (ct[L.BODY_A, CT_NX], ct[L.BODY_A, CT_NY]) == pytest.approx((vx, vy), abs=1e-9)
    assert ct[L.BODY_A, CT_KAPPA] == 0.0
    # in front of the flat tip of C (q_C = 0: C continues A), off-axis by less than E
    reach = inputs.L_L + inputs.L_U
    off = (along - 0.5) * 1.8 * e
    px = ox + (reach + r + gap) * ux + off * vx
    py = (reach + r + gap) * uy + off * vy
    ct = _contacts(inputs, (q_a, 0.0, 0.0, 0.0), px, py)
    assert ct[L.BODY_C, CT_GAP] == pytest.approx(gap, abs=1e-12)
    assert (ct[L.BODY_C, CT_NX], ct[L.BODY_C, CT_NY]) == pytest.approx((ux, uy), abs=1e-9)
    assert ct[L.BODY_C, CT_KAPPA] == 0.0


@st.composite
def hands_with_interference(draw: st.DrawFn) -> GraspInputs:
    """Random hands (palms down to P = 2E, where the fingers can meet), shapes and starts."""
    s = draw(st.floats(0.1, 0.6))
    e_over_s = draw(st.floats(0.005, 0.04))
    p_over_s = draw(st.floats(2 * e_over_s, 0.3))
    r_over_s = draw(st.floats(0.01, 0.15))
    angle = draw(st.floats(0.05, math.pi - 0.05))
    try:
        inputs = GraspInputs.normalised(
            S=s,
            L_r=draw(st.floats(0.3, 0.95)),
            E_over_S=e_over_s,
            P_over_S=p_over_s,
            R_over_S=r_over_s,
            F_r=draw(st.floats(0.2, 2.0)),
            omega=draw(st.floats(0.3, 3.0)),
            mu_L=draw(st.floats(0.0, 1.0)),
            mu_S=draw(st.floats(0.0, 1.0)),
            end_shape_lower=draw(SHAPES),
            end_shape_upper=draw(SHAPES),
            finger_interference="on",
            t_max=4.0,
            dt=0.002,
        )
        dist = draw(st.floats(0.0, 0.98)) * inputs.workspace_radius
        inputs = inputs.replace(x_i=dist * math.cos(angle), y_i=dist * math.sin(angle))
        check_start(inputs)
    except InputError:
        assume(False)
        raise
    return inputs


@given(inputs=hands_with_interference())
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
def test_interference_no_overlap_of_the_hand(inputs: GraspInputs) -> None:
    """With finger interference on, no two bodies of the hand ever overlap by more than
    the contact tolerance, and the disk never penetrates a body."""
    try:
        trial = simulate(inputs)
    except GripperSimError:
        return
    prm = pack_params(inputs)
    for q in trial.q:
        assert hand_min_gap(prm, np.ascontiguousarray(q), True) >= -L.CONTACT_TOL
    assert trial.max_penetration <= L.CONTACT_TOL


def test_interference_stops_the_driving_joint_and_logs_it() -> None:
    """A small disk low in a narrow hand: the fingertips meet above it. The joints that
    drive into the other finger stall, the log names them, and no link passes through."""
    inputs = GraspInputs.normalised(P_over_S=0.04, R_over_S=0.02, finger_interference="on")
    inputs = inputs.replace(x_i=0.0, y_i=0.3 * inputs.workspace_radius)
    trial = simulate(inputs)
    blocked = [b for e in trial.routine_log for b in e.blocked]
    assert blocked, "the fingers met but the log shows no collision"
    assert any(" by " in b and b.split(" by ")[1] in ("A", "B", "C", "D") for b in blocked)
    prm = pack_params(inputs)
    for q in trial.q:
        assert hand_min_gap(prm, np.ascontiguousarray(q), True) >= -L.CONTACT_TOL
    free = simulate(inputs.replace(finger_interference="off"))
    assert min(hand_min_gap(prm, np.ascontiguousarray(q), True) for q in free.q) < -L.CONTACT_TOL, (
        "without the option the links pass through each other"
    )
    assert all(not e.blocked for e in free.routine_log)


def _grid_rows(inputs: GraspInputs, starts: list[tuple[float, float]]) -> np.ndarray:
    out = np.zeros((len(starts), 9))
    xs = np.array([s[0] for s in starts])
    ys = np.array([s[1] for s in starts])
    run_grid(pack_params(inputs), xs, ys, out)
    return out


STARTS = [(0.0, 0.06), (0.0, 0.12), (0.09, 0.06), (-0.05, 0.1), (0.02, 0.15), (0.14, 0.08)]


@pytest.mark.parametrize("options", OPTIONS)
def test_grid_equals_simulate_per_start(options: dict[str, str]) -> None:
    inputs = GraspInputs(**options)
    rows = _grid_rows(inputs, STARTS)
    for (x, y), row in zip(STARTS, rows, strict=True):
        trial = simulate(inputs, x_i=x, y_i=y)
        assert row[3] == trial.steps
        assert row[0] == {"enveloping": 0, "non_enveloping": 1, "failed": 2}[trial.outcome]
        assert (row[4], row[5], row[6]) == (trial.x[-1], trial.y[-1], trial.theta[-1])
        assert row[7] == trial.final_contact


@pytest.mark.parametrize("options", OPTIONS)
@pytest.mark.parametrize("start", [(0.03, 0.07), (0.09, 0.06), (0.05, 0.14)])
def test_mirror_symmetry(options: dict[str, str], start: tuple[float, float]) -> None:
    """Mirrored starts give mirrored trials to the last bit (finger 2 is the mirror of 1)."""
    x, y = start
    a = simulate(GraspInputs(**options), x_i=x, y_i=y)
    b = simulate(GraspInputs(**options), x_i=-x, y_i=y)
    assert a.steps == b.steps and a.outcome == b.outcome
    np.testing.assert_array_equal(a.x, -b.x)
    np.testing.assert_array_equal(a.y, b.y)
    np.testing.assert_array_equal(a.q[:, [1, 0, 3, 2]], b.q)


def test_lower_stop_angle_holds() -> None:
    """A lower-joint stop angle (q_max_lower) below the angle the default hand reaches:
    the lower links stop there and the drive moves on to the upper joints, as at a stall."""
    free = simulate(GraspInputs(x_i=0.0, y_i=0.05))
    stop = 0.8 * float(free.q[:, :2].max())
    trial = simulate(GraspInputs(q_max_lower=stop, x_i=0.0, y_i=0.05))
    assert trial.q[:, :2].max() <= stop + 1e-12
    assert trial.q[:, 2:].max() > 0.0


@pytest.mark.parametrize(
    ("field", "value"),
    [("end_shape_lower", "hex"), ("end_shape_upper", 3.0), ("finger_interference", "yes")],
)
def test_option_validation_names_the_field(field: str, value: object) -> None:
    with pytest.raises(InputError) as info:
        GraspInputs(**{field: value})  # type: ignore[arg-type]
    assert field in str(info.value)


def test_square_upper_needs_an_upper_link() -> None:
    with pytest.raises(InputError, match="end_shape_upper"):
        GraspInputs(L_U=0.0, L_L=0.16, end_shape_upper="square")


def test_boolean_interference_from_yaml() -> None:
    assert GraspInputs(finger_interference=True).finger_interference == "on"  # type: ignore[arg-type]


@pytest.mark.parametrize("shape", ["round", "square"])
def test_drawn_outline_is_the_contact_geometry(shape: str) -> None:
    """Every point of a drawn link outline (viz) lies on the surface the disk contacts
    see (a square bar drawn as a capsule, or the reverse, would fail at its ends)."""
    from gripper_sim.viz.plots import body_outline

    inputs = GraspInputs(end_shape_lower=shape, end_shape_upper=shape)
    q = (0.7, 0.4, 0.9, 0.5)
    prm = pack_params(inputs)
    seg = np.zeros((5, 5))
    body_segments(prm, np.asarray(q, dtype=np.float64), seg)
    for b in range(4):
        for pt in body_outline(inputs, seg, b):
            ct = _contacts(inputs, q, *pt)
            # a disk centred on the outline overlaps the body by exactly its radius
            assert ct[b, CT_GAP] == pytest.approx(-inputs.R, abs=1e-9)


@pytest.mark.parametrize("shape", ["round", "square"])
def test_no_enveloping_grasp_below_r_crit_with_interference(shape: str) -> None:
    """Fig. 17: below R_crit = (P - 2E)/2 the conventional hand cannot envelop the disk.
    With the fingers passing through each other the model does (R = 0.01 S); with finger
    interference on it does not, for either end shape."""
    from gripper_sim.analysis.sgr import compute_sgr

    kw = {"R_over_S": 0.01, "end_shape_lower": shape, "end_shape_upper": shape}
    on = GraspInputs.normalised(finger_interference="on", **kw)  # type: ignore[arg-type]
    off = GraspInputs.normalised(finger_interference="off", **kw)  # type: ignore[arg-type]
    step = 0.05 * on.S
    assert compute_sgr(off, step).sgr > 0.0
    assert compute_sgr(on, step).sgr == 0.0
