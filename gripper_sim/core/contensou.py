"""Support-surface friction of a sliding, spinning disk with the Contensou effect.

A disk of radius R under uniform pressure, sliding at speed v and spinning at theta_dot,
u = v / (|theta_dot| R): the friction force F opposes v and the torque M opposes
theta_dot, F = mu N f(u), M = mu N R m(u) (closed forms in docs/MODEL.md section 6, from the
complete elliptic integrals K, E of modulus k, computed here by the arithmetic-geometric mean so
that the compiled kernels need no scipy).
"""

from __future__ import annotations

import math

from .jit import jit

__all__ = [
    "ellipke",
    "force_ratio",
    "torque_ratio",
    "friction_ratios",
    "surface_friction",
]

_FOUR_3PI = 4.0 / (3.0 * math.pi)
_FOUR_9PI = 4.0 / (9.0 * math.pi)


@jit
def ellipke(k: float) -> tuple[float, float]:
    """Complete elliptic integrals (K(k), E(k)) of modulus 0 <= k < 1, by the AGM."""
    a = 1.0
    b = math.sqrt(max(0.0, 1.0 - k * k))
    c2_sum = 0.5 * k * k  # 2^(n-1) c_n^2 summed, n = 0
    weight = 0.5
    for _ in range(40):
        c = 0.5 * (a - b)
        a, b = 0.5 * (a + b), math.sqrt(a * b)
        weight *= 2.0
        c2_sum += weight * c * c
        # a_(n+1) - b_(n+1) ~ c_n^2 / a: once c_n < 1e-8 a, a has converged to the last
        # bit and the remaining terms of the sum are below 1e-30 (a tighter test never
        # triggers: a and b can stay one ulp apart)
        if abs(c) < 1e-8 * a:
            break
    big_k = math.pi / (2.0 * a)
    return big_k, big_k * (1.0 - c2_sum)


@jit
def friction_ratios(u: float) -> tuple[float, float]:
    """(F / (mu N), M / (mu N R)) at the slide-to-spin ratio u = v / (|theta_dot| R) >= 0.

    u = inf means pure sliding (1, 0); u = 0 pure spinning (0, 2/3).
    """
    if u <= 0.0:
        return 0.0, 2.0 / 3.0
    if u == math.inf:
        return 1.0, 0.0
    if u < 1e-4:  # small-u series (the closed form divides by u), exact to ~1e-13
        return u, 2.0 / 3.0 - 0.5 * u * u
    if abs(u - 1.0) < 1e-9:
        return 8.0 / (3.0 * math.pi), 8.0 / (9.0 * math.pi)
    if u < 1.0:
        kk, ee = ellipke(u)
        u2 = u * u
        f = _FOUR_3PI / u * ((1.0 + u2) * ee - (1.0 - u2) * kk)
        m = _FOUR_9PI * ((4.0 - 2.0 * u2) * ee - (1.0 - u2) * kk)
        return f, m
    if u >= 10.0:
        # large-u series: the closed forms cancel catastrophically (relative error
        # ~1e-16 u^4 in M); the series is exact to < 1e-10 from u = 10 on
        x = 1.0 / (u * u)
        f = 1.0 - x * (0.125 + x * (1.0 / 64.0 + x * (5.0 / 1024.0)))
        m = 0.25 / u * (1.0 + x * (1.0 / 12.0 + x * (3.0 / 128.0 + x * (5.0 / 512.0))))
        return f, m
    k = 1.0 / u
    kk, ee = ellipke(k)
    u2 = u * u
    f = _FOUR_3PI * ((1.0 + u2) * ee - (u2 - 1.0) * kk)
    m = _FOUR_9PI * (2.0 * u * (2.0 - u2) * ee + (2.0 * u2 - 3.0) * (u2 - 1.0) * kk / u)
    return f, m


@jit
def force_ratio(u: float) -> float:
    """F / (mu N) at slide-to-spin ratio u."""
    return friction_ratios(u)[0]


@jit
def torque_ratio(u: float) -> float:
    """M / (mu N R) at slide-to-spin ratio u."""
    return friction_ratios(u)[1]


@jit
def surface_friction(
    vx: float, vy: float, w: float, radius: float, mu_n: float
) -> tuple[float, float, float]:
    """Kinetic surface friction (F_x, F_y in N; T in N m) on a disk moving at (vx, vy, w).

    `mu_n` = mu_S N (N). At rest (both speeds below REST_SPEED) returns zeros: the static
    regime is set-valued and handled by the caller.
    """
    speed = math.hypot(vx, vy)
    spin = abs(w) * radius
    if speed < 1e-12 and spin < 1e-12:
        return 0.0, 0.0, 0.0
    u = math.inf if spin == 0.0 else speed / spin
    f, m = friction_ratios(u)
    fx = 0.0
    fy = 0.0
    if speed > 0.0:
        fx = -mu_n * f * vx / speed
        fy = -mu_n * f * vy / speed
    torque = 0.0
    if w > 0.0:
        torque = -mu_n * radius * m
    elif w < 0.0:
        torque = mu_n * radius * m
    return fx, fy, torque
