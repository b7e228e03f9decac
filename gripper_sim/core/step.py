"""One time step of the hand and the disk, with contact events located inside the step.

`step(prm, st, cmd)` is the single integrator every consumer calls: the single-trial
loop, the grid engine and the ROS sim node. `cmd` holds the commanded closing speeds of
the four joints (rad/s, at most one joint per finger non-zero, as the triggered drive
does); a joint whose resisting torque would exceed its limit, or that reaches its travel
limit, stalls for the step (nonbackdrivable, so it holds).

Within a step the routine chosen at its start is integrated (semi-implicit Euler for the
dynamic routines, exact geometry for the two-contact and carried ones, with the disk
projected back onto the faces it touches). When a body that was not touching would
penetrate the disk by the end of the step, the step is cut at the first contact (found by
bisection to 1e-15 s), the routine is re-chosen there and the rest of the step continues:
no overlap beyond CONTACT_TOL and no tunnelling (the step also subdivides whenever any
point could move more than a quarter of the smallest body size).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from .dynamics import geometric_velocity, joint_efforts, solve_contacts
from .geometry import (
    CT_GAP,
    CT_NX,
    CT_NY,
    MOT_OMEGA,
    MOT_OX,
    MOT_OY,
    SEG_AX,
    SEG_AY,
    SEG_BX,
    SEG_BY,
    SEG_RAD,
    body_motions,
    body_segments,
    body_segments_at,
    closest_on_segment,
    disk_contact_square,
    disk_contacts,
    is_square,
    min_gap,
    segment_distance,
)
from .interference import N_PAIRS, interference_speeds, pair_active, pair_gap
from .jit import jit, jit_alloc, jit_inline
from .layout import (
    BODY_PALM,
    CONTACT_TOL,
    END_ROUND,
    N_BODIES,
    N_ST,
    P_DT,
    P_E1,
    P_E2,
    P_END_LOWER,
    P_END_UPPER,
    P_FIRST_CONTACT,
    P_I,
    P_INTERFERENCE,
    P_LL,
    P_LU,
    P_M,
    P_PO,
    P_QMAX,
    P_R,
    P_T,
    ROUTINE_CARRY,
    ROUTINE_FREE,
    ROUTINE_JAM,
    ROUTINE_ONE_SLIP,
    ROUTINE_ONE_STICK,
    ROUTINE_PAIR_SLIP,
    S_CONTACT,
    S_CP,
    S_EFF,
    S_EVENTS,
    S_FN,
    S_FRICTION_POWER,
    S_FT,
    S_MAXPEN,
    S_NRM,
    S_Q,
    S_QD,
    S_ROUTINE,
    S_ROUTINE_MASK,
    S_STALL,
    S_STEPS,
    S_T,
    S_TH,
    S_VX,
    S_VY,
    S_W,
    S_X,
    S_Y,
)

__all__ = ["step", "step_ws", "make_workspace", "Workspace", "contacts_now", "MAX_EVENTS"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

MAX_EVENTS = 12  # contact events located within one step at most
_BISECTIONS = 48


@jit_inline
def contacts_now(prm: FloatArray, st: FloatArray, seg: FloatArray, ct: FloatArray) -> None:
    """Geometry of the current state: body segments and disk contacts."""
    body_segments_at(prm, st, S_Q, seg)
    disk_contacts(prm, seg, st[S_X], st[S_Y], ct)


@jit
def _square_pose_allowed(
    prm: FloatArray, q: FloatArray, seg: FloatArray, poly: FloatArray, f: int
) -> bool:
    """`_finger_pose_allowed` when a link pair has flat ends: the exact gaps of finger f's
    upper link with the palm, its lower link's far end with the palm and its upper link's
    tip with its lower link (the pairs of gripper_sim.core.interference) are >= 0."""
    e = prm[P_E1] if f == 0 else prm[P_E2]
    clearance = e + prm[P_PO]  # a bar lies inside the capsule of its axis and radius E
    y_mid = prm[P_LL] * math.sin(q[f])
    y_tip = y_mid + prm[P_LU] * math.sin(q[f] + q[f + 2])
    near_palm = y_mid < clearance or y_tip < clearance
    if not near_palm and not q[f + 2] > 0.5 * math.pi:
        return True
    body_segments(prm, q, seg)
    for p in (4 + f, 6 + f, 8 + f):
        if p < 8 and not near_palm:
            continue
        if pair_active(prm, q, 0, p) and pair_gap(prm, seg, p, poly) < 0.0:
            return False
    return True


@jit
def _finger_pose_allowed(
    prm: FloatArray, q: FloatArray, seg: FloatArray, poly: FloatArray, f: int
) -> bool:
    """Finger f at joint coordinates q keeps its links off the palm and its upper link
    off its own lower link (travel limits of the real mechanism; the links of different
    fingers may overlap, section 5)."""
    if prm[P_END_LOWER] != END_ROUND or prm[P_END_UPPER] != END_ROUND:
        return _square_pose_allowed(prm, q, seg, poly, f)
    e = prm[P_E1] if f == 0 else prm[P_E2]
    clearance = e + prm[P_PO]
    y_mid = prm[P_LL] * math.sin(q[f])
    y_tip = y_mid + prm[P_LU] * math.sin(q[f] + q[f + 2])
    near_palm = y_mid < clearance or y_tip < clearance
    folded = q[f + 2] > 0.5 * math.pi
    if not near_palm and not folded:
        return True
    body_segments(prm, q, seg)
    lower = f
    upper = f + 2
    palm_ax = seg[BODY_PALM, SEG_AX]
    palm_bx = seg[BODY_PALM, SEG_BX]
    if near_palm:
        d = segment_distance(
            seg[upper, SEG_AX],
            seg[upper, SEG_AY],
            seg[upper, SEG_BX],
            seg[upper, SEG_BY],
            palm_ax,
            0.0,
            palm_bx,
            0.0,
        )
        if d < clearance:
            return False
        if q[f] > 0.5 * math.pi:  # the lower link's tip swinging over the palm
            cx, cy, _ = closest_on_segment(
                palm_ax, 0.0, palm_bx, 0.0, seg[lower, SEG_BX], seg[lower, SEG_BY]
            )
            if math.hypot(seg[lower, SEG_BX] - cx, seg[lower, SEG_BY] - cy) < clearance:
                return False
    if folded:
        cx, cy, _ = closest_on_segment(
            seg[lower, SEG_AX],
            seg[lower, SEG_AY],
            seg[lower, SEG_BX],
            seg[lower, SEG_BY],
            seg[upper, SEG_BX],
            seg[upper, SEG_BY],
        )
        if math.hypot(seg[upper, SEG_BX] - cx, seg[upper, SEG_BY] - cy) < 2.0 * e:
            return False
    return True


@jit
def _limit_speeds(prm: FloatArray, st: FloatArray, cmd: FloatArray, ws: Workspace) -> int:
    """Commanded speeds reduced to respect travel limits and, with finger interference
    on, the hand's own bodies (gripper_sim.core.interference); returns the stall mask."""
    qd = ws.qd
    seg = ws.seg
    q_try = ws.q_try
    dt = prm[P_DT]
    stalled = 0
    for jn in range(4):
        w = cmd[jn]
        q = st[S_Q + jn]
        q_hi = prm[P_QMAX + jn]
        if w > 0.0 and q + w * dt > q_hi:
            w = max(0.0, (q_hi - q) / dt)
            if w == 0.0:
                stalled |= 1 << jn
        elif w < 0.0 and q + w * dt < 0.0:
            w = min(0.0, -q / dt)
        qd[jn] = w
    for f in range(2):
        if qd[f] != 0.0 and qd[f + 2] != 0.0:
            qd[f + 2] = 0.0  # one actuator per finger: the lower joint wins
    if prm[P_INTERFERENCE] != 0.0:  # every pair of bodies of the hand, to the first touch
        return stalled | interference_speeds(
            prm, st, qd, True, q_try, ws.hseg, ws.poly, ws.pair_gap, ws.scale
        )
    # links must not swing into the palm or fold onto their own finger: travel limits too
    for jn in range(4):
        if qd[jn] > 0.0:
            f = jn % 2
            for k in range(4):
                q_try[k] = st[S_Q + k]
            q_try[jn] += qd[jn] * dt
            if not _finger_pose_allowed(prm, q_try, seg, ws.poly, f):
                for k in range(4):
                    q_try[k] = st[S_Q + k]
                if _finger_pose_allowed(prm, q_try, seg, ws.poly, f):
                    qd[jn] = 0.0
                    stalled |= 1 << jn
    return stalled


@jit_inline
def _slip(
    prm: FloatArray,
    mot: FloatArray,
    ct: FloatArray,
    b: int,
    x: float,
    y: float,
    vx: float,
    vy: float,
    w: float,
) -> float:
    """Slip speed (m/s) of the disk's rim over body b along t = z x n."""
    om = mot[b, MOT_OMEGA]
    vbx = -om * (y - mot[b, MOT_OY])
    vby = om * (x - mot[b, MOT_OX])
    return float(-ct[b, CT_NY] * (vx - vbx) + ct[b, CT_NX] * (vy - vby) - prm[P_R] * (w - om))


@jit
def _free_motion(
    st: FloatArray, ax: float, ay: float, al: float, h: float, fs: FloatArray
) -> float:
    """Free motion on the surface (section 5.1 of docs/MODEL.md): constant deceleration
    over h, exact in position; friction stops the motion within the step rather than
    reversing it. Returns the work (J) of the surface friction fs (F_x, F_y, T)."""
    x = st[S_X]
    y = st[S_Y]
    vx = st[S_VX]
    vy = st[S_VY]
    w = st[S_W]
    hv = h
    a_dot_v = ax * vx + ay * vy
    if a_dot_v < 0.0:
        hv = min(h, -(vx * vx + vy * vy) / a_dot_v)
    st[S_X] = x + vx * hv + 0.5 * ax * hv * hv
    st[S_Y] = y + vy * hv + 0.5 * ay * hv * hv
    if hv < h:
        st[S_VX] = 0.0
        st[S_VY] = 0.0
    else:
        st[S_VX] = vx + ax * h
        st[S_VY] = vy + ay * h
    hw = h
    if al * w < 0.0:
        hw = min(h, -w / al)
    st[S_TH] += w * hw + 0.5 * al * hw * hw
    st[S_W] = 0.0 if hw < h else w + al * h
    return float(
        fs[0] * (st[S_X] - x) + fs[1] * (st[S_Y] - y) + fs[2] * (w * hw + 0.5 * al * hw * hw)
    )


@jit
def _one_contact_motion(
    prm: FloatArray,
    st: FloatArray,
    routine: int,
    i: int,
    ax: float,
    ay: float,
    al: float,
    h: float,
    seg: FloatArray,
    mot: FloatArray,
    ct: FloatArray,
    fs: FloatArray,
) -> float:
    """One-body contact (section 2.2, Eqs. 5-13): the disk rolls or slips on body i.

    Constant acceleration over h, in two phases where the surface friction stops the
    motion it opposes; then the disk is projected back onto body i's face at its new pose
    (position and normal velocity) and rolling is kept at the velocity level. Returns the
    work (J) of the surface friction fs (F_x, F_y, T)."""
    x = st[S_X]
    y = st[S_Y]
    vx = st[S_VX]
    vy = st[S_VY]
    w = st[S_W]
    radius = prm[P_R]
    slip_old = _slip(prm, mot, ct, i, x, y, vx, vy, w)
    m = prm[P_M]
    inertia = prm[P_I]
    # the surface friction acts until the motion it opposes stops (then it is static
    # and, with nothing else pushing along it, zero): integrate in two phases
    hv = h
    a_dot_v = ax * vx + ay * vy
    if a_dot_v < 0.0 and fs[0] * vx + fs[1] * vy < 0.0:
        hv = min(h, -(vx * vx + vy * vy) / a_dot_v)
    px = x + vx * hv + 0.5 * ax * hv * hv
    py = y + vy * hv + 0.5 * ay * hv * hv
    nvx = vx + ax * hv
    nvy = vy + ay * hv
    work = fs[0] * (px - x) + fs[1] * (py - y)
    rest = h - hv
    if rest > 0.0:
        bx = ax - fs[0] / m
        by = ay - fs[1] / m
        px += nvx * rest + 0.5 * bx * rest * rest
        py += nvy * rest + 0.5 * by * rest * rest
        nvx += bx * rest
        nvy += by * rest
    hw = h
    if al * w < 0.0 and fs[2] * w < 0.0:
        hw = min(h, -w / al)
    dth = w * hw + 0.5 * al * hw * hw
    nw = w + al * hw
    work += fs[2] * dth
    if h - hw > 0.0:
        bw = al - fs[2] / inertia
        dth += nw * (h - hw) + 0.5 * bw * (h - hw) * (h - hw)
        nw += bw * (h - hw)
    st[S_TH] += dth
    # back onto the face of body i at its new pose
    body_segments_at(prm, st, S_Q, seg)
    if is_square(prm, i):
        gap, nx, ny, _ = disk_contact_square(seg, i, px, py, radius)
        px -= gap * nx
        py -= gap * ny
        return _one_contact_velocity(
            prm, st, routine, i, mot, px, py, nx, ny, nvx, nvy, nw, slip_old, work
        )
    cx, cy, _ = closest_on_segment(
        seg[i, SEG_AX], seg[i, SEG_AY], seg[i, SEG_BX], seg[i, SEG_BY], px, py
    )
    dx = px - cx
    dy = py - cy
    dist = math.hypot(dx, dy)
    if dist > 0.0:
        nx = dx / dist
        ny = dy / dist
        reach = seg[i, SEG_RAD] + radius
        px = cx + reach * nx
        py = cy + reach * ny
        return _one_contact_velocity(
            prm, st, routine, i, mot, px, py, nx, ny, nvx, nvy, nw, slip_old, work
        )
    st[S_X] = px
    st[S_Y] = py
    st[S_VX] = nvx
    st[S_VY] = nvy
    st[S_W] = nw
    return float(work)


@jit_inline
def _one_contact_velocity(
    prm: FloatArray,
    st: FloatArray,
    routine: int,
    i: int,
    mot: FloatArray,
    px: float,
    py: float,
    nx: float,
    ny: float,
    nvx: float,
    nvy: float,
    nw: float,
    slip_old: float,
    work: float,
) -> float:
    """Store the disk at p on body i's face (normal n): the normal relative velocity
    removed, rolling kept at the velocity level (slip that reverses sticks)."""
    radius = prm[P_R]
    m = prm[P_M]
    inertia = prm[P_I]
    om = mot[i, MOT_OMEGA]
    vbx = -om * (py - mot[i, MOT_OY])
    vby = om * (px - mot[i, MOT_OX])
    vn = nx * (nvx - vbx) + ny * (nvy - vby)
    nvx -= vn * nx
    nvy -= vn * ny
    if prm[P_FIRST_CONTACT] < 0.5:
        tx = -ny
        ty = nx
        slip = tx * (nvx - vbx) + ty * (nvy - vby) - radius * (nw - om)
        if routine == ROUTINE_ONE_STICK or slip * slip_old <= 0.0:
            p_t = -slip / (1.0 / m + radius * radius / inertia)
            nvx += p_t * tx / m
            nvy += p_t * ty / m
            nw += -radius * p_t / inertia
    st[S_X] = px
    st[S_Y] = py
    st[S_VX] = nvx
    st[S_VY] = nvy
    st[S_W] = nw
    return float(work)


@jit
def _two_contact_motion(
    prm: FloatArray,
    st: FloatArray,
    routine: int,
    i: int,
    j: int,
    ax: float,
    ay: float,
    h: float,
    seg: FloatArray,
    mot: FloatArray,
    ct: FloatArray,
    fs: FloatArray,
) -> float:
    """Two-body contact (section 2.3, Eq. 16): the disk slides along both bodies i and j
    without rotating, or is carried in the corner of one rigidly turning finger.

    The position follows the geometric path: a predicted point (constant acceleration, or
    the rigid rotation), then Newton on both gaps; the velocity is the unique one that
    keeps both contacts. Returns the work (J) of the surface friction fs (F_x, F_y)."""
    x = st[S_X]
    y = st[S_Y]
    vx = st[S_VX]
    vy = st[S_VY]
    if routine == ROUTINE_CARRY:
        om = mot[i, MOT_OMEGA]
        c = math.cos(om * h)
        s = math.sin(om * h)
        rx = x - mot[i, MOT_OX]
        ry = y - mot[i, MOT_OY]
        px = mot[i, MOT_OX] + c * rx - s * ry
        py = mot[i, MOT_OY] + s * rx + c * ry
        st[S_TH] += om * h
    else:
        px = x + vx * h + 0.5 * ax * h * h
        py = y + vy * h + 0.5 * ay * h * h
    body_segments_at(prm, st, S_Q, seg)
    for _ in range(6):  # Newton on both gaps
        disk_contacts(prm, seg, px, py, ct)
        gi = ct[i, CT_GAP]
        gj = ct[j, CT_GAP]
        a11 = ct[i, CT_NX]
        a12 = ct[i, CT_NY]
        a21 = ct[j, CT_NX]
        a22 = ct[j, CT_NY]
        det = a11 * a22 - a12 * a21
        if abs(det) < 1e-12:
            break
        dx = (-gi * a22 + a12 * gj) / det
        dy = (-a11 * gj + a21 * gi) / det
        px += dx
        py += dy
        if abs(dx) + abs(dy) < 1e-15:
            break
    disk_contacts(prm, seg, px, py, ct)
    ok, nvx, nvy = geometric_velocity(mot, ct, i, j, px, py)
    if not ok:
        nvx = 0.0
        nvy = 0.0
    st[S_X] = px
    st[S_Y] = py
    st[S_VX] = nvx
    st[S_VY] = nvy
    st[S_W] = mot[i, MOT_OMEGA] if routine == ROUTINE_CARRY else 0.0
    return float(fs[0] * (px - x) + fs[1] * (py - y))


@jit
def _advance(
    prm: FloatArray,
    st: FloatArray,
    ws: Workspace,
    routine: int,
    i: int,
    j: int,
    ax: float,
    ay: float,
    al: float,
    h: float,
) -> float:
    """Integrate the state over h with the routine fixed: the links turn at constant
    speed about their pivots (G-D), the disk moves by the routine's own integrator.

    Returns the work (J) the surface friction did over the interval.
    """
    qd = ws.qd
    for k in range(4):
        st[S_Q + k] += qd[k] * h
    st[S_T] += h
    if routine == ROUTINE_FREE:
        return _free_motion(st, ax, ay, al, h, ws.fs)
    if routine == ROUTINE_ONE_STICK or routine == ROUTINE_ONE_SLIP:
        return _one_contact_motion(prm, st, routine, i, ax, ay, al, h, ws.seg, ws.mot, ws.ct, ws.fs)
    if routine == ROUTINE_PAIR_SLIP or routine == ROUTINE_CARRY:
        return _two_contact_motion(prm, st, routine, i, j, ax, ay, h, ws.seg, ws.mot, ws.ct, ws.fs)
    return 0.0  # rest, held, jammed: the disk does not move


@jit
def _substeps(prm: FloatArray, st: FloatArray, qd: FloatArray) -> int:
    """Sub-steps needed so that nothing moves more than a quarter of the smallest size."""
    reach = prm[P_LL] + prm[P_LU]
    speed = math.hypot(st[S_VX], st[S_VY]) + abs(st[S_W]) * prm[P_R]
    for k in range(4):
        speed += abs(qd[k]) * reach
    size = prm[P_R]
    for idx in (P_E1, P_E2, P_PO):
        if prm[idx] > 0.0:
            size = min(size, prm[idx])
    size = max(size, 0.25 * prm[P_R])
    move = speed * prm[P_DT]
    n = 1
    if move > 0.25 * size:
        n = int(math.ceil(move / (0.25 * size)))
    return min(n, 1000)


@jit_inline
def _geometry(
    prm: FloatArray,
    st: FloatArray,
    seg: FloatArray,
    ct: FloatArray,
    key: FloatArray,
    force: bool = False,
) -> None:
    """Bring seg/ct up to date with st, skipping the work when they already describe it."""
    if (
        not force
        and key[0] == st[S_Q]
        and key[1] == st[S_Q + 1]
        and key[2] == st[S_Q + 2]
        and key[3] == st[S_Q + 3]
        and key[4] == st[S_X]
        and key[5] == st[S_Y]
    ):
        return
    contacts_now(prm, st, seg, ct)
    key[0] = st[S_Q]
    key[1] = st[S_Q + 1]
    key[2] = st[S_Q + 2]
    key[3] = st[S_Q + 3]
    key[4] = st[S_X]
    key[5] = st[S_Y]


@jit_inline
def _copy(src: FloatArray, dst: FloatArray) -> None:
    """dst[:] = src (element by element: no runtime needed)."""
    for k in range(src.shape[0]):
        dst[k] = src[k]


@jit_inline
def _new_penetration(ct: FloatArray, gap0: FloatArray) -> bool:
    """True if some body overlaps the disk by more than half the contact tolerance and
    deeper than at the start of the interval (projected contacts never do)."""
    for b in range(N_BODIES):
        g = ct[b, CT_GAP]
        if g < -0.5 * CONTACT_TOL and g < gap0[b] - 1e-13:
            return True
    return False


class Workspace(NamedTuple):
    """Work arrays of one stepping context (allocated once, reused every step)."""

    seg: FloatArray  # (5, 5) body segments and radii (geometry.SEG_*)
    mot: FloatArray  # (5, 3) pivot and angular velocity of each body (geometry.MOT_*)
    ct: FloatArray  # (5, 6) disk contact of each body (geometry.CT_*)
    qd: FloatArray  # (4,) rad/s, joint speeds realised in the step
    members: IntArray  # (5,) the distinct constraining contacts
    touching: IntArray  # (5,) 1 for each body within CONTACT_TOL
    joint_of: IntArray  # (5,) the joint moving each body (-1: none)
    fn: FloatArray  # (5,) N, normal contact forces
    ft: FloatArray  # (5,) N, tangential contact forces
    fs: FloatArray  # (3,) surface friction F_x, F_y (N), T (N m)
    eff: FloatArray  # (4,) N m, joint efforts
    st0: FloatArray  # (N_ST,) the state at the start of an interval
    gap0: FloatArray  # (5,) m, gaps at the start of an interval
    q_try: FloatArray  # (4,) rad, a trial pose of the travel-limit checks
    key: FloatArray  # (6,) the (q, x, y) that seg and ct describe (NaN: none)
    hseg: FloatArray  # (5, 5) body segments of the interference checks' trial poses
    poly: FloatArray  # (2, 4, 2) m, the cores of two bodies (interference.pair_gap)
    pair_gap: FloatArray  # (N_PAIRS,) m, gaps of the hand's pairs at the step's start
    scale: FloatArray  # (8,) joint speed factors of the interference rule


@jit_alloc
def make_workspace() -> Workspace:
    """Work arrays for `step_ws`: allocate once per stepping context, reuse every step."""
    return Workspace(
        np.zeros((N_BODIES, 5)),
        np.zeros((N_BODIES, 3)),
        np.zeros((N_BODIES, 6)),
        np.zeros(4),
        np.zeros(N_BODIES, dtype=np.int64),
        np.zeros(N_BODIES, dtype=np.int64),
        np.zeros(N_BODIES, dtype=np.int64),
        np.zeros(N_BODIES),
        np.zeros(N_BODIES),
        np.zeros(3),
        np.zeros(4),
        np.zeros(N_ST),
        np.zeros(N_BODIES),
        np.zeros(4),
        np.full(6, np.nan),
        np.zeros((N_BODIES, 5)),
        np.zeros((2, 4, 2)),
        np.zeros(N_PAIRS),
        np.zeros(8),
    )


@jit_alloc
def step(prm: FloatArray, st: FloatArray, cmd: FloatArray) -> None:
    """Advance `st` by one time step dt under the joint speed command `cmd` (rad/s)."""
    step_ws(prm, st, cmd, make_workspace())


@jit
def step_ws(prm: FloatArray, st: FloatArray, cmd: FloatArray, ws: Workspace) -> None:
    """`step` with caller-owned work arrays (the allocation-free form the loops use)."""
    seg = ws.seg
    mot = ws.mot
    ct = ws.ct
    qd = ws.qd
    members = ws.members
    touching = ws.touching
    joint_of = ws.joint_of
    fn = ws.fn
    ft = ws.ft
    fs = ws.fs
    eff = ws.eff
    st0 = ws.st0
    gap0 = ws.gap0
    key = ws.key
    for b in range(N_BODIES):
        fn[b] = st[S_FN + b]
        ft[b] = st[S_FT + b]
    dt = prm[P_DT]
    stalled = _limit_speeds(prm, st, cmd, ws)
    n_sub = _substeps(prm, st, qd)
    h_sub = dt / n_sub
    events = 0
    jammed_any = False
    routine = 0
    routines = 0
    work = 0.0  # J, work of the surface friction over the step
    for _sub in range(n_sub):
        h_left = h_sub
        while True:
            _geometry(prm, st, seg, ct, key)
            routine, i, j, ax, ay, al, s_mask, jammed = solve_contacts(
                prm, st, seg, mot, ct, qd, members, touching, joint_of, fn, ft, fs, eff
            )
            stalled |= s_mask
            jammed_any = jammed_any or jammed
            routines |= 1 << routine
            if jammed:
                routines |= 1 << ROUTINE_JAM
            _copy(st, st0)
            for b in range(N_BODIES):
                gap0[b] = ct[b, CT_GAP]
            step_work = _advance(prm, st, ws, routine, i, j, ax, ay, al, h_left)
            _geometry(prm, st, seg, ct, key, True)
            hit = _new_penetration(ct, gap0)
            if hit and events < MAX_EVENTS:
                lo = 0.0
                hi = h_left
                for _ in range(_BISECTIONS):
                    mid = 0.5 * (lo + hi)
                    _copy(st0, st)
                    _advance(prm, st, ws, routine, i, j, ax, ay, al, mid)
                    contacts_now(prm, st, seg, ct)
                    if _new_penetration(ct, gap0):
                        hi = mid
                    else:
                        lo = mid
                # a link that was already touching and whose own motion cuts into the
                # disk (it turns about the very point it touches, so its velocity there
                # shows nothing) pushes a disk the routine found held: its drive stalls
                _copy(st0, st)
                _advance(prm, st, ws, routine, i, j, ax, ay, al, hi)
                contacts_now(prm, st, seg, ct)
                stopped = 0
                for b in range(N_BODIES):
                    jn = joint_of[b]
                    g = ct[b, CT_GAP]
                    if (
                        jn >= 0
                        and gap0[b] <= CONTACT_TOL
                        and g < -0.5 * CONTACT_TOL
                        and g < gap0[b] - 1e-13
                    ):
                        qd[jn] = 0.0
                        stopped |= 1 << jn
                if stopped:
                    _copy(st0, st)
                    key[0] = np.nan  # seg/ct no longer describe st
                    stalled |= stopped
                    events += 1
                    continue
                _copy(st0, st)
                step_work = _advance(prm, st, ws, routine, i, j, ax, ay, al, lo)
                key[0] = np.nan  # seg/ct no longer describe st
                events += 1
                work += step_work
                h_left -= lo
                continue
            work += step_work
            break
    # ---------------------------------------------------------------- bookkeeping
    st[S_STEPS] += 1.0
    st[S_T] = st[S_STEPS] * dt
    _geometry(prm, st, seg, ct, key)
    body_motions(seg, qd, mot)
    mask = 0
    for b in range(N_BODIES):
        if ct[b, CT_GAP] <= CONTACT_TOL:
            mask |= 1 << b
            touching[b] = 1
        else:
            touching[b] = 0
            fn[b] = 0.0
            ft[b] = 0.0
    joint_efforts(seg, ct, touching, fn, ft, eff)
    for jn in range(4):
        e = eff[jn]
        if stalled & (1 << jn):
            e = max(e, prm[P_T + jn])
        st[S_EFF + jn] = e
        st[S_QD + jn] = qd[jn]
    for b in range(N_BODIES):
        st[S_FN + b] = fn[b]
        st[S_FT + b] = ft[b]
        st[S_CP + 2 * b] = st[S_X] - prm[P_R] * ct[b, CT_NX]
        st[S_CP + 2 * b + 1] = st[S_Y] - prm[P_R] * ct[b, CT_NY]
        st[S_NRM + 2 * b] = ct[b, CT_NX]
        st[S_NRM + 2 * b + 1] = ct[b, CT_NY]
    st[S_CONTACT] = mask
    st[S_ROUTINE] = ROUTINE_JAM if jammed_any else routine
    st[S_ROUTINE_MASK] = routines
    st[S_STALL] = stalled
    st[S_EVENTS] = events
    st[S_MAXPEN] = max(st[S_MAXPEN], -min_gap(ct))
    st[S_FRICTION_POWER] = work / dt
