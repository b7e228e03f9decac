"""Analytical-static (A-S) checks: two-contact equilibrium and form closure (sections 2.3-2.4).

Normals are unit vectors from each contacting body into the object. For two contacts,
Psi is the angle subtended by the two contacting bodies' faces, Psi = pi - angle(n_i, n_j)
(0 for parallel faces squeezing along one line); the grasp is in equilibrium if
|Psi| <= 2 lambda, lambda = atan(mu_L) (Eq. 14), or if the surface friction holds the
residual squeeze, mu_S m g >= 2 F_N (sin(Psi/2) - mu_L cos(Psi/2)) (Eq. 15), with F_N
the normal force at which the first joint involved reaches its torque limit.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from .geometry import CT_NX, CT_NY, CT_PX, CT_PY, SEG_AX, SEG_AY
from .jit import jit, jit_inline
from .layout import P_G, P_M, P_MULS, P_MUSS, P_T

__all__ = [
    "psi_angle",
    "friction_equilibrium",
    "squeeze_force_limit",
    "pair_in_equilibrium",
    "form_closure",
    "joint_torque",
]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@jit
def psi_angle(nix: float, niy: float, njx: float, njy: float) -> float:
    """Psi = pi - angle between the two contact normals, rad, in [0, pi]."""
    c = nix * njx + niy * njy
    c = max(-1.0, min(1.0, c))
    return math.pi - math.acos(c)


@jit
def friction_equilibrium(psi: float, mu_l: float) -> bool:
    """Eq. 14: tan(Psi/2) <= mu_L, i.e. the chord between the contacts lies in both cones."""
    return 0.5 * psi <= math.atan(mu_l) + 1e-12


@jit_inline
def joint_torque(seg: FloatArray, joint: int, px: float, py: float, fx: float, fy: float) -> float:
    """Closing-positive resisting torque (N m) at `joint` from force (fx, fy) on the object
    applied at (px, py) by a link that this joint carries."""
    finger = joint % 2
    ox = seg[joint, SEG_AX]  # lower joint of body `finger`, upper joint at tip of lower link
    oy = seg[joint, SEG_AY]
    moment = float((px - ox) * fy - (py - oy) * fx)
    return moment if finger == 0 else -moment


@jit
def squeeze_force_limit(
    prm: FloatArray, seg: FloatArray, ct: FloatArray, i: int, j: int, joint_of: IntArray
) -> float:
    """Normal force (N, equal at both contacts) at which the first joint driving body i or
    j reaches its torque limit while squeezing the object out along the bisector.

    `joint_of[b]` is the joint that drives body b now (-1: body not driven). Returns inf
    when no driven joint resists the squeeze.
    """
    mu = prm[P_MULS]
    dx = ct[i, CT_NX] + ct[j, CT_NX]
    dy = ct[i, CT_NY] + ct[j, CT_NY]
    limit = math.inf
    for jn in range(4):
        tau = 0.0
        involved = False
        for k in (i, j):
            if joint_of[k] != jn:
                continue
            involved = True
            nx = ct[k, CT_NX]
            ny = ct[k, CT_NY]
            tx = -ny
            ty = nx
            along = dx * tx + dy * ty
            c = 0.0
            if along > 0.0:
                c = -mu
            elif along < 0.0:
                c = mu
            tau += joint_torque(seg, jn, ct[k, CT_PX], ct[k, CT_PY], nx + c * tx, ny + c * ty)
        if involved and tau > 0.0:
            limit = min(limit, prm[P_T + jn] / tau)
    return limit


@jit
def pair_in_equilibrium(
    prm: FloatArray, seg: FloatArray, ct: FloatArray, i: int, j: int, joint_of: IntArray
) -> bool:
    """Eqs. 14-15 for the contact pair (i, j)."""
    psi = psi_angle(ct[i, CT_NX], ct[i, CT_NY], ct[j, CT_NX], ct[j, CT_NY])
    mu_l = prm[P_MULS]
    if friction_equilibrium(psi, mu_l):
        return True
    f_limit = squeeze_force_limit(prm, seg, ct, i, j, joint_of)
    if f_limit == math.inf:
        return False
    residual = 2.0 * f_limit * (math.sin(0.5 * psi) - mu_l * math.cos(0.5 * psi))
    return bool(prm[P_MUSS] * prm[P_M] * prm[P_G] >= residual)


@jit
def form_closure(ct: FloatArray, members: IntArray, n: int) -> tuple[bool, int, int]:
    """Translational form closure of the contacts `members[:n]` (section 2.4.1).

    Closure holds when n >= 3 and every pair of angularly adjacent normals is less than
    pi apart. Returns (closure, outer_i, outer_j): the outer pair bounds the largest gap.
    Sorts `members[:n]` by normal angle in place.
    """
    if n < 2:
        return False, -1, -1
    # insertion sort of members[:n] by normal angle, in place (n <= 5, no allocation)
    for k in range(1, n):
        b = members[k]
        a_b = math.atan2(ct[b, CT_NY], ct[b, CT_NX])
        m = k - 1
        while m >= 0 and math.atan2(ct[members[m], CT_NY], ct[members[m], CT_NX]) > a_b:
            members[m + 1] = members[m]
            m -= 1
        members[m + 1] = b
    best_gap = -1.0
    oi = -1
    oj = -1
    for k in range(n):
        a = members[k]
        c = members[(k + 1) % n]
        gap = math.atan2(ct[c, CT_NY], ct[c, CT_NX]) - math.atan2(ct[a, CT_NY], ct[a, CT_NX])
        if k == n - 1:
            gap += 2.0 * math.pi
        if gap > best_gap:
            best_gap = gap
            oi = a
            oj = c
    closure = n >= 3 and best_gap < math.pi - 1e-9
    return closure, oi, oj
