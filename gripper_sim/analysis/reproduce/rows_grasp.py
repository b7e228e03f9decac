"""Headline rows 1-7: SGR at the reference, link ratio, offset, friction, speed."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np

from ...core import layout as L
from ..sgr import grid_starts
from ..sweep import (
    PointResult,
)
from .paper import paper_numbers
from .results import Analysis, Crescent, OmegaCurve, _mapping_str, critical_omega, monotone_steps
from .study import MM, conventional_base, t_max_for
from .text import (
    PAPER_SGR_NYLON,
    PAPER_SGR_REF,
    Row,
    _argmax,
    _cell_sgr,
    _cells,
    _g,
    _list,
    _lr_text,
    _p,
    _point_near,
    _ratio_text,
    _ref_inputs,
    _sgr_at,
)

PAPER = paper_numbers()

__all__ = []


def _row_sgr_ref(a: Analysis) -> Row:
    c = a.run.config
    si, sp = a.ref["impulse"], a.ref["paper"]
    n_env = si.counts["enveloping"]
    implied = PAPER_SGR_REF * 0.125 * math.pi / c.fine_over_S**2
    sets = a.enveloping_contacts["reference_impulse"]
    env = si.outcome == L.OUTCOME_ENVELOPING
    off = float(np.abs(si.final[env, 0]).max()) * MM if np.any(env) else math.nan
    p11 = a.fig11["impulse"]
    arg = _argmax(p11)
    peak = max(p11.peak) if p11.peak else math.nan
    coarse = _point_near(a.run.points("fig12_E"), E_over_S=0.02, L_r=0.75)
    parts = [
        f"Ours is {_ratio_text(si.sgr, PAPER_SGR_REF)}: {n_env} enveloping starts of "
        f"{si.grid.n} where {PAPER_SGR_REF:g} would be about {implied:.0f}.",
    ]
    if n_env:
        parts.append(
            f"The enveloping grasps end with contacts {_mapping_str(sets)} and on the "
            f"centreline (largest |x_final| {off:.1g} mm), as section 6.2.1 describes, so the "
            "classification agrees and the difference lies in which starts get there."
        )
    parts.append(
        f"The first-contact reading changes SGR by {sp.sgr - si.sgr:+.3f} only "
        "(docs/MODEL.md 5.2), so it is not the cause."
    )
    if arg and arg[0] > 0.75 + 1e-9:
        parts.append(
            f"Our SGR(L_r) peaks at L_r = {_lr_text(arg)} (SGR {peak:.3f}; row 2), so at "
            "L_r = 0.75 we are on the rising flank of a curve shifted to longer lower links. "
            "Section 6.2.1 ties the optimum to how far the disk rolls along the lower link "
            "before the second finger arrives, the same process that decides which starts "
            "succeed, so the shift and the higher level are plausibly one effect (not "
            "separated here)."
        )
    parts.append(
        "Unspecified in the paper and acting on exactly that: the link end and joint shapes "
        "(rounded capsules here, docs/MODEL.md sections 2 and 8), the jam rule and the "
        "two-contact equilibrium test (MODEL.md 5.3, 8), and the paper's termination and "
        "classification details (not printed); none can be isolated without changing the "
        "physics core, which this study does not do."
    )
    if coarse is not None:
        parts.append(
            f"Grid: the same hand at Delta = {c.coarse_over_S:g} S gives "
            f"{coarse.sgr:.3f} (one cell there is SGR {_cell_sgr(c.coarse_over_S):.4f})."
        )
    return Row(
        "sgr_ref",
        "",
        "",
        f"{si.sgr:.3f} (first_contact = impulse); {sp.sgr:.3f} (first_contact = paper)",
        f"{_ref_inputs()}; {_cells(c.fine_over_S, 0.4)}",
        " ".join(parts),
    )


def _row_lr_opt(a: Analysis) -> Row:
    c = a.run.config
    full = [o for o in a.lr_optima if o.full_range]
    mids = sorted(float(np.mean(o.argmax)) for o in full)
    near = sum(1 for m in mids if 0.7 - 1e-9 <= m <= 0.8 + 1e-9)
    p = a.fig11["impulse"]
    arg = _argmax(p)
    argp = _argmax(a.fig11.get("paper", p))
    ours = f"L_r = {_lr_text(arg)} (Fig. 11, {_cells(c.fine_over_S, 0.4)})"
    if mids:
        ours += (
            f"; over all {len(mids)} cases with a full L_r sweep: {mids[0]:g} to "
            f"{mids[-1]:g}, median {float(np.median(mids)):g}; {near} of {len(mids)} "
            "within 0.70-0.80"
        )
    s075, top = _sgr_at(p, 0.75), max(p.peak) if p.peak else math.nan
    parts = []
    if top > 0 and not math.isnan(s075):
        parts.append(
            f"SGR at L_r = 0.75 is {s075:.3f}, {1 - s075 / top:.0%} below our peak {top:.3f}."
        )
    if argp == arg:
        verdict = "the same optimum, so the first-contact model does not move it."
    elif set(argp) & set(arg):
        verdict = (
            f"L_r = {_lr_text(argp)}, overlapping ours: the first-contact model does "
            "not explain the shift."
        )
    else:
        verdict = f"L_r = {_lr_text(argp)}: the first-contact model moves the optimum."
    parts.append(
        "The paper's reading of the first contact (the disk rolls up the link at omega "
        f"(R + 2E) instead of omega (R + 2E/3)) gives {verdict}"
    )
    lo, hi = _sgr_at(p, 0.5), _sgr_at(p, 1.0)
    parts.append(
        f"Section 6.2.1's mechanism shows (optimum above 0.5; SGR {_p(lo)} at L_r = 0.5 and "
        f"{_p(hi)} at 1.0), but the balance between rolling onto the upper link too early and "
        "too little upper link lies at a longer lower link here. Unspecified choices that set "
        "that balance: the tip shape where the disk passes from link A to link C (rounded "
        "here), the upper-link travel limits (MODEL.md 2) and the jam rule (MODEL.md 3, 8)."
    )
    restricted = [o for o in a.lr_optima if not o.full_range]
    if restricted:
        rm = sorted({v for o in restricted for v in o.argmax})
        parts.append(
            f"Fig. 14's sweeps (L_r in {', '.join(f'{v:g}' for v in c.omega_L_r)} "
            f"only) peak at {', '.join(f'{v:g}' for v in rm)}."
        )
    if full:
        parts.append("Every case: see the L_r table under Fig. 11.")
    inputs = (
        f"Fig. 11: reference, L_r {_list(c.L_r)}; Fig. 12: each E; Fig. 13: each mu_S; "
        f"Sec. 6.3.1: R = {_list(c.R_check_over_Rcrit)} R_crit; Sec. 6.3.2: P = "
        f"{_list(c.P_over_S)} S at R = 0.1 S, L_r {_list(c.P_check_L_r)}; families at "
        f"Delta = {c.coarse_over_S:g} S"
    )
    return Row("lr_opt", "", "", ours, inputs, " ".join(parts))


def _row_lr_slow(a: Analysis) -> Row:
    c = a.run.config
    p = a.fig11["impulse"]
    slow = a.fig11_slowest["impulse"]
    slow_p = a.fig11_slowest.get("paper", math.nan)
    timed = [(v, t) for v, t in zip(p.values, p.time, strict=True) if not math.isnan(t)]
    if not timed:
        return Row(
            "lr_slow",
            "",
            "",
            "no successful grasp at any L_r",
            f"reference, L_r {_list(c.L_r)}; {_cells(c.fine_over_S, 0.4)}",
            "Without a successful grasp there is no grasp time to compare.",
        )
    tmax = max(t for _, t in timed)
    tmin = min(t for _, t in timed)
    close = [v for v, t in timed if t >= 0.98 * tmax]
    arg = _argmax(p)
    paper_slow, paper_opt = PAPER.value("L_r_slowest"), PAPER.value("L_r_optimum")
    shift_t = slow - paper_slow
    shift_s = (float(np.mean(arg)) - paper_opt) if arg else math.nan
    ours = (
        f"L_r = {slow:g} ({tmax:.3f} s, first_contact = impulse); L_r = {_g(slow_p)} "
        "with first_contact = paper"
    )
    why = (
        f"Mean successful grasp times range {tmin:.2f}-{tmax:.2f} s over L_r; within 2 % of "
        f"the slowest for L_r {min(close):g} to {max(close):g}, so the maximum is shallow. "
        "Our slowest "
        f"L_r lies {shift_t:+.2f} from the paper's {paper_slow:g} and our SGR optimum "
        f"{_p(shift_s, 2)} from {paper_opt:g}"
    )
    if not math.isnan(shift_s) and shift_s * shift_t > 0:
        why += ": both move the same way, consistent with one shifted curve (row 2)."
    else:
        why += "."
    return Row(
        "lr_slow", "", "", ours, f"reference, L_r {_list(c.L_r)}; {_cells(c.fine_over_S, 0.4)}", why
    )


def _interfering_at_peak(
    points: Sequence[PointResult], name: str, v: float, arg: Sequence[float]
) -> int | None:
    lr = arg[0] if arg else 0.75
    r = _point_near(points, **{name: v, "L_r": lr})
    return None if r is None else r.counts.get("interfering")


def _row_E(a: Analysis) -> Row:
    c = a.run.config
    p = a.fig12
    t = a.fig12_trend
    pts = a.run.points("fig12_E")
    ours = (
        f"peak SGR {_p(p.peak[0])} at E = {p.values[0]:g} S to {_p(p.peak[-1])} at "
        f"E = {p.values[-1]:g} S; along E: {t.verdict} ({t.text()})"
    )
    i0 = _interfering_at_peak(pts, "E_over_S", p.values[0], p.argmax[0])
    i1 = _interfering_at_peak(pts, "E_over_S", p.values[-1], p.argmax[-1])
    tp = a.fig12_trend_positive
    ours += f"; over E > 0 only: {tp.verdict} ({tp.text()})"
    steps = monotone_steps(p.peak)
    parts = []
    if t.verdict == "falls":
        parts.append("Agrees with the paper's trend.")
    elif tp.verdict == "falls":
        parts.append(f"Agrees for E > 0; over the whole range {t.verdict} because of E = 0.")
    else:
        parts.append(f"Differs from the paper's trend ({t.verdict} here).")
    ref = conventional_base()
    if p.values[0] == 0.0 and len(p.peak) > 1 and p.peak[0] < max(p.peak[1:]):
        parts.append(
            f"At E = 0 the reference disk is exactly critical: R_char = 0.5 P = "
            f"{0.5 * ref.P * MM:.0f} mm = R_crit = (P - 2E)/2 (Eq. 24), so the lower links stop "
            "parallel at 90 deg and the four-link grasps leave the disk free to slide towards "
            f"the palm (no form closure): peak SGR {p.peak[0]:.3f} against "
            f"{p.peak[1]:.3f} at E = {p.values[1]:g} S. The paper's Fig. 12 starts at E = 0 "
            "with its highest SGR, so its model must treat this limit differently (its link "
            "shapes at E = 0 are not given)."
        )
    parts.append(
        f"Peak SGR falls in {steps[1]} and rises in {steps[0]} of the "
        f"{sum(steps)} steps between neighbouring E."
    )
    if i0 is not None and i1 is not None:
        parts.append(
            f"The interfering starts at the peak grow from {i0} to {i1} of "
            f"{grid_starts(conventional_base(), c.coarse_over_S * 0.4).n} "
            "(section 6.2.2's second reason); the first (a larger E rolls the disk "
            "up the link faster) is in both first-contact readings."
        )
    peaks = sorted({x for arg in p.argmax for x in arg})
    parts.append(
        f"Peak L_r over E: {', '.join(f'{v:g}' for v in peaks) or 'n/a'} (row 2). "
        "The paper gives no values for Fig. 12 in the text, only the trend; ours are at "
        f"Delta = {c.coarse_over_S:g} S, where one cell is SGR "
        f"{_cell_sgr(c.coarse_over_S):.4f}."
    )
    return Row(
        "E",
        "",
        "",
        ours,
        f"reference with E_1 = E_2 = P_O = E, E {_list(c.E_over_S)} S, each with L_r "
        f"{_list(c.L_r)}; {_cells(c.coarse_over_S, 0.4)}",
        " ".join(parts),
    )


def _row_mu(a: Analysis) -> Row:
    c = a.run.config
    p = a.fig13
    t, tt = a.fig13_trend, a.fig13_time_trend
    high = [v for v in p.values if a.fig13_F_r.get(v, 0.4) > 0.4 + 1e-12]
    ts = monotone_steps(p.time)
    t0, t1 = p.time[0], p.time[-1]
    change = (t1 - t0) / t0 if t0 > 0 else math.nan
    ours = (
        f"peak SGR {_p(p.peak[0])} at mu_S = {p.values[0]:g} to {_p(p.peak[-1])} at "
        f"{p.values[-1]:g}: SGR {t.phrase} ({t.text()}); mean grasp time at the peak "
        f"{_p(t0, 2)} s to {_p(t1, 2)} s ({change:+.1%}; falls in {ts[1]}, rises in "
        f"{ts[0]} of {sum(ts)} steps); at the same L_r over all L_r: time {tt.phrase} "
        f"({tt.text()})"
    )
    steps = monotone_steps(p.peak)
    time_word = (
        ("agrees" if change < 0 else "differs")
        + " for the time at the peak ("
        + (
            "a slight fall from first to last, not step by step"
            if change < 0 and ts[0] > 0
            else "it falls"
            if change < 0
            else "it does not fall"
        )
        + ")"
    )
    parts = [("Agrees" if t.verdict == "rises" else "Differs") + f" for SGR and {time_word}."]
    if tt.verdict != "falls":
        parts.append(
            f"Compared at the same L_r instead of at each mu_S's peak, the mean time "
            f"{tt.phrase} with mu_S (which starts succeed changes with mu_S, and the "
            "mean over them with it)"
            + (
                ", so the paper's 'slightly reducing' holds only at the peak here."
                if change < 0
                else "."
            )
        )
    parts.append(
        f"Peak SGR rises in {steps[0]} and falls in {steps[1]} of {sum(steps)} steps "
        f"between neighbouring mu_S; F_r = {c.high_mu_F_r:g} at mu_S = "
        f"{', '.join(f'{v:g}' for v in high) or 'none'} (above {c.high_mu_above:g}), "
        "as the paper does."
    )
    peaks = sorted({x for arg in p.argmax for x in arg})
    parts.append(
        f"Peak L_r over mu_S: {', '.join(f'{v:g}' for v in peaks) or 'n/a'}. The "
        "paper gives only the trends in the text, no values."
    )
    return Row(
        "mu_S",
        "",
        "",
        ours,
        f"reference with mu_S {_list(c.mu_S)} (F_r = {c.high_mu_F_r:g} above "
        f"{c.high_mu_above:g}), each with L_r {_list(c.L_r)}; "
        f"{_cells(c.coarse_over_S, 0.4)}",
        " ".join(parts),
    )


def _crit_text(cv: OmegaCurve) -> str:
    if cv.crit is None:
        return f"mu_S {cv.mu_S:g}: below the lowest omega tried"
    cross = "" if cv.crossing is None else f", crossing {cv.crossing:.2f}"
    last = " (the highest tried: no fall-off seen)" if cv.crossing is None else ""
    return f"mu_S {cv.mu_S:g}: {cv.crit:g} rad/s{cross}{last}"


def _row_omega(a: Analysis) -> Row:
    c = a.run.config
    curves = a.fig14
    ref = next((cv for cv in curves if abs(cv.mu_S - 0.31) < 1e-9), curves[0])
    crits = [cv.crit for cv in curves]
    known = [x for x in crits if x is not None]
    rises = len(known) == len(crits) and all(y >= x for x, y in itertools.pairwise(known))
    ours = "; ".join(_crit_text(cv) for cv in curves)
    ours += "; rises with mu_S: " + ("yes (never falls)" if rises else "no")
    alt = [critical_omega(cv.profile.values, cv.profile.peak, 0.05)[0] for cv in curves]
    lo = ref.profile.peak[0] if ref.profile.peak else math.nan
    parts = [
        f"The paper does not state how it reads 'sustains maximum SGR'; here: SGR at omega and "
        f"every lower omega within {c.omega_tolerance:.0%} of the maximum over omega (one cell "
        f"is {_cell_sgr(c.fine_over_S) / ref.top:.1%} of it at mu_S = {ref.mu_S:g}). With 5 % "
        "instead: "
        + ", ".join(f"{cv.mu_S:g}: {_g(w)}" for cv, w in zip(curves, alt, strict=True))
        + " rad/s.",
        f"At mu_S = {ref.mu_S:g}, SGR is {_p(lo)} at omega = {ref.profile.values[0]:g} and "
        f"{_p(ref.top)} at its maximum; the paper's Fig. 14 is flat below the critical speed "
        "(no dynamics while the disk rolls without slip, section 6.2.4)"
        + (", ours is too within the tolerance." if ref.crit is not None else "."),
        "The SGR is the peak over the L_r listed in the inputs (the paper sweeps 0.05-1.00); "
        "the time cap scales with 1/omega so that slow closings are not cut short.",
    ]
    return Row(
        "omega",
        "",
        "",
        ours,
        f"reference with omega {_list(c.omega)} rad/s, mu_S "
        f"{_list(c.omega_mu_S)}, peak over L_r {_list(c.omega_L_r)}; t_max = "
        f"{c.t_max_unit:g} s x max(1, 1/omega); {_cells(c.fine_over_S, 0.4)}",
        " ".join(parts),
    )


def _shape_text(cr: Crescent) -> str:
    if cr.columns == 0:
        return "no successful start"
    words = {
        "crescent": "crescent-shaped",
        "dome": "a dome cut off flat at the bottom",
        "other": "neither crescent nor dome",
    }[cr.shape]
    return (
        f"{words}: the upper edge falls from y_i = {cr.top_centre * MM:.1f} mm next to "
        f"the centreline to {cr.top_outer * MM:.1f} mm at |x_i| = {cr.x_max * MM:.1f} mm "
        f"(slope {_p(cr.top_slope, 2)}); the lower edge has slope {_p(cr.bottom_slope, 2)} "
        f"and is the lowest start free of the hand in {cr.clipped} of {cr.columns} columns"
    )


def _row_nylon(a: Analysis) -> Row:
    c = a.run.config
    cr = a.nylon_crescent
    s = a.nylon.sgr
    si = a.ref["impulse"].sgr
    ours = f"SGR = {s:.3f}; region: {_shape_text(cr)}"
    why = (
        f"Ours is {_ratio_text(s, PAPER_SGR_NYLON)}, against {_ratio_text(si, PAPER_SGR_REF)}"
        f" at the reference (row 1): the same systematic offset. Nylon changes SGR by "
        f"{s - si:+.3f} from the reference here, by +0.007 in the paper."
    )
    if cr.top_slope < 0:
        why += (
            " The upper edge falls away from the centreline as section 6.2.5 explains "
            "(starts off the centreline must start lower to arrive in the right y-range "
            "after rolling up the link)."
        )
    if cr.shape == "dome":
        why += (
            " The lower edge here is the band of starts that overlap the open hand "
            "(y_i < R + E), so ours is cut off flat; whether the paper's region reaches lower "
            "at the sides (its crescent) because of other link or palm shapes cannot be "
            "told from the text."
        )
    return Row(
        "nylon",
        "",
        "",
        ours,
        f"reference with mu_S = {c.nylon_mu_S:g}, omega = {c.nylon_omega:g} rad/s, "
        f"L_r = 0.75, t_max = {t_max_for(c.nylon_omega, c.t_max_unit):g} s; "
        f"{_cells(c.fine_over_S, 0.4)}",
        why,
    )
