"""Hand-hand contact: the gaps between the hand's own bodies and the finger interference rule.

Every body's core is a convex polygon (a segment for a capsule link and the palm, with
the capsule radius as rounding; the rectangle for a flat-ended bar, no rounding), so
the gap of two bodies is the signed distance of their cores minus both roundings: the
shortest vertex-edge distance when a separating axis exists, else minus the penetration
depth along the best of the candidate axes (each core's axis direction and normal,
complete for segments, points and rectangles).

The pairs that must stay apart (docs/MODEL.md, Options, finger interference):
* the links of different fingers, A-B, A-D, C-B, C-D (only with finger interference on);
* each upper link with the palm, C-palm and D-palm;
* each lower link's far end with the palm once the link is past the vertical (the lower
  link and the palm meet at the lower joint, so only its far end can run into the palm);
* each upper link's tip with its own lower link once folded past a right angle (they
  meet at the upper joint).

Rule (with finger interference on): a joint whose motion this step would bring one of
its bodies into another body of the hand is slowed so that the two just touch at the end
of the step (the first touch, found by bisection); a joint that drives into a body it
already touches stalls, which the nonbackdrivable drive treats as reaching its torque
limit. A joint "drives into" a pair when moving it alone closes the pair's gap.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from .geometry import SEG_AX, SEG_AY, SEG_BX, SEG_BY, SEG_RAD, body_segments_at, is_square
from .jit import jit, jit_alloc, jit_inline
from .layout import (
    BODY_A,
    BODY_B,
    BODY_C,
    BODY_D,
    BODY_PALM,
    CONTACT_TOL,
    P_DT,
    P_LL,
    P_LU,
    S_BLOCKED,
    S_BLOCKER,
    S_Q,
)

__all__ = [
    "N_PAIRS",
    "PAIR_FIRST",
    "PAIR_SECOND",
    "PAIR_END",
    "FINGER_PAIRS",
    "pair_active",
    "pair_gap",
    "hand_min_gap",
    "interference_speeds",
]

FloatArray = npt.NDArray[np.float64]

# the pairs of bodies that must not overlap; PAIR_END marks a pair whose first member
# counts only by its far end (1) and the gate of that pair (the link past a right angle)
PAIR_FIRST = (BODY_A, BODY_A, BODY_C, BODY_C, BODY_C, BODY_D, BODY_A, BODY_B, BODY_C, BODY_D)
PAIR_SECOND = (
    BODY_B,
    BODY_D,
    BODY_B,
    BODY_D,
    BODY_PALM,
    BODY_PALM,
    BODY_PALM,
    BODY_PALM,
    BODY_A,
    BODY_B,
)
PAIR_END = (0, 0, 0, 0, 0, 0, 1, 1, 1, 1)
N_PAIRS = 10
FINGER_PAIRS = 4  # the first four pairs join links of different fingers

_BISECTIONS = 48


@jit_inline
def _polygon(
    prm: FloatArray, seg: FloatArray, b: int, end: bool, poly: FloatArray, k: int
) -> tuple[int, float]:
    """Write the core of body b (or only its far end) into poly[k]; (vertices, rounding)."""
    ax = seg[b, SEG_AX]
    ay = seg[b, SEG_AY]
    bx = seg[b, SEG_BX]
    by = seg[b, SEG_BY]
    r = seg[b, SEG_RAD]
    if not is_square(prm, b):
        if end:
            poly[k, 0, 0] = bx
            poly[k, 0, 1] = by
            return 1, r
        poly[k, 0, 0] = ax
        poly[k, 0, 1] = ay
        poly[k, 1, 0] = bx
        poly[k, 1, 1] = by
        return 2, r
    length = math.hypot(bx - ax, by - ay)
    px = -(by - ay) / length * r  # r times the left normal of a -> b
    py = (bx - ax) / length * r
    if end:
        poly[k, 0, 0] = bx - px
        poly[k, 0, 1] = by - py
        poly[k, 1, 0] = bx + px
        poly[k, 1, 1] = by + py
        return 2, 0.0
    poly[k, 0, 0] = ax - px
    poly[k, 0, 1] = ay - py
    poly[k, 1, 0] = bx - px
    poly[k, 1, 1] = by - py
    poly[k, 2, 0] = bx + px
    poly[k, 2, 1] = by + py
    poly[k, 3, 0] = ax + px
    poly[k, 3, 1] = ay + py
    return 4, 0.0


@jit_inline
def _separation(poly: FloatArray, na: int, nb: int, ux: float, uy: float) -> float:
    """Largest gap between the two polygons' projections on the direction +-u."""
    a_lo = math.inf
    a_hi = -math.inf
    for v in range(na):
        d = poly[0, v, 0] * ux + poly[0, v, 1] * uy
        a_lo = min(a_lo, d)
        a_hi = max(a_hi, d)
    b_lo = math.inf
    b_hi = -math.inf
    for v in range(nb):
        d = poly[1, v, 0] * ux + poly[1, v, 1] * uy
        b_lo = min(b_lo, d)
        b_hi = max(b_hi, d)
    return max(b_lo - a_hi, a_lo - b_hi)


@jit_inline
def _point_edge(px: float, py: float, ax: float, ay: float, bx: float, by: float) -> float:
    dx = bx - ax
    dy = by - ay
    len2 = dx * dx + dy * dy
    s = 0.0
    if len2 > 0.0:
        s = min(max(((px - ax) * dx + (py - ay) * dy) / len2, 0.0), 1.0)
    return math.hypot(px - ax - s * dx, py - ay - s * dy)


@jit_inline
def _vertex_edge(poly: FloatArray, na: int, nb: int) -> float:
    """Shortest distance from a vertex of one polygon to the other's outline."""
    d = math.inf
    for p in range(2):
        q = 1 - p
        n_own = na if p == 0 else nb
        n_other = nb if p == 0 else na
        for v in range(n_own):
            px = poly[p, v, 0]
            py = poly[p, v, 1]
            if n_other == 1:
                d = min(d, math.hypot(px - poly[q, 0, 0], py - poly[q, 0, 1]))
                continue
            n_edges = 1 if n_other == 2 else n_other
            for e in range(n_edges):
                f = (e + 1) % n_other
                ex = poly[q, e, 0]
                ey = poly[q, e, 1]
                d = min(d, _point_edge(px, py, ex, ey, poly[q, f, 0], poly[q, f, 1]))
    return d


@jit_inline
def _core_gap(poly: FloatArray, na: int, nb: int) -> float:
    """Signed distance of the two cores in poly[0], poly[1] (negative: penetration depth)."""
    sep = -math.inf
    for p in range(2):
        n = na if p == 0 else nb
        if n < 2:
            continue
        dx = poly[p, 1, 0] - poly[p, 0, 0]
        dy = poly[p, 1, 1] - poly[p, 0, 1]
        length = math.hypot(dx, dy)
        if length == 0.0:
            continue
        ux = dx / length
        uy = dy / length
        sep = max(sep, _separation(poly, na, nb, ux, uy))
        sep = max(sep, _separation(poly, na, nb, -uy, ux))
    if na == 1 and nb == 1:
        return math.hypot(poly[0, 0, 0] - poly[1, 0, 0], poly[0, 0, 1] - poly[1, 0, 1])
    if sep > 0.0:
        return _vertex_edge(poly, na, nb)
    return sep


@jit
def pair_active(prm: FloatArray, q: FloatArray, at: int, p: int) -> bool:
    """Whether pair p is checked at joint coordinates q = q[at : at + 4]: the inter-finger
    pairs with finger interference on (the caller's choice), the far-end pairs only past a
    right angle (a lower link over the palm, an upper link folded onto its lower link)."""
    if PAIR_END[p] == 0:
        return True
    jn = PAIR_FIRST[p]  # the far-end pairs' first body is driven by the joint of its index
    return bool(q[at + jn] > 0.5 * math.pi)


@jit
def pair_gap(prm: FloatArray, seg: FloatArray, p: int, poly: FloatArray) -> float:
    """Gap (m, negative = overlap) of the bodies of pair p at the pose `seg`."""
    na, ra = _polygon(prm, seg, PAIR_FIRST[p], PAIR_END[p] == 1, poly, 0)
    nb, rb = _polygon(prm, seg, PAIR_SECOND[p], False, poly, 1)
    return _core_gap(poly, na, nb) - ra - rb


@jit_alloc
def hand_min_gap(prm: FloatArray, q: FloatArray, fingers: bool) -> float:
    """Smallest gap (m) over the checked pairs at joint coordinates q (`fingers`: include
    the inter-finger pairs); +inf when no pair is checked. For tests and reports."""
    seg = np.empty((5, 5))
    poly = np.empty((2, 4, 2))
    body_segments_at(prm, q, 0, seg)
    g = math.inf
    for p in range(N_PAIRS):
        if p < FINGER_PAIRS and not fingers:
            continue
        if pair_active(prm, q, 0, p):
            g = min(g, pair_gap(prm, seg, p, poly))
    return g


@jit_inline
def _gap_bound(seg: FloatArray, p: int) -> float:
    """A lower bound (m) of pair p's gap at the pose `seg`: the bodies' bounding circles
    (centre at the segment's middle, radius half its length plus E: a bar's corners and
    a capsule's ends lie inside)."""
    a = PAIR_FIRST[p]
    b = PAIR_SECOND[p]
    ax = 0.5 * (seg[a, SEG_AX] + seg[a, SEG_BX])
    ay = 0.5 * (seg[a, SEG_AY] + seg[a, SEG_BY])
    ra = 0.5 * math.hypot(seg[a, SEG_BX] - seg[a, SEG_AX], seg[a, SEG_BY] - seg[a, SEG_AY])
    bx = 0.5 * (seg[b, SEG_AX] + seg[b, SEG_BX])
    by = 0.5 * (seg[b, SEG_AY] + seg[b, SEG_BY])
    rb = 0.5 * math.hypot(seg[b, SEG_BX] - seg[b, SEG_AX], seg[b, SEG_BY] - seg[b, SEG_AY])
    return float(math.hypot(ax - bx, ay - by) - ra - rb - seg[a, SEG_RAD] - seg[b, SEG_RAD])


@jit_inline
def _moves(jn: int, b: int) -> bool:
    """Joint jn moves body b (a lower joint carries its finger's both links)."""
    if b == BODY_PALM:
        return False
    if jn < 2:
        return b == jn or b == jn + 2
    return b == jn


@jit_inline
def _gap_at(
    prm: FloatArray,
    st: FloatArray,
    qd: FloatArray,
    scale: FloatArray,
    t: float,
    only: int,
    p: int,
    q_try: FloatArray,
    seg: FloatArray,
    poly: FloatArray,
) -> float:
    """Gap of pair p after the fraction t of the step at speeds qd * scale (only joint
    `only` when only >= 0); +inf when the pair is not checked at that pose."""
    dt = prm[P_DT]
    for k in range(4):
        w = qd[k] * scale[k]
        if only >= 0 and k != only:
            w = 0.0
        q_try[k] = st[S_Q + k] + w * t * dt
    if not pair_active(prm, q_try, 0, p):
        return math.inf
    body_segments_at(prm, q_try, 0, seg)
    return pair_gap(prm, seg, p, poly)


@jit
def interference_speeds(
    prm: FloatArray,
    st: FloatArray,
    qd: FloatArray,
    fingers: bool,
    q_try: FloatArray,
    seg: FloatArray,
    poly: FloatArray,
    gap_now: FloatArray,
    scale: FloatArray,
) -> int:
    """Apply the interference rule to the step's joint speeds qd (rad/s) in place.

    `fingers`: check the inter-finger pairs too. `scale` holds 8 work values, `gap_now`
    N_PAIRS. Writes S_BLOCKED and S_BLOCKER of `st`; returns the mask of joints that stall
    (they touch a body they drive into). Every pair is judged against the same speeds
    within a round, so the rule does not depend on the order of the pairs (mirror
    symmetry)."""
    for jn in range(4):
        st[S_BLOCKER + jn] = 0.0
    st[S_BLOCKED] = 0.0
    moving = False
    for jn in range(4):
        scale[jn] = 1.0
        moving = moving or qd[jn] != 0.0
    if not moving:
        return 0
    reach = prm[P_LL] + prm[P_LU]
    travel = 0.0  # m, an upper bound of how far any point of the hand moves this step
    for jn in range(4):
        travel += abs(qd[jn]) * prm[P_DT] * reach
    body_segments_at(prm, st, S_Q, seg)
    far = 0  # pairs that cannot touch within this step (bounding circles far apart)
    for p in range(N_PAIRS):
        gap_now[p] = math.inf
        if p < FINGER_PAIRS and not fingers:
            continue
        if _gap_bound(seg, p) > 2.0 * travel + CONTACT_TOL:
            far |= 1 << p
            continue
        gap_now[p] = _gap_at(prm, st, qd, scale, 0.0, -1, p, q_try, seg, poly)
    stalled = 0
    found = True
    for _round in range(4):
        found = False
        for jn in range(4):
            scale[4 + jn] = scale[jn]
        for p in range(N_PAIRS):
            if (p < FINGER_PAIRS and not fingers) or far & (1 << p):
                continue
            g0 = gap_now[p]
            if g0 != math.inf and g0 > 2.0 * travel + CONTACT_TOL:
                continue  # too far apart to touch within this step
            g1 = _gap_at(prm, st, qd, scale, 1.0, -1, p, q_try, seg, poly)
            if not (g1 < -0.5 * CONTACT_TOL and g1 < g0 - 1e-13):
                continue
            found = True
            driving = 0
            involved = 0
            for jn in range(4):
                if qd[jn] * scale[jn] == 0.0:
                    continue
                if not (_moves(jn, PAIR_FIRST[p]) or _moves(jn, PAIR_SECOND[p])):
                    continue
                involved |= 1 << jn
                ga = _gap_at(prm, st, qd, scale, 1.0, jn, p, q_try, seg, poly)
                if ga < -0.5 * CONTACT_TOL and ga < g0 - 1e-13:
                    driving |= 1 << jn
            if driving == 0:
                driving = involved
            t_ok = 0.0
            if g0 > CONTACT_TOL:  # not touching yet: move on to the first touch
                lo = 0.0
                hi = 1.0
                for _b in range(_BISECTIONS):
                    mid = 0.5 * (lo + hi)
                    g = _gap_at(prm, st, qd, scale, mid, -1, p, q_try, seg, poly)
                    if g >= -0.5 * CONTACT_TOL:
                        lo = mid
                    else:
                        hi = mid
                t_ok = lo if lo * travel > 1e-12 else 0.0
            for jn in range(4):
                if not driving & (1 << jn):
                    continue
                scale[4 + jn] = min(scale[4 + jn], scale[jn] * t_ok)
                if t_ok == 0.0:
                    stalled |= 1 << jn
                    other = PAIR_SECOND[p] if _moves(jn, PAIR_FIRST[p]) else PAIR_FIRST[p]
                    st[S_BLOCKER + jn] = int(st[S_BLOCKER + jn]) | (1 << other)
        for jn in range(4):
            scale[jn] = scale[4 + jn]
        if not found:
            break
    if found:  # still colliding after every round: everything involved stops
        for jn in range(4):
            if qd[jn] * scale[jn] != 0.0:
                for p in range(N_PAIRS):
                    if (p < FINGER_PAIRS and not fingers) or far & (1 << p):
                        continue
                    if not (_moves(jn, PAIR_FIRST[p]) or _moves(jn, PAIR_SECOND[p])):
                        continue
                    g1 = _gap_at(prm, st, qd, scale, 1.0, -1, p, q_try, seg, poly)
                    if g1 < -0.5 * CONTACT_TOL and g1 < gap_now[p] - 1e-13:
                        scale[jn] = 0.0
                        stalled |= 1 << jn
    for jn in range(4):
        qd[jn] = qd[jn] * scale[jn]
    st[S_BLOCKED] = stalled
    return stalled
