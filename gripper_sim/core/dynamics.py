"""Contact dynamics of the disk against velocity-source links (sections 2.2-2.4).

Every body in contact turns about a fixed pivot O at a constant rate Omega during a step
(or is stationary). In the body's frame the disk centre keeps the distance r + R from the
body's axis, so with rho = p - O, v_rel = v - Omega z x rho, the required acceleration
along the contact normal n and the no-slip acceleration along t = z x n are

    n . a = n . (2 Omega z x v_rel - Omega^2 rho) - kappa (t . v_rel)^2      (Eqs. 3, 5)
    t . a - R alpha = t . (2 Omega z x v_rel - Omega^2 rho)                  (Eqs. 7-8)

with kappa = 1/(r + R) on a rounded end and 0 on a flat face: the centrifugal and
Coriolis terms of the paper, in any frame. `docs/MODEL.md` derives them and the choices
made where the paper is ambiguous.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from .contensou import surface_friction
from .geometry import (
    CT_GAP,
    CT_KAPPA,
    CT_NX,
    CT_NY,
    CT_PX,
    CT_PY,
    MOT_OMEGA,
    MOT_OX,
    MOT_OY,
    body_motions,
    body_velocity,
)
from .grasp_checks import form_closure, joint_torque, pair_in_equilibrium
from .jit import jit, jit_inline
from .layout import (
    CONTACT_TOL,
    N_BODIES,
    P_DT,
    P_FIRST_CONTACT,
    P_G,
    P_I,
    P_M,
    P_MULD,
    P_MULS,
    P_MUSD,
    P_R,
    P_T,
    REST_SPEED,
    ROUTINE_CARRY,
    ROUTINE_FREE,
    ROUTINE_HELD,
    ROUTINE_JAM,
    ROUTINE_ONE_SLIP,
    ROUTINE_ONE_STICK,
    ROUTINE_PAIR_SLIP,
    ROUTINE_REST,
    S_VX,
    S_VY,
    S_W,
    S_X,
    S_Y,
)

__all__ = [
    "SEPARATION_SPEED",
    "SLIP_SPEED",
    "active_contacts",
    "driving_joints",
    "solve_contacts",
    "joint_efforts",
    "geometric_velocity",
]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

SEPARATION_SPEED = 1.0e-9  # m/s: a contact opening faster than this is not a constraint
SLIP_SPEED = 1.0e-7  # m/s: relative tangential speed below which a contact may stick
DUPLICATE_NORMAL = 1.0e-6  # two contacts with normals this close act as one
LEVER_TOL = 1.0e-9  # m: a contact force with a shorter lever cannot load a joint


@jit_inline
def driving_joints(qd: FloatArray, joint_of: IntArray) -> None:
    """joint_of[b] = the joint moving body b now (-1: stationary, and for the palm)."""
    for b in range(4):
        f = b % 2
        joint_of[b] = -1
        if qd[f] != 0.0:
            joint_of[b] = f
        elif b >= 2 and qd[b] != 0.0:
            joint_of[b] = b
    joint_of[4] = -1


@jit
def active_contacts(
    st: FloatArray, mot: FloatArray, ct: FloatArray, members: IntArray, touching: IntArray
) -> int:
    """Contacts that constrain the disk now: touching and not opening, duplicates merged.

    `touching[b]` = 1 for every body within CONTACT_TOL (CONTACT bits); `members[:n]`
    are the distinct constraining contacts (a stationary body preferred among duplicates).
    """
    x = st[S_X]
    y = st[S_Y]
    n = 0
    for b in range(N_BODIES):
        touching[b] = 0
        if ct[b, CT_GAP] > CONTACT_TOL:
            continue
        touching[b] = 1
        vbx, vby = body_velocity(mot, b, x, y)
        nx = ct[b, CT_NX]
        ny = ct[b, CT_NY]
        if nx * (st[S_VX] - vbx) + ny * (st[S_VY] - vby) > SEPARATION_SPEED:
            continue
        dup = False
        for k in range(n):
            c = members[k]
            if (
                abs(nx - ct[c, CT_NX]) < DUPLICATE_NORMAL
                and abs(ny - ct[c, CT_NY]) < DUPLICATE_NORMAL
            ):
                dup = True
                if mot[c, MOT_OMEGA] != 0.0 and mot[b, MOT_OMEGA] == 0.0:
                    members[k] = b
                break
        if not dup:
            members[n] = b
            n += 1
    return n


@jit
def _first_contact_jump(
    prm: FloatArray, st: FloatArray, mot: FloatArray, ct: FloatArray, b: int
) -> None:
    """Velocity jump of the disk when body b starts pushing it (assumption four, Eqs. 9-10).

    `impulse` (default): plastic normal impulse and the tangential impulse that makes the
    contact roll, with the disk's own m and I; if that exceeds the mu_L cone the contact
    slides (kinetic mu_L) and no spin is imparted (section 2.2.3). `paper`: Eqs. 9-10 as
    printed, the centre gets the contact-point speed components V_N (normal) and V_R (up
    the link) and the spin -V_R / R; sliding (tan eps > mu_L) gives V_N only, no spin.
    """
    m = prm[P_M]
    inertia = prm[P_I]
    radius = prm[P_R]
    nx = ct[b, CT_NX]
    ny = ct[b, CT_NY]
    tx = -ny
    ty = nx
    om = mot[b, MOT_OMEGA]
    x = st[S_X]
    y = st[S_Y]
    if prm[P_FIRST_CONTACT] > 0.5 and om != 0.0:
        px = ct[b, CT_PX]
        py = ct[b, CT_PY]
        vcx, vcy = body_velocity(mot, b, px, py)
        v_n = nx * vcx + ny * vcy
        v_r = abs(tx * vcx + ty * vcy)
        up = tx * (px - mot[b, MOT_OX]) + ty * (py - mot[b, MOT_OY])
        s_up = 1.0 if up >= 0.0 else -1.0
        if v_r <= prm[P_MULS] * abs(v_n):
            st[S_VX] = v_n * nx + s_up * v_r * tx
            st[S_VY] = v_n * ny + s_up * v_r * ty
            st[S_W] = s_up * v_r / radius
        else:
            st[S_VX] = v_n * nx
            st[S_VY] = v_n * ny
            st[S_W] = 0.0
        return
    vbx, vby = body_velocity(mot, b, x, y)
    rvx = st[S_VX] - vbx
    rvy = st[S_VY] - vby
    vn = nx * rvx + ny * rvy
    if vn >= 0.0:
        return
    p_n = -m * vn
    slip = tx * rvx + ty * rvy - radius * (st[S_W] - om)
    p_t = -slip / (1.0 / m + radius * radius / inertia)
    if abs(p_t) <= prm[P_MULS] * p_n:
        st[S_VX] += (p_n * nx + p_t * tx) / m
        st[S_VY] += (p_n * ny + p_t * ty) / m
        st[S_W] += -radius * p_t / inertia
    else:
        p_t = -prm[P_MULD] * p_n * (1.0 if slip > 0.0 else -1.0)
        st[S_VX] += (p_n * nx + p_t * tx) / m
        st[S_VY] += (p_n * ny + p_t * ty) / m


@jit_inline
def _constraint_accel(
    mot: FloatArray, ct: FloatArray, b: int, x: float, y: float, vx: float, vy: float
) -> tuple[float, float, float, float]:
    """(a_n*, a_t*, t . v_rel, n . v_rel) for body b (see the module docstring)."""
    om = mot[b, MOT_OMEGA]
    rx = x - mot[b, MOT_OX]
    ry = y - mot[b, MOT_OY]
    vbx, vby = body_velocity(mot, b, x, y)
    rvx = vx - vbx
    rvy = vy - vby
    nx = ct[b, CT_NX]
    ny = ct[b, CT_NY]
    tx = -ny
    ty = nx
    # 2 Omega z x v_rel - Omega^2 rho
    qx = -2.0 * om * rvy - om * om * rx
    qy = 2.0 * om * rvx - om * om * ry
    vt = tx * rvx + ty * rvy
    a_n = nx * qx + ny * qy - ct[b, CT_KAPPA] * vt * vt
    a_t = tx * qx + ty * qy
    return a_n, a_t, vt, nx * rvx + ny * rvy


@jit_inline
def _surface(prm: FloatArray, st: FloatArray, fs: FloatArray) -> tuple[float, float, float]:
    """Kinetic surface friction at the disk's velocity, also stored in fs (F_x, F_y, T).

    The paper projects F_f on the link through the angle psi_A of the disk's velocity
    (Eq. 4, psi_A = atan((l_A_dot - omega_A (R + E)) / (omega_A l_A)); F_f cos psi_A and
    F_f sin psi_A in Eqs. 5, 6 and 12); here the same components are F_f . n and F_f . t.
    """
    fx, fy, tq = surface_friction(
        st[S_VX], st[S_VY], st[S_W], prm[P_R], prm[P_MUSD] * prm[P_M] * prm[P_G]
    )
    fs[0] = fx
    fs[1] = fy
    fs[2] = tq
    return fx, fy, tq


@jit_inline
def _stop_disk(st: FloatArray, fs: FloatArray) -> None:
    """The disk stands still (and the surface friction does no work)."""
    st[S_VX] = 0.0
    st[S_VY] = 0.0
    st[S_W] = 0.0
    fs[0] = 0.0
    fs[1] = 0.0
    fs[2] = 0.0


@jit_inline
def _free(prm: FloatArray, st: FloatArray, fs: FloatArray) -> tuple[int, float, float, float]:
    if math.hypot(st[S_VX], st[S_VY]) < REST_SPEED and abs(st[S_W]) * prm[P_R] < REST_SPEED:
        _stop_disk(st, fs)
        return ROUTINE_REST, 0.0, 0.0, 0.0
    fx, fy, tq = _surface(prm, st, fs)
    return ROUTINE_FREE, fx / prm[P_M], fy / prm[P_M], tq / prm[P_I]


@jit
def _one_contact(
    prm: FloatArray,
    st: FloatArray,
    mot: FloatArray,
    ct: FloatArray,
    b: int,
    fn: FloatArray,
    ft: FloatArray,
    fs: FloatArray,
) -> tuple[int, float, float, float]:
    """One-body contact (Eqs. 5-13 for any link or the palm): stick or slip at the body.

    Normal force from the constraint along n (Eq. 5); the rotation of the disk,
    I theta_ddot = -R F_t + T_f, is Eq. 6 (with the centrifugal term in F_t's balance);
    with rolling (Eq. 7) they give Eq. 8, and slip switches to Eqs. 11-13.
    """
    m = prm[P_M]
    inertia = prm[P_I]
    radius = prm[P_R]
    om = mot[b, MOT_OMEGA]
    x = st[S_X]
    y = st[S_Y]
    a_n, a_t, vt, vn = _constraint_accel(mot, ct, b, x, y, st[S_VX], st[S_VY])
    if vn < -SEPARATION_SPEED:
        _first_contact_jump(prm, st, mot, ct, b)
        a_n, a_t, vt, vn = _constraint_accel(mot, ct, b, x, y, st[S_VX], st[S_VY])
    if (
        om == 0.0
        and math.hypot(st[S_VX], st[S_VY]) < REST_SPEED
        and abs(st[S_W]) * radius < REST_SPEED
    ):
        _stop_disk(st, fs)
        return ROUTINE_HELD, 0.0, 0.0, 0.0
    fx, fy, tq = _surface(prm, st, fs)
    nx = ct[b, CT_NX]
    ny = ct[b, CT_NY]
    tx = -ny
    ty = nx
    f_n = m * a_n - (fx * nx + fy * ny)
    if f_n < 0.0:  # the body cannot pull: the disk separates
        fn[b] = 0.0
        ft[b] = 0.0
        return _free(prm, st, fs)
    fst = fx * tx + fy * ty
    f_stick = (a_t - fst / m + radius * tq / inertia) / (1.0 / m + radius * radius / inertia)
    slip = vt - radius * (st[S_W] - om)
    paper = prm[P_FIRST_CONTACT] > 0.5
    routine = ROUTINE_ONE_STICK
    f_t = f_stick
    if (abs(slip) > SLIP_SPEED and not paper) or abs(f_stick) > prm[P_MULS] * f_n:
        routine = ROUTINE_ONE_SLIP
        if abs(slip) > SLIP_SPEED:
            f_t = -prm[P_MULD] * f_n * (1.0 if slip > 0.0 else -1.0)
        else:
            f_t = prm[P_MULD] * f_n * (1.0 if f_stick > 0.0 else -1.0)
    fn[b] = f_n
    ft[b] = f_t
    ax = (f_n * nx + f_t * tx + fx) / m
    ay = (f_n * ny + f_t * ty + fy) / m
    al = (-radius * f_t + tq) / inertia
    return routine, ax, ay, al


@jit
def _jam(
    prm: FloatArray,
    st: FloatArray,
    seg: FloatArray,
    ct: FloatArray,
    members: IntArray,
    n: int,
    qd: FloatArray,
    joint_of: IntArray,
    fn: FloatArray,
    ft: FloatArray,
    fs: FloatArray,
) -> int:
    """The grasp is in equilibrium (or form-closed): every drive pushing on it stalls.

    Returns the bit mask of stalled joints. The contact forces of the stalled links are
    those that load their joints to the limit (the paper's switch-over point).
    """
    stalled = 0
    for jn in range(4):
        if qd[jn] == 0.0:
            continue
        # of this joint's contacts, the one with the longest lever carries the stall
        # torque (the split among several is statically indeterminate); only a link whose
        # motion pushes into the disk stalls: one that merely turns its rounded joint end
        # against it (lever ~ 0) or moves away keeps going
        best = -1
        best_lever = LEVER_TOL
        for k in range(n):
            b = members[k]
            if joint_of[b] != jn:
                continue
            lever = joint_torque(seg, jn, ct[b, CT_PX], ct[b, CT_PY], ct[b, CT_NX], ct[b, CT_NY])
            if qd[jn] < 0.0:
                lever = -lever
            if lever > best_lever:
                best_lever = lever
                best = b
        if best < 0:
            continue
        for k in range(n):
            b = members[k]
            if joint_of[b] == jn:
                fn[b] = 0.0
                ft[b] = 0.0
        fn[best] = prm[P_T + jn] / best_lever
        qd[jn] = 0.0
        stalled |= 1 << jn
    _stop_disk(st, fs)
    return stalled


@jit
def _solve2(
    a11: float, a12: float, a21: float, a22: float, b1: float, b2: float
) -> tuple[bool, float, float]:
    det = a11 * a22 - a12 * a21
    scale = abs(a11 * a22) + abs(a12 * a21)
    if scale == 0.0 or abs(det) < 1e-12 * scale:
        return False, 0.0, 0.0
    return True, (b1 * a22 - a12 * b2) / det, (a11 * b2 - a21 * b1) / det


@jit
def geometric_velocity(
    mot: FloatArray, ct: FloatArray, i: int, j: int, x: float, y: float
) -> tuple[bool, float, float]:
    """The unique disk velocity that keeps contact with both bodies i and j."""
    vix, viy = body_velocity(mot, i, x, y)
    vjx, vjy = body_velocity(mot, j, x, y)
    return _solve2(
        ct[i, CT_NX],
        ct[i, CT_NY],
        ct[j, CT_NX],
        ct[j, CT_NY],
        ct[i, CT_NX] * vix + ct[i, CT_NY] * viy,
        ct[j, CT_NX] * vjx + ct[j, CT_NY] * vjy,
    )


@jit_inline
def _jammed(
    prm: FloatArray,
    st: FloatArray,
    seg: FloatArray,
    ct: FloatArray,
    members: IntArray,
    n: int,
    qd: FloatArray,
    joint_of: IntArray,
    fn: FloatArray,
    ft: FloatArray,
    fs: FloatArray,
) -> tuple[int, float, float, float, int, int]:
    """`_pair`'s answer when the pair cannot move the disk: every pushing drive stalls."""
    return (
        ROUTINE_JAM,
        0.0,
        0.0,
        0.0,
        _jam(prm, st, seg, ct, members, n, qd, joint_of, fn, ft, fs),
        -1,
    )


@jit
def _pair(
    prm: FloatArray,
    st: FloatArray,
    seg: FloatArray,
    mot: FloatArray,
    ct: FloatArray,
    members: IntArray,
    n: int,
    i: int,
    j: int,
    qd: FloatArray,
    joint_of: IntArray,
    fn: FloatArray,
    ft: FloatArray,
    fs: FloatArray,
) -> tuple[int, float, float, float, int, int]:
    """Two-body contact (section 2.3): held, carried, jammed in equilibrium (Eqs. 14-15), or
    slipping along both bodies (Eq. 16, solved for the two normal forces).

    Returns (routine, ax, ay, alpha, stalled_mask, single_body): when one contact lets
    go, the routine is the remaining one-contact (or free) routine, already solved, and
    single_body is the body still touching (-1 if none).
    """
    m = prm[P_M]
    radius = prm[P_R]
    x = st[S_X]
    y = st[S_Y]
    omi = mot[i, MOT_OMEGA]
    omj = mot[j, MOT_OMEGA]
    if omi == 0.0 and omj == 0.0:
        _stop_disk(st, fs)
        return ROUTINE_HELD, 0.0, 0.0, 0.0, 0, -1
    rigid = omi == omj and mot[i, MOT_OX] == mot[j, MOT_OX] and mot[i, MOT_OY] == mot[j, MOT_OY]
    if not rigid and pair_in_equilibrium(prm, seg, ct, i, j, joint_of):
        return _jammed(prm, st, seg, ct, members, n, qd, joint_of, fn, ft, fs)
    ok, vx, vy = geometric_velocity(mot, ct, i, j, x, y)
    if not ok:  # parallel faces (configuration 3): no slip possible
        return _jammed(prm, st, seg, ct, members, n, qd, joint_of, fn, ft, fs)
    # bodies other than the pair must not be pushed into the disk by this motion
    for k in range(n):
        b = members[k]
        if b == i or b == j:
            continue
        vbx, vby = body_velocity(mot, b, x, y)
        if ct[b, CT_NX] * (vx - vbx) + ct[b, CT_NY] * (vy - vby) < -SEPARATION_SPEED:
            return _jammed(prm, st, seg, ct, members, n, qd, joint_of, fn, ft, fs)
    st[S_VX] = vx
    st[S_VY] = vy
    st[S_W] = omi if rigid else 0.0  # slip at both links: no rotation (section 2.3.2)
    ain, _, vti, _ = _constraint_accel(mot, ct, i, x, y, vx, vy)
    ajn, _, vtj, _ = _constraint_accel(mot, ct, j, x, y, vx, vy)
    ok, ax, ay = _solve2(ct[i, CT_NX], ct[i, CT_NY], ct[j, CT_NX], ct[j, CT_NY], ain, ajn)
    if not ok:
        return _jammed(prm, st, seg, ct, members, n, qd, joint_of, fn, ft, fs)
    # the geometric velocity can turn within a step: the sliding friction opposes the
    # velocity at mid-step (midpoint rule), so it never pushes the disk along
    half = 0.5 * prm[P_DT]
    fx, fy, _ = surface_friction(
        vx + ax * half, vy + ay * half, 0.0, radius, prm[P_MUSD] * m * prm[P_G]
    )
    fs[0] = fx
    fs[1] = fy
    fs[2] = 0.0  # slipping (no spin) or carried without spinning relative to the finger
    mu_d = prm[P_MULD]
    ci = 0.0
    cj = 0.0
    if not rigid:
        slip_i = vti + radius * omi
        slip_j = vtj + radius * omj
        if abs(slip_i) > SLIP_SPEED:
            ci = -mu_d if slip_i > 0.0 else mu_d
        if abs(slip_j) > SLIP_SPEED:
            cj = -mu_d if slip_j > 0.0 else mu_d
    tix = -ct[i, CT_NY]
    tiy = ct[i, CT_NX]
    tjx = -ct[j, CT_NY]
    tjy = ct[j, CT_NX]
    ok, f_i, f_j = _solve2(
        ct[i, CT_NX] + ci * tix,
        ct[j, CT_NX] + cj * tjx,
        ct[i, CT_NY] + ci * tiy,
        ct[j, CT_NY] + cj * tjy,
        m * ax - fx,
        m * ay - fy,
    )
    if not ok:
        return _jammed(prm, st, seg, ct, members, n, qd, joint_of, fn, ft, fs)
    if f_i < 0.0 or f_j < 0.0:
        # one contact lets go: accept that only if the disk's own motion then really
        # leaves the released body (its normal acceleration exceeds the body's)
        keep = j if f_i < f_j else i
        drop = i if keep == j else j
        fn[drop] = 0.0
        ft[drop] = 0.0
        routine, ax1, ay1, al1 = _one_contact(prm, st, mot, ct, keep, fn, ft, fs)
        free = routine == ROUTINE_FREE or routine == ROUTINE_REST
        consistent = True
        for b in (drop, keep):
            if b == keep and not free:
                continue
            a_req, _, _, _ = _constraint_accel(mot, ct, b, x, y, st[S_VX], st[S_VY])
            if ct[b, CT_NX] * ax1 + ct[b, CT_NY] * ay1 < a_req - 1e-9:
                consistent = False
        if consistent:
            single = keep if (routine == ROUTINE_ONE_STICK or routine == ROUTINE_ONE_SLIP) else -1
            return routine, ax1, ay1, al1, 0, single
        # otherwise both bodies keep their contact and the tensile force is dropped
        st[S_VX] = vx
        st[S_VY] = vy
        st[S_W] = 0.0
        fs[0] = fx
        fs[1] = fy
        fs[2] = 0.0
        f_i = max(f_i, 0.0)
        f_j = max(f_j, 0.0)
    fn[i] = f_i
    ft[i] = ci * f_i
    fn[j] = f_j
    ft[j] = cj * f_j
    return (ROUTINE_CARRY if rigid else ROUTINE_PAIR_SLIP), ax, ay, 0.0, 0, -1


@jit
def joint_efforts(
    seg: FloatArray,
    ct: FloatArray,
    touching: IntArray,
    fn: FloatArray,
    ft: FloatArray,
    eff: FloatArray,
) -> None:
    """Closing-positive resisting torques of the four joints from the contact forces.

    The lower joint carries both links of its finger, the upper joint only the upper link.
    """
    for jn in range(4):
        eff[jn] = 0.0
    for b in range(4):
        if touching[b] == 0:
            continue
        f = b % 2
        nx = ct[b, CT_NX]
        ny = ct[b, CT_NY]
        fx = fn[b] * nx - ft[b] * ny
        fy = fn[b] * ny + ft[b] * nx
        px = ct[b, CT_PX]
        py = ct[b, CT_PY]
        eff[f] += joint_torque(seg, f, px, py, fx, fy)
        if b >= 2:
            eff[b] += joint_torque(seg, b, px, py, fx, fy)


@jit
def solve_contacts(
    prm: FloatArray,
    st: FloatArray,
    seg: FloatArray,
    mot: FloatArray,
    ct: FloatArray,
    qd: FloatArray,
    members: IntArray,
    touching: IntArray,
    joint_of: IntArray,
    fn: FloatArray,
    ft: FloatArray,
    fs: FloatArray,
    eff: FloatArray,
) -> tuple[int, int, int, float, float, float, int, bool]:
    """Choose the routine for the current contacts and solve it.

    Changes the disk's velocity where the routine imposes one (first-contact jump,
    two-contact geometry, jam), stalls drives whose torque would exceed their limit
    (qd set to 0), and fills the contact forces. Returns
    (routine, i, j, ax, ay, alpha, stalled_mask, jammed).
    """
    stalled = 0
    jammed = False
    routine = ROUTINE_REST
    i = -1
    j = -1
    ax = 0.0
    ay = 0.0
    al = 0.0
    vx0 = st[S_VX]
    vy0 = st[S_VY]
    w0 = st[S_W]
    for _attempt in range(6):
        # each attempt starts from the velocities the step began with (a drive that
        # stalls leaves nothing of the motion it would have imposed), except after a jam:
        # the disk has stopped between the stalled links (impact inertia neglected)
        if not jammed:
            st[S_VX] = vx0
            st[S_VY] = vy0
            st[S_W] = w0
        body_motions(seg, qd, mot)
        driving_joints(qd, joint_of)
        n = active_contacts(st, mot, ct, members, touching)
        for b in range(N_BODIES):
            if touching[b] == 0:
                fn[b] = 0.0
                ft[b] = 0.0
        i = -1
        j = -1
        ax = 0.0
        ay = 0.0
        al = 0.0
        s_mask = 0
        if n == 0:
            routine, ax, ay, al = _free(prm, st, fs)
        elif n == 1:
            i = members[0]
            routine, ax, ay, al = _one_contact(prm, st, mot, ct, i, fn, ft, fs)
            if routine == ROUTINE_FREE or routine == ROUTINE_REST:
                i = -1
        else:
            closure = False
            oi = members[0]
            oj = members[1]
            if n >= 3:
                closure, oi, oj = form_closure(ct, members, n)
            any_moving = False
            for k in range(n):
                if mot[members[k], MOT_OMEGA] != 0.0:
                    any_moving = True
            if not any_moving:
                _stop_disk(st, fs)
                routine = ROUTINE_HELD
            elif closure:
                routine = ROUTINE_JAM
                s_mask = _jam(prm, st, seg, ct, members, n, qd, joint_of, fn, ft, fs)
                stalled |= s_mask
            else:
                routine, ax, ay, al, s_mask, single = _pair(
                    prm, st, seg, mot, ct, members, n, oi, oj, qd, joint_of, fn, ft, fs
                )
                stalled |= s_mask
                if routine == ROUTINE_PAIR_SLIP or routine == ROUTINE_CARRY:
                    i = oi
                    j = oj
                elif routine == ROUTINE_ONE_STICK or routine == ROUTINE_ONE_SLIP:
                    i = single
                for k in range(n):
                    b = members[k]
                    if b != i and b != j:
                        if routine != ROUTINE_JAM and routine != ROUTINE_HELD:
                            fn[b] = 0.0
                            ft[b] = 0.0
        if routine == ROUTINE_JAM:
            jammed = True
            if s_mask != 0:
                continue  # re-solve with the stalled links standing still
            break
        # a drive whose resisting torque would exceed its limit stalls
        joint_efforts(seg, ct, touching, fn, ft, eff)
        over = False
        for jn in range(4):
            if qd[jn] != 0.0 and eff[jn] > prm[P_T + jn] * (1.0 + 1e-12):
                qd[jn] = 0.0
                stalled |= 1 << jn
                over = True
        if not over:
            break
    joint_efforts(seg, ct, touching, fn, ft, eff)
    return routine, i, j, ax, ay, al, stalled, jammed
