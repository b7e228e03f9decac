"""Formatting helpers and the headline table's row type."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

from ...model.engine import Trial
from ..sgr import grid_starts
from ..sweep import (
    PointResult,
)
from .paper import paper_numbers
from .results import Profile
from .study import MM, _f, conventional_base

__all__ = [
    "HEADLINES",
    "PAPER_SGR_REF",
    "PAPER_SGR_NYLON",
    "Row",
]

#: The paper's headline results (key, result, paper's statement), from paper_numbers.json.
HEADLINES: tuple[tuple[str, str, str], ...] = tuple(
    (h.key, h.result, h.paper) for h in paper_numbers().headlines
)
PAPER_SGR_REF = paper_numbers().value("sgr_reference")
PAPER_SGR_NYLON = paper_numbers().value("sgr_nylon")


@dataclass(frozen=True)
class Row:
    """One line of the headline table."""

    key: str
    result: str
    paper: str
    ours: str
    inputs: str
    why: str


def _g(x: float | None, nd: int = 3) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "n/a"
    return f"{x:.{nd}g}"


def _p(x: float, nd: int = 3) -> str:
    return "n/a" if math.isnan(x) else f"{x:.{nd}f}"


def _cells(step_over_s: float, S: float) -> str:
    grid = grid_starts(conventional_base(), step_over_s * S)
    return f"Delta = {step_over_s * S * MM:.3g} mm = {step_over_s:g} S ({grid.n} starts)"


def _cell_sgr(step_over_s: float) -> float:
    return step_over_s**2 / (0.125 * math.pi)


def _ref_inputs() -> str:
    r = conventional_base()
    t = r.torque_limits[0]
    return (
        f"Table 2: S = {r.S * MM:.0f} mm, P = {r.P * MM:.0f} mm ({r.P / r.S:g} S), "
        f"L_r = {r.L_r:g} (L_L = {r.L_L * MM:.0f} mm, L_U = {r.L_U * MM:.0f} mm), "
        f"E_1 = E_2 = P_O = {r.E_1 * MM:.0f} mm ({r.E_1 / r.S:g} S), R = {r.R * MM:.0f} mm "
        f"({r.R / r.S:g} S), H = {r.H * MM:.1f} mm, rho = {r.rho:.0f} kg/m^3 "
        f"(m = {r.m:.4f} kg), mu_L = {r.mu_L:g}, mu_S = {r.mu_S:g}, "
        f"omega = {r.omega_A:g} rad/s, F_r = {r.F_r:g} (T = F_r m g S = {t:.3f} N m), "
        f"dt = {r.dt * 1e3:g} ms"
    )


def _list(vals: Sequence[float], unit: str = "") -> str:
    vs = list(vals)
    if len(vs) > 3:
        steps = {round(b - a, 9) for a, b in itertools.pairwise(vs)}
        if len(steps) == 1:
            return f"{vs[0]:g} to {vs[-1]:g}{unit} step {steps.pop():g} ({len(vs)} values)"
    return ", ".join(f"{v:g}" for v in vs) + unit


def _argmax(p: Profile) -> tuple[float, ...]:
    top = max(p.peak) if p.peak else 0.0
    if top <= 0.0:
        return ()
    return tuple(v for v, s in zip(p.values, p.peak, strict=True) if s == top)


def _lr_text(vals: Sequence[float]) -> str:
    return " and ".join(f"{v:g}" for v in vals) if vals else "none (SGR = 0 everywhere)"


def _sgr_at(p: Profile, v: float) -> float:
    if not p.values:
        return math.nan
    i = p.at(v)
    return p.peak[i] if abs(p.values[i] - v) < 1e-9 else math.nan


def _point_near(points: Sequence[PointResult], **values: float) -> PointResult | None:
    for r in points:
        if all(
            abs(_f(r.point.value(k)) - v) < 1e-9
            for k, v in values.items()
            if any(n == k for n, _ in r.point.values)
        ):
            return r
    return None


def _normal_angles(tr: Trial) -> list[tuple[str, float]]:
    out = []
    for b, name in enumerate(("A", "B", "C", "D", "palm")):
        if tr.final_contact & (1 << b):
            n = tr.contact_normal[-1, b]
            out.append((name, math.degrees(math.atan2(float(n[1]), float(n[0])))))
    return out


def _ratio_text(ours: float, paper: float) -> str:
    return f"{ours / paper:.2f} x the paper's" if paper > 0 else "n/a"
