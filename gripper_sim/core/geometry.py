"""Hand geometry: link poses, body motions and disk-link contacts (G-S routines).

Shapes (docs/MODEL.md section 2 and "Options"): by default each link is a capsule, the segment
joint-to-tip swept by a disc of radius E (the finger's half thickness), so the grasping
faces sit E off the link axis and tips and joints are rounded. With the `square` end shape
(per link pair, lower and upper) a link is the flat-ended bar of thickness 2 E whose ends
lie at its joint and at its length: a rectangle with sharp corners. The palm is always the
capsule of the segment between the lower joints, radius P_O: its face lies P_O off the
joint line, its ends are rounded.

Frame `palm`: origin at the palm centre, +x towards finger 1's lower joint, +y into the
workspace. Finger 1 (links A, C) closes counter-clockwise, finger 2 (B, D) clockwise;
finger 2 is computed as the exact mirror image of finger 1 (x -> -x) so that mirrored
inputs give mirrored results to the last bit.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from .jit import jit, jit_inline
from .layout import (
    BODY_A,
    BODY_B,
    BODY_C,
    BODY_D,
    BODY_PALM,
    END_SQUARE,
    N_BODIES,
    P_E1,
    P_E2,
    P_END_LOWER,
    P_END_UPPER,
    P_LL,
    P_LU,
    P_P,
    P_PO,
    P_R,
)

__all__ = [
    "SEG_AX",
    "SEG_AY",
    "SEG_BX",
    "SEG_BY",
    "SEG_RAD",
    "MOT_OX",
    "MOT_OY",
    "MOT_OMEGA",
    "CT_GAP",
    "CT_NX",
    "CT_NY",
    "CT_PX",
    "CT_PY",
    "CT_KAPPA",
    "body_segments",
    "body_segments_at",
    "body_motions",
    "closest_on_segment",
    "closest_on_bar",
    "is_square",
    "disk_contact_square",
    "disk_contacts",
    "segment_distance",
    "body_velocity",
    "min_gap",
]

FloatArray = npt.NDArray[np.float64]

# columns of the `seg` array (one row per body): segment a -> b and capsule radius
SEG_AX = 0
SEG_AY = 1
SEG_BX = 2
SEG_BY = 3
SEG_RAD = 4
# columns of the `mot` array: fixed pivot and absolute angular velocity (rad/s, CCW +)
MOT_OX = 0
MOT_OY = 1
MOT_OMEGA = 2
# columns of the `ct` array: gap (m), unit normal into the object, contact point on the
# object's rim, and the curvature term 1/(r + R) of a rounded end (0 on a flat face)
CT_GAP = 0
CT_NX = 1
CT_NY = 2
CT_PX = 3
CT_PY = 4
CT_KAPPA = 5


@jit
def body_segments(prm: FloatArray, q: FloatArray, seg: FloatArray) -> None:
    """Fill `seg` (5 x 5) with each body's segment and radius at joint coordinates q."""
    body_segments_at(prm, q, 0, seg)


@jit_inline
def body_segments_at(prm: FloatArray, src: FloatArray, at: int, seg: FloatArray) -> None:
    """`body_segments` with q = src[at : at + 4] (no slice on the hot path)."""
    q0 = src[at]
    q1 = src[at + 1]
    q2 = src[at + 2]
    q3 = src[at + 3]
    half_p = 0.5 * prm[P_P]
    ll = prm[P_LL]
    lu = prm[P_LU]
    # finger 1: A from (P/2, 0) at angle q_A; C at angle q_A + q_C
    ca = math.cos(q0)
    sa = math.sin(q0)
    tax = half_p + ll * ca
    tay = ll * sa
    cc = math.cos(q0 + q2)
    sc = math.sin(q0 + q2)
    seg[BODY_A, 0] = half_p
    seg[BODY_A, 1] = 0.0
    seg[BODY_A, 2] = tax
    seg[BODY_A, 3] = tay
    seg[BODY_A, 4] = prm[P_E1]
    seg[BODY_C, 0] = tax
    seg[BODY_C, 1] = tay
    seg[BODY_C, 2] = tax + lu * cc
    seg[BODY_C, 3] = tay + lu * sc
    seg[BODY_C, 4] = prm[P_E1]
    # finger 2: the mirror image, computed with the same operations and a sign flip
    cb = math.cos(q1)
    sb = math.sin(q1)
    tbx = half_p + ll * cb
    tby = ll * sb
    cd = math.cos(q1 + q3)
    sd = math.sin(q1 + q3)
    seg[BODY_B, 0] = -half_p
    seg[BODY_B, 1] = 0.0
    seg[BODY_B, 2] = -tbx
    seg[BODY_B, 3] = tby
    seg[BODY_B, 4] = prm[P_E2]
    seg[BODY_D, 0] = -tbx
    seg[BODY_D, 1] = tby
    seg[BODY_D, 2] = -(tbx + lu * cd)
    seg[BODY_D, 3] = tby + lu * sd
    seg[BODY_D, 4] = prm[P_E2]
    seg[BODY_PALM, 0] = -half_p
    seg[BODY_PALM, 1] = 0.0
    seg[BODY_PALM, 2] = half_p
    seg[BODY_PALM, 3] = 0.0
    seg[BODY_PALM, 4] = prm[P_PO]


@jit
def body_motions(seg: FloatArray, qd: FloatArray, mot: FloatArray) -> None:
    """Fill `mot` (5 x 3): each body's fixed pivot and absolute angular velocity.

    The triggered drive moves at most one joint per finger, so each link turns about one
    fixed pivot during a step: both links of a finger about the lower joint while the lower
    joint is driven, the upper link about the upper joint after the switch-over.
    """
    for f in range(2):
        lower = f
        upper = f + 2
        sign = 1.0 if f == 0 else -1.0  # finger 1 closes CCW, finger 2 CW
        if qd[lower] != 0.0:
            om = sign * qd[lower]
            for b in (lower, upper):
                mot[b, MOT_OX] = seg[lower, SEG_AX]
                mot[b, MOT_OY] = seg[lower, SEG_AY]
                mot[b, MOT_OMEGA] = om
        else:
            mot[lower, MOT_OX] = seg[lower, SEG_AX]
            mot[lower, MOT_OY] = seg[lower, SEG_AY]
            mot[lower, MOT_OMEGA] = 0.0
            mot[upper, MOT_OX] = seg[upper, SEG_AX]
            mot[upper, MOT_OY] = seg[upper, SEG_AY]
            mot[upper, MOT_OMEGA] = sign * qd[upper]
    mot[BODY_PALM, MOT_OX] = 0.0
    mot[BODY_PALM, MOT_OY] = 0.0
    mot[BODY_PALM, MOT_OMEGA] = 0.0


@jit
def closest_on_segment(
    ax: float, ay: float, bx: float, by: float, px: float, py: float
) -> tuple[float, float, float]:
    """Closest point (cx, cy) of segment a-b to p, and its parameter s in [0, 1]."""
    dx = bx - ax
    dy = by - ay
    len2 = dx * dx + dy * dy
    s = 0.0
    if len2 > 0.0:
        s = ((px - ax) * dx + (py - ay) * dy) / len2
        if s < 0.0:
            s = 0.0
        elif s > 1.0:
            s = 1.0
    return ax + s * dx, ay + s * dy, s


@jit_inline
def is_square(prm: FloatArray, b: int) -> bool:
    """True when body b is a flat-ended bar (a link of the `square` end shape)."""
    if b == BODY_A or b == BODY_B:
        return bool(prm[P_END_LOWER] == END_SQUARE)
    if b == BODY_C or b == BODY_D:
        return bool(prm[P_END_UPPER] == END_SQUARE)
    return False


@jit_inline
def closest_on_bar(
    seg: FloatArray, b: int, px: float, py: float
) -> tuple[float, float, bool, bool, float, float, float]:
    """Closest point of the flat-ended bar b (the rectangle of half-width SEG_RAD around
    the segment a-b) to p.

    Returns (cx, cy, corner, inside, depth, fnx, fny): the closest point, whether it is one
    of the four corners, whether p lies inside the bar and, if so, its depth below the
    nearest side and that side's outward unit normal."""
    ax = seg[b, SEG_AX]
    ay = seg[b, SEG_AY]
    dx = seg[b, SEG_BX] - ax
    dy = seg[b, SEG_BY] - ay
    length = math.hypot(dx, dy)
    hw = seg[b, SEG_RAD]
    ex = dx / length
    ey = dy / length
    rx = px - ax
    ry = py - ay
    u = rx * ex + ry * ey  # along the bar, from its joint end
    v = -rx * ey + ry * ex  # across, +v on the left of a -> b
    cu = min(max(u, 0.0), length)
    cv = min(max(v, -hw), hw)
    inside = 0.0 < u < length and -hw < v < hw
    if inside:
        depth = hw - abs(v)
        fu = 0.0
        fv = 1.0 if v >= 0.0 else -1.0
        if u < depth:
            depth = u
            fu = -1.0
            fv = 0.0
        if length - u < depth:
            depth = length - u
            fu = 1.0
            fv = 0.0
        return px, py, False, True, depth, fu * ex - fv * ey, fu * ey + fv * ex
    corner = (u <= 0.0 or u >= length) and (v <= -hw or v >= hw)
    return ax + cu * ex - cv * ey, ay + cu * ey + cv * ex, corner, False, 0.0, 0.0, 0.0


@jit_inline
def disk_contact_square(
    seg: FloatArray, b: int, px: float, py: float, radius: float
) -> tuple[float, float, float, float]:
    """(gap m, nx, ny, kappa 1/m) of a disk of `radius` centred at p with the bar b: the
    normal points from the bar into the disk; kappa is 1/R at a corner, 0 on a side."""
    cx, cy, corner, inside, depth, fnx, fny = closest_on_bar(seg, b, px, py)
    if inside:  # deep overlap: out through the nearest side
        return -depth - radius, fnx, fny, 0.0
    dx = px - cx
    dy = py - cy
    dist = math.hypot(dx, dy)
    if dist > 0.0:
        return dist - radius, dx / dist, dy / dist, (1.0 / radius if corner else 0.0)
    return -radius, 0.0, 1.0, 0.0  # centre on the outline: any normal will do


@jit_inline
def disk_contacts(prm: FloatArray, seg: FloatArray, px: float, py: float, ct: FloatArray) -> None:
    """Fill `ct` (5 x 6): gap, normal, rim contact point and end curvature for each body.

    The disk touches body b when its centre lies R + r_b from b's segment; on the flat face
    of link A that is Eq. 1, p = l_A i_l + (R + E) i_alpha (l_A along the link from the
    joint, i_alpha across it), and on a rounded end the same distance to the end point.
    """
    radius = prm[P_R]
    any_square = prm[P_END_LOWER] == END_SQUARE or prm[P_END_UPPER] == END_SQUARE
    for b in range(N_BODIES):
        if any_square and is_square(prm, b):
            gap, nx, ny, kappa = disk_contact_square(seg, b, px, py, radius)
            ct[b, CT_GAP] = gap
            ct[b, CT_NX] = nx
            ct[b, CT_NY] = ny
            ct[b, CT_PX] = px - radius * nx
            ct[b, CT_PY] = py - radius * ny
            ct[b, CT_KAPPA] = kappa
            continue
        cx, cy, s = closest_on_segment(
            seg[b, SEG_AX], seg[b, SEG_AY], seg[b, SEG_BX], seg[b, SEG_BY], px, py
        )
        dx = px - cx
        dy = py - cy
        dist = math.hypot(dx, dy)
        r = seg[b, SEG_RAD]
        if dist > 0.0:
            nx = dx / dist
            ny = dy / dist
        else:  # centre on the axis: deep overlap, any normal will do
            nx = 0.0
            ny = 1.0
        ct[b, CT_GAP] = dist - (r + radius)
        ct[b, CT_NX] = nx
        ct[b, CT_NY] = ny
        ct[b, CT_PX] = px - radius * nx
        ct[b, CT_PY] = py - radius * ny
        ends = s <= 0.0 or s >= 1.0
        ct[b, CT_KAPPA] = 1.0 / (r + radius) if ends else 0.0


@jit_inline
def min_gap(ct: FloatArray) -> float:
    """Smallest gap over all bodies, m (negative = overlap)."""
    g = float(ct[0, CT_GAP])
    for b in range(1, N_BODIES):
        g = min(g, float(ct[b, CT_GAP]))
    return g


@jit_inline
def body_velocity(mot: FloatArray, b: int, x: float, y: float) -> tuple[float, float]:
    """Velocity (m/s) of body b's material point at (x, y).

    The disk's velocity relative to the body is v_rel = v - this: for link A (turning at
    omega_A about its joint) v = v_rel + omega_A z x p is Eq. 2,
    v = [l_A_dot - omega_A (R + E)] i_l + omega_A l_A i_alpha.
    """
    om = mot[b, MOT_OMEGA]
    return -om * (y - mot[b, MOT_OY]), om * (x - mot[b, MOT_OX])


@jit
def segment_distance(
    ax: float, ay: float, bx: float, by: float, cx: float, cy: float, dx: float, dy: float
) -> float:
    """Shortest distance between segments a-b and c-d (no crossing test needed here:
    callers only ask about segments whose capsules must stay apart)."""
    d = math.inf
    x, y, _ = closest_on_segment(cx, cy, dx, dy, ax, ay)
    d = min(d, math.hypot(ax - x, ay - y))
    x, y, _ = closest_on_segment(cx, cy, dx, dy, bx, by)
    d = min(d, math.hypot(bx - x, by - y))
    x, y, _ = closest_on_segment(ax, ay, bx, by, cx, cy)
    d = min(d, math.hypot(cx - x, cy - y))
    x, y, _ = closest_on_segment(ax, ay, bx, by, dx, dy)
    d = min(d, math.hypot(dx - x, dy - y))
    return d
