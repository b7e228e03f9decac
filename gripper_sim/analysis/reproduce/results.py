"""The study's analysis: profiles, trends and every number the document reports."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ...core import layout as L
from ..optimize import neighbour_steps, sign_test, step_counts
from ..sgr import SGRResult, q_grasp
from ..sweep import (
    PointResult,
    model_hash,
)
from .study import _f, conventional_base

__all__ = [
    "Profile",
    "profile",
    "adjacent_pairs",
    "Trend",
    "trend",
    "monotone_steps",
    "critical_omega",
    "Crescent",
    "crescent",
    "RadiusRange",
    "radius_range",
    "OmegaCurve",
    "LrOptimum",
    "Analysis",
    "analyse",
    "summary_json",
]

if TYPE_CHECKING:
    from .runner import StudyRun


# --------------------------------------------------------------------------- analysis
@dataclass(frozen=True)
class Profile:
    """For each value of one quantity: the peak SGR over L_r, where, and its grasp time."""

    name: str
    values: tuple[float, ...]
    peak: tuple[float, ...]
    argmax: tuple[tuple[float, ...], ...]  # every L_r that reaches the peak
    time: tuple[float, ...]  # s, mean successful grasp time at the peak (NaN: none)

    def at(self, v: float) -> int:
        return min(range(len(self.values)), key=lambda i: abs(self.values[i] - v))


def profile(points: Sequence[PointResult], name: str, over: str = "L_r") -> Profile:
    """Peak of SGR over `over` at each value of `name` (other axes must be fixed)."""
    groups: dict[float, list[PointResult]] = {}
    for r in points:
        groups.setdefault(_f(r.point.value(name)), []).append(r)
    vals, peak, arg, tt = [], [], [], []
    for v in sorted(groups):
        rows = groups[v]
        top = max(r.sgr for r in rows)
        has = any(n == over for n, _ in rows[0].point.values)
        tied = sorted(_f(r.point.value(over)) for r in rows if r.sgr == top) if has else []
        best = min((r for r in rows if r.sgr == top), key=lambda r: r.point.index)
        vals.append(v)
        peak.append(top)
        arg.append(tuple(tied) if top > 0.0 else ())
        tt.append(best.mean_grasp_time)
    return Profile(name, tuple(vals), tuple(peak), tuple(arg), tuple(tt))


def adjacent_pairs(
    points: Sequence[PointResult], axis: str, metric: Callable[[PointResult], float]
) -> tuple[int, int, int]:
    """(up, down, equal) of `metric` between neighbours along `axis`, other axes fixed."""
    return neighbour_steps(
        points,
        lambda r: _f(r.point.value(axis)),
        lambda r: tuple((n, v) for n, v in r.point.values if n != axis),
        metric,
    )


@dataclass(frozen=True)
class Trend:
    """A sign test of a metric along an axis: counts, p-value and the verdict."""

    up: int
    down: int
    equal: int
    p: float
    alpha: float = 0.05

    @property
    def verdict(self) -> str:
        if self.p >= self.alpha:
            return "no significant trend"
        return "rises" if self.up > self.down else "falls"

    @property
    def phrase(self) -> str:
        """'rises', 'falls' or 'shows no significant trend'."""
        v = self.verdict
        return "shows no significant trend" if v == "no significant trend" else v

    def text(self) -> str:
        return (
            f"{self.up} up, {self.down} down, {self.equal} equal between neighbours; "
            f"sign test p = {self.p:.2g}"
        )


def trend(
    points: Sequence[PointResult], axis: str, metric: Callable[[PointResult], float]
) -> Trend:
    """Sign test of `metric` between neighbouring points along `axis`."""
    u, d, e = adjacent_pairs(points, axis, metric)
    return Trend(u, d, e, sign_test(u, d))


def monotone_steps(values: Sequence[float]) -> tuple[int, int, int]:
    """(rises, falls, equal) between consecutive entries (NaN skipped)."""
    return step_counts(itertools.pairwise(values))


def critical_omega(
    omegas: Sequence[float], sgr: Sequence[float], tolerance: float
) -> tuple[float | None, float | None, float]:
    """(omega_crit, interpolated crossing, max SGR): omega_crit is the highest omega of the
    list such that SGR stays >= (1 - tolerance) max SGR at it and every lower omega; the
    crossing interpolates linearly to the next omega (None if none falls below)."""
    order = sorted(range(len(omegas)), key=lambda i: omegas[i])
    w = [float(omegas[i]) for i in order]
    s = [float(sgr[i]) for i in order]
    top = max(s) if s else 0.0
    if top <= 0.0:
        return None, None, 0.0
    thr = (1.0 - tolerance) * top
    last = None
    for k in range(len(w)):
        if s[k] < thr:
            break
        last = k
    if last is None:
        return None, None, top
    cross = None
    if last + 1 < len(w):
        a, b = s[last], s[last + 1]
        frac = (a - thr) / (a - b) if a != b else 0.0
        cross = w[last] + frac * (w[last + 1] - w[last])
    return w[last], cross, top


@dataclass(frozen=True)
class Crescent:
    """The shape of a successful region: its edges in y against |x| (Fig. 15)."""

    n: int
    columns: int  # grid columns |x_i| with a successful start
    top_slope: float  # d y_top / d |x_i|: the upper edge (highest successful y per column)
    bottom_slope: float  # the same for the lower edge
    top_centre: float  # m, upper edge in the column nearest the centreline
    top_outer: float  # m, upper edge in the outermost column
    clipped: int  # columns whose lower edge is the lowest start free of the hand
    x_max: float  # m, largest |x_i| of a successful start

    @property
    def shape(self) -> str:
        """'crescent', 'dome' (the lower edge is the interference band) or 'other'."""
        if self.columns < 3 or math.isnan(self.top_slope):
            return "other"
        if self.top_slope >= 0.0:
            return "other"
        if 2 * self.clipped >= self.columns:
            return "dome"
        return "crescent" if self.bottom_slope < 0.0 else "other"


def crescent(res: SGRResult) -> Crescent:
    """The upper and lower edges of the successful region against |x| (Fig. 15)."""
    ok = res.outcome == L.OUTCOME_ENVELOPING
    free = res.outcome != L.OUTCOME_INTERFERING
    ax = np.round(np.abs(res.grid.x) / res.grid.step * 2.0).astype(np.int64)
    cols = sorted(set(ax[ok].tolist()))
    if not cols:
        return Crescent(0, 0, math.nan, math.nan, math.nan, math.nan, 0, math.nan)
    xs, tops, bots, clipped = [], [], [], 0
    for c in cols:
        sel = ok & (ax == c)
        y = res.grid.y[sel]
        lowest_free = float(res.grid.y[free & (ax == c)].min())
        xs.append(c * res.grid.step / 2.0)
        tops.append(float(y.max()))
        bots.append(float(y.min()))
        clipped += int(bots[-1] <= lowest_free + 1e-12)
    if len(cols) >= 2:
        top_slope = float(np.polyfit(xs, tops, 1)[0])
        bottom_slope = float(np.polyfit(xs, bots, 1)[0])
    else:
        top_slope = bottom_slope = math.nan
    return Crescent(
        int(np.count_nonzero(ok)),
        len(cols),
        top_slope,
        bottom_slope,
        tops[0],
        tops[-1],
        clipped,
        xs[-1],
    )


@dataclass(frozen=True)
class RadiusRange:
    """Radii of a sweep with SGR > 0, Q_grasp (Eq. 22) and the brackets of the ends."""

    r_over_s: tuple[float, ...]
    sgr: tuple[float, ...]
    q: float
    r_min: float  # / S, smallest radius tried with SGR > 0 (0 if none)
    r_max: float
    below_min: float | None  # / S, largest radius tried below r_min (SGR = 0), if any
    above_max: float | None  # / S, smallest radius tried above r_max
    gaps: tuple[float, ...]  # radii inside [r_min, r_max] with SGR = 0

    @property
    def any(self) -> bool:
        return self.r_max > 0.0


def radius_range(r_over_s: Sequence[float], sgr: Sequence[float]) -> RadiusRange:
    """Q_grasp and the SGR > 0 range of a radius sweep (sorted by radius)."""
    order = sorted(range(len(r_over_s)), key=lambda i: r_over_s[i])
    r = [float(r_over_s[i]) for i in order]
    s = [float(sgr[i]) for i in order]
    q, lo, hi = q_grasp(r, s)
    below = max((x for x in r if x < lo), default=None) if hi > 0 else None
    above = min((x for x in r if x > hi), default=None) if hi > 0 else None
    gaps = tuple(x for x, v in zip(r, s, strict=True) if lo < x < hi and v <= 0.0)
    return RadiusRange(tuple(r), tuple(s), q, lo, hi, below, above, gaps)


@dataclass(frozen=True)
class OmegaCurve:
    """Fig. 14 for one mu_S: the peak SGR over L_r at each omega and omega_crit."""

    mu_S: float
    profile: Profile
    crit: float | None
    crossing: float | None
    top: float


@dataclass(frozen=True)
class LrOptimum:
    """Where SGR peaks along L_r in one case of a family."""

    family: str
    case: str
    argmax: tuple[float, ...]
    peak: float
    full_range: bool  # L_r swept over the figure's whole list


@dataclass
class Analysis:
    """Every number the document reports, computed from a StudyRun."""

    run: StudyRun
    ref: dict[str, SGRResult]
    fig11: dict[str, Profile]  # first_contact -> SGR(L_r); `values` are L_r
    fig11_slowest: dict[str, float]
    fig12: Profile
    fig12_trend: Trend
    fig12_trend_positive: Trend  # E > 0 only
    fig13: Profile
    fig13_F_r: dict[float, float]
    fig13_trend: Trend
    fig13_time_trend: Trend
    fig14: tuple[OmegaCurve, ...]
    nylon: SGRResult
    nylon_crescent: Crescent
    r_crit_over_s: float
    fig16: RadiusRange
    fig16_zero_below_crit: bool
    fig16_positive_below_crit: tuple[float, ...]  # R / S at or below R_crit with SGR > 0
    fig18: dict[float, RadiusRange]  # P/S -> range
    fig18_trend: Trend  # SGR along P at fixed R
    new_design: RadiusRange
    lr_optima: tuple[LrOptimum, ...]
    compare: dict[str, SGRResult]
    enveloping_contacts: dict[str, dict[str, int]]  # map -> contact set -> count


def _profile_1d(points: Sequence[PointResult], name: str) -> Profile:
    rows = sorted(points, key=lambda r: _f(r.point.value(name)))
    return Profile(
        name,
        tuple(_f(r.point.value(name)) for r in rows),
        tuple(r.sgr for r in rows),
        tuple(() for _ in rows),
        tuple(r.mean_grasp_time for r in rows),
    )


def _contact_sets(res: SGRResult) -> dict[str, int]:
    from ...model.engine import contact_bodies

    out: dict[str, int] = {}
    for m in res.contact[res.outcome == L.OUTCOME_ENVELOPING]:
        k = "+".join(contact_bodies(int(m)))
        out[k] = out.get(k, 0) + 1
    return dict(sorted(out.items(), key=lambda kv: -kv[1]))


def _lr_cases(
    fam: str, points: Sequence[PointResult], by: str, full: bool, fmt: Callable[[float], str]
) -> list[LrOptimum]:
    out = []
    groups: dict[tuple[Any, ...], list[PointResult]] = {}
    for r in points:
        groups.setdefault(tuple((n, v) for n, v in r.point.values if n != "L_r"), []).append(r)
    for key, rows in groups.items():
        top = max(r.sgr for r in rows)
        if top <= 0.0:
            continue
        tied = tuple(sorted(_f(r.point.value("L_r")) for r in rows if r.sgr == top))
        label = ", ".join(
            fmt(_f(v)) if n == by else f"{n} = {v:g}" for n, v in key if isinstance(v, float)
        )
        out.append(LrOptimum(fam, label, tied, top, full))
    return out


def analyse(run: StudyRun) -> Analysis:
    """The numbers of every headline result and figure, from the stored points."""
    c = run.config
    fig11 = {
        k: _profile_1d(run.sweeps["fig11_L_r"][k].results, "L_r") for k in run.sweeps["fig11_L_r"]
    }
    slowest = {}
    for k, p in fig11.items():
        timed = [(t, v) for v, t in zip(p.values, p.time, strict=True) if not math.isnan(t)]
        slowest[k] = max(timed)[1] if timed else math.nan
    p12 = run.points("fig12_E")
    p13 = run.points("fig13_mu_S")
    f_r = {_f(r.point.value("mu_S")): float(r.point.inputs.F_r or math.nan) for r in p13}
    curves = []
    p14 = run.points("fig14_omega")
    for mu in c.omega_mu_S:
        rows = [r for r in p14 if abs(_f(r.point.value("mu_S")) - mu) < 1e-12]
        prof = profile(rows, "omega")
        crit, cross, top = critical_omega(prof.values, prof.peak, c.omega_tolerance)
        curves.append(OmegaCurve(mu, prof, crit, cross, top))
    ref = conventional_base()
    r_crit = 0.5 * (ref.P - ref.E_1 - ref.E_2) / ref.S
    p16 = run.sweeps["fig16_R"]["L_r_0.75"].results
    r16 = [_f(r.point.value("R_over_Rcrit")) * r_crit for r in p16]
    fig16 = radius_range(r16, [r.sgr for r in p16])
    below = [(x, r.sgr) for x, r in zip(r16, p16, strict=True) if x <= r_crit * (1 + 1e-9)]
    p18 = run.points("fig18_P_R")
    fig18: dict[float, RadiusRange] = {}
    for P in sorted({_f(r.point.value("P_over_S")) for r in p18}):
        rows = [r for r in p18 if _f(r.point.value("P_over_S")) == P]
        fig18[P] = radius_range(
            [_f(r.point.value("R_over_S")) for r in rows], [r.sgr for r in rows]
        )
    pn = run.sweeps["fig20_new_R"]["P_2E"].results
    new = radius_range([_f(r.point.value("R_over_S")) for r in pn], [r.sgr for r in pn])
    lr: list[LrOptimum] = []
    for k, prof in fig11.items():
        top = max(prof.peak)
        if top > 0:
            tied = tuple(v for v, s in zip(prof.values, prof.peak, strict=True) if s == top)
            lr.append(LrOptimum("Fig. 11", f"reference, first_contact = {k}", tied, top, True))
    lr += _lr_cases("Fig. 12", p12, "E_over_S", True, lambda v: f"E = {v:g} S")
    lr += _lr_cases("Fig. 13", p13, "mu_S", True, lambda v: f"mu_S = {v:g}")
    lr += _lr_cases("Fig. 14", p14, "omega", False, lambda v: f"omega = {v:g} rad/s")
    lr += _lr_cases(
        "Sec. 6.3.1", run.points("fig16_R_L_r"), "R_over_Rcrit", True, lambda v: f"R = {v:g} R_crit"
    )
    lr += _lr_cases(
        "Sec. 6.3.2", run.points("fig18_P_L_r"), "P_over_S", True, lambda v: f"P = {v:g} S"
    )
    compare = {k: v for k, v in run.maps.items() if k.startswith(("conventional_R", "new_R"))}
    return Analysis(
        run=run,
        ref={"impulse": run.maps["reference_impulse"], "paper": run.maps["reference_paper"]},
        fig11=fig11,
        fig11_slowest=slowest,
        fig12=profile(p12, "E_over_S"),
        fig12_trend=trend(p12, "E_over_S", lambda r: r.sgr),
        fig12_trend_positive=trend(
            [r for r in p12 if _f(r.point.value("E_over_S")) > 0.0], "E_over_S", lambda r: r.sgr
        ),
        fig13=profile(p13, "mu_S"),
        fig13_F_r=f_r,
        fig13_trend=trend(p13, "mu_S", lambda r: r.sgr),
        fig13_time_trend=trend(p13, "mu_S", lambda r: r.mean_grasp_time),
        fig14=tuple(curves),
        nylon=run.maps["nylon"],
        nylon_crescent=crescent(run.maps["nylon"]),
        r_crit_over_s=r_crit,
        fig16=fig16,
        fig16_zero_below_crit=all(s <= 0.0 for _, s in below),
        fig16_positive_below_crit=tuple(x for x, s in below if s > 0.0),
        fig18=fig18,
        fig18_trend=trend(p18, "P_over_S", lambda r: r.sgr),
        new_design=new,
        lr_optima=tuple(lr),
        compare=compare,
        enveloping_contacts={k: _contact_sets(v) for k, v in run.maps.items()},
    )


def summary_json(analysis: Analysis) -> dict[str, Any]:
    """The key numbers as JSON (written next to the stores as reproduce.json)."""
    a = analysis

    def rr(x: RadiusRange) -> dict[str, Any]:
        return {"q_grasp": x.q, "r_min_over_S": x.r_min, "r_max_over_S": x.r_max}

    return {
        "mode": a.run.config.mode,
        "model": model_hash(),
        "sgr_reference": {k: v.sgr for k, v in a.ref.items()},
        "fig11_argmax_L_r": {
            k: [v for v, s in zip(p.values, p.peak, strict=True) if s == max(p.peak)]
            for k, p in a.fig11.items()
        },
        "fig11_slowest_L_r": a.fig11_slowest,
        "fig12_peak": dict(zip(a.fig12.values, a.fig12.peak, strict=True)),
        "fig13_peak": dict(zip(a.fig13.values, a.fig13.peak, strict=True)),
        "fig14_critical_omega": {str(cv.mu_S): cv.crit for cv in a.fig14},
        "nylon_sgr": a.nylon.sgr,
        "fig16": rr(a.fig16),
        "fig18": {str(k): rr(v) for k, v in a.fig18.items()},
        "new_design": rr(a.new_design),
        "compare": {k: v.sgr for k, v in a.compare.items()},
        "wall_time": a.run.wall_time,
    }


def _mapping_str(m: Mapping[str, int]) -> str:
    return ", ".join(f"{k or 'none'} {v}" for k, v in m.items()) or "none"


def _q_from_crit(rr: RadiusRange, r_crit: float) -> float:
    """Q_grasp counted from R_crit as the paper does: pi (R_max - max(R_min, R_crit)) / S."""
    return math.pi * max(0.0, rr.r_max - max(rr.r_min, r_crit)) if rr.any else 0.0


def _r_crit_of(p_over_s: float) -> float:
    ref = conventional_base()
    return max(0.0, 0.5 * (p_over_s - (ref.E_1 + ref.E_2) / ref.S))
