"""Headline rows 8-13: critical radius, radius range, Q_grasp, palm, new design."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable

import numpy as np

from ...core import layout as L
from ...model.engine import Trial
from ..sgr import SGRResult
from .paper import paper_numbers
from .results import Analysis, _q_from_crit, _r_crit_of, monotone_steps
from .rows_grasp import (
    _row_E,
    _row_lr_opt,
    _row_lr_slow,
    _row_mu,
    _row_nylon,
    _row_omega,
    _row_sgr_ref,
)
from .study import MM, _f, new_design_base
from .text import HEADLINES, Row, _cells, _g, _list, _normal_angles

PAPER = paper_numbers()

__all__ = [
    "headline_rows",
]


def _off_centre(res: SGRResult, tol: float = 1e-3) -> tuple[int, int, float]:
    """(enveloping grasps ending more than `tol` m off the centreline, all enveloping,
    largest |x_final| in m)."""
    env = res.outcome == L.OUTCOME_ENVELOPING
    if not np.any(env):
        return 0, 0, 0.0
    x = np.abs(res.final[env, 0])
    return int(np.count_nonzero(x > tol)), int(np.count_nonzero(env)), float(x.max())


def _largest_gap(tr: Trial) -> float:
    """Largest angle (deg) between angularly adjacent final contact normals."""
    ang = sorted(a for _, a in _normal_angles(tr))
    if len(ang) < 2:
        return 360.0
    gaps = [b - a for a, b in itertools.pairwise(ang)] + [360.0 - ang[-1] + ang[0]]
    return max(gaps)


def _grasp_text(tr: Trial) -> str:
    """The final state of one trial in words and numbers."""
    al = np.degrees(tr.alpha[-1])
    normals = ", ".join(f"{n} {ang:.0f}" for n, ang in _normal_angles(tr))
    return (
        f"start ({tr.inputs.x_i * MM:.1f}, {tr.inputs.y_i * MM:.1f}) mm, final centre "
        f"({tr.x[-1] * MM:.1f}, {tr.y[-1] * MM:.1f}) mm, alpha_A..D = {al[0]:.0f}, "
        f"{al[1]:.0f}, {al[2]:.0f}, {al[3]:.0f} deg, {tr.outcome.replace('_', '-')} with "
        f"contacts {'+'.join(tr.contacts) or 'none'}, contact normals at {normals or '-'} "
        f"deg (largest gap between adjacent normals {_largest_gap(tr):.0f} deg)"
    )


def _below_crit_text(a: Analysis) -> str:
    """What the enveloping grasps below R_crit look like (typical trials, off-centre counts)."""
    parts = []
    keys = [k for k in ("conventional_smallest", *sorted(a.run.trials)) if k in a.run.trials]
    seen: set[str] = set()
    for k in keys:
        res = a.run.maps[k]
        r = res.inputs.R / res.inputs.S
        if (
            not k.startswith("conventional")
            or k in seen
            or r >= a.r_crit_over_s - 1e-12
            or a.run.trials[k].outcome != "enveloping"
        ):
            continue
        seen.add(k)
        off, n, xm = _off_centre(res)
        parts.append(
            f"R = {r:g} S: {n} enveloping starts, {off} of them end more than 1 mm "
            f"off the centreline (up to {xm * MM:.0f} mm); typical: "
            f"{_grasp_text(a.run.trials[k])}."
        )
        if len(seen) == 2:
            break
    return " ".join(parts)


def _row_r_crit(a: Analysis) -> Row:
    c = a.run.config
    rc = a.r_crit_over_s
    pos = a.fig16_positive_below_crit
    rr = a.fig16
    below = [(x, s) for x, s in zip(rr.r_over_s, rr.sgr, strict=True) if x <= rc + 1e-12]
    if pos:
        ours = (
            f"R_crit = {rc:g} S = {rc * 400:.0f} mm (Eq. 24); but SGR > 0 at radii at or "
            "below it: SGR " + ", ".join(f"{s:.3f} at R = {x:g} S" for x, s in below)
        )
        why = (
            _below_crit_text(a) + " Every pair of adjacent contact normals is less than "
            "pi apart, so the translational form-closure test (section 2.4.1, MODEL.md 5.4) "
            "counts these as enveloping, although Fig. 17's argument says it cannot happen. "
            "The model lets a lower link sweep past the vertical (its only stops are the "
            "palm and q_max = pi, MODEL.md 2), lets the fingers pass through each other "
            "(section 5) and rounds every link end, so small disks can be held by links "
            "of both fingers in configurations the paper's argument does not consider; "
            "which unstated choice of the paper excludes them (a joint stop, square ends, "
            "a different form-closure test) cannot be decided from the text."
        )
    else:
        ours = (
            f"R_crit = {rc:g} S; SGR = 0 at every radius tried at or below it ("
            + ", ".join(f"{x:g} S" for x, _ in below)
            + ")"
        )
        why = "Agrees: no enveloping grasp below R_crit in this model either."
    return Row(
        "r_crit",
        "",
        "",
        ours,
        f"conventional (reference) hand, R = {_list(c.R_over_Rcrit)} R_crit; "
        f"{_cells(c.fine_over_S, 0.4)}",
        why,
    )


def _above_counts(
    a: Analysis, fam: str, part: str, name: str, v: float | None, scale: float
) -> str:
    if v is None:
        return ""
    for r in a.run.sweeps[fam][part].results:
        if abs(_f(r.point.value(name)) * scale - v) < 1e-9:
            cn = r.counts
            return (
                f"at {v:.3g} S every start ends non-enveloping ({cn['non_enveloping']}), "
                f"failed ({cn['failed']}) or interferes ({cn['interfering']})"
            )
    return ""


def _above_text(a: Analysis, design: str) -> str:
    tr = a.run.trials.get(f"{design}_above")
    if tr is None:
        return ""
    text = f"; the typical start there: {_grasp_text(tr)}"
    if tr.outcome != "enveloping" and len(tr.contacts) >= 3 and _largest_gap(tr) >= 180.0:
        text += (
            ": the links touch the disk but leave a gap of at least pi between adjacent "
            "normals, i.e. they do not reach round it"
        )
    return text


def _row_r_range(a: Analysis) -> Row:
    c = a.run.config
    rr = a.fig16
    rc = a.r_crit_over_s
    if not rr.any:
        return Row(
            "r_range",
            "",
            "",
            "SGR = 0 at every radius tried",
            f"conventional hand, R = {_list(c.R_over_Rcrit)} R_crit",
            "No radius gives an enveloping grasp on this grid.",
        )
    lo_b = (
        f"below the smallest tried ({rr.r_min:.3g} S)"
        if rr.below_min is None
        else f"between {rr.below_min:.3g} S and {rr.r_min:.3g} S"
    )
    ours = (
        f"{rr.r_min:.3g} S <= R <= {rr.r_max:.3g} S (radii tried); lower end {lo_b}, upper "
        f"end between {rr.r_max:.3g} S and {_g(rr.above_max)} S"
    )
    if rr.gaps:
        ours += "; SGR = 0 inside at " + ", ".join(f"{g:.3g} S" for g in rr.gaps)
    parts = []
    parts.append("Lower end: see row 8." if rr.r_min < rc else "Lower end agrees with R_crit.")
    up = rr.r_max
    lo7, hi6 = PAPER.value("R_max_over_S_section_7"), PAPER.value("R_max_over_S_section_6_3_1")
    where = (
        f"between the paper's two statements ({lo7:g} S in section 7, {hi6:g} S in 6.3.1; "
        "docs/MODEL.md 8)"
        if lo7 <= up <= hi6
        else f"below both of the paper's statements ({lo7:g} S, {hi6:g} S)"
        if up < lo7
        else f"above both of the paper's statements ({lo7:g} S, {hi6:g} S)"
    )
    parts.append(f"Upper end {up:.3g} S lies {where}.")
    cnt = _above_counts(a, "fig16_R", "L_r_0.75", "R_over_Rcrit", rr.above_max, rc)
    if cnt:
        parts.append(cnt[0].upper() + cnt[1:] + _above_text(a, "conventional") + ".")
    parts.append(
        "Section 7 names interference with the palm as the conventional hand's limit; "
        "where the limit sets in depends on the link end shapes (rounded here) and "
        "the upper links' travel limit against their own lower link (MODEL.md 2), "
        "neither given by the paper."
    )
    parts.append(
        f"Radii are sampled every {0.1 * rc:.3g} S above R_crit, so each end is known "
        "to one sample."
    )
    return Row(
        "r_range",
        "",
        "",
        ours,
        f"conventional hand (Table 2, L_r = 0.75), R = {_list(c.R_over_Rcrit)} R_crit "
        f"(R_crit = {rc:g} S); {_cells(c.fine_over_S, 0.4)}",
        " ".join(parts),
    )


def _row_q(a: Analysis) -> Row:
    c = a.run.config
    rr = a.fig16
    rc = a.r_crit_over_s
    q_paper_way = _q_from_crit(rr, rc)
    ours = (
        f"Q_grasp = {rr.q / math.pi:.3f} pi = {rr.q:.3f} (Delta R = {rr.r_max - rr.r_min:.3g}"
        f" S); counting from R_crit as the paper does: {q_paper_way / math.pi:.3f} pi"
    )
    why = (
        f"The paper's {PAPER.value('q_grasp_over_pi'):g} pi is "
        f"{PAPER.value('R_max_over_S_section_6_3_1'):g} S - {PAPER.value('R_crit_over_S'):g} S. "
        "Ours differs through both ends of the "
        "range (rows 8 and 9): "
        + (
            "the lower end lies below R_crit in this model, which widens Delta R; "
            if rr.any and rr.r_min < rc
            else ""
        )
        + "measured from R_crit the difference is only the upper end. Each end is known to one "
        "radius sample; Q_grasp uses the smallest and largest sampled radius with SGR > 0 "
        "(gripper_sim.analysis.sgr.q_grasp)."
    )
    return Row(
        "q_grasp",
        "",
        "",
        ours,
        f"the radius sweep of row 9 (Fig. 16); {_cells(c.fine_over_S, 0.4)}",
        why,
    )


def _row_palm(a: Analysis) -> Row:
    c = a.run.config
    keys = sorted(a.fig18)
    peaks = [max(a.fig18[k].sgr) for k in keys]
    qs = [a.fig18[k].q / math.pi for k in keys]
    t = a.fig18_trend
    q_steps = monotone_steps(qs)
    s_steps = monotone_steps(peaks)
    qc = [_q_from_crit(a.fig18[k], _r_crit_of(k)) / math.pi for k in keys]
    qc_steps = monotone_steps(qc)
    tops = [a.fig18[k].r_max for k in keys]
    ours = (
        "peak SGR over R: "
        + ", ".join(f"{s:.3f} (P = {k:g} S)" for k, s in zip(keys, peaks, strict=True))
        + "; Q_grasp/pi: "
        + ", ".join(f"{q:.2f}" for q in qs)
        + " (from R_crit: "
        + ", ".join(f"{q:.2f}" for q in qc)
        + ")"
        + f"; SGR along P at fixed R: {t.phrase} ({t.text()})"
    )
    agree_s = t.verdict == "falls"
    agree_q = q_steps[1] > 0 and q_steps[0] == 0
    parts = [
        ("Agrees" if agree_s else "Differs")
        + " for SGR (it "
        + ("falls" if agree_s else t.verdict.replace("no significant trend", "shows no trend"))
        + f" as P grows at fixed R; the peak over R falls in {s_steps[1]} of {sum(s_steps)} "
        "steps) and " + ("agrees" if agree_q else "differs") + " for Q_grasp (it falls in "
        f"{q_steps[1]}, rises in {q_steps[0]} of {sum(q_steps)} steps as P grows).",
        f"Every palm grasps from R = {min(a.fig18[k].r_min for k in keys):g} S (below its "
        "R_crit, row 8), so Q_grasp here follows the upper end, R_max = "
        + ", ".join(f"{v:g}" for v in tops)
        + " S for P = "
        + ", ".join(f"{k:g}" for k in keys)
        + " S. Counted from each palm's R_crit as the "
        "paper does (Eq. 24): Q_grasp/pi = "
        + ", ".join(f"{v:.2f}" for v in qc)
        + f", falling in {qc_steps[1]} and rising in {qc_steps[0]} of {sum(qc_steps)} steps "
        "as P grows.",
        f"Radius resolution {_list(c.R_over_S)} S at Delta = {c.fine_over_S:g} S: "
        "a radius whose region is smaller than a cell or two can read SGR = 0, which makes "
        "the Q_grasp ends coarse (one radius step). The lower ends are affected by the "
        "below-R_crit grasps of row 8.",
    ]
    return Row(
        "palm",
        "",
        "",
        ours,
        f"reference span and E, L_r = 0.75, P = {_list(c.P_over_S)} S, R = "
        f"{_list(c.R_over_S)} S; {_cells(c.fine_over_S, 0.4)}",
        " ".join(parts),
    )


def _row_new(a: Analysis) -> Row:
    c = a.run.config
    rr = a.new_design
    base = new_design_base()
    s001 = next((s for x, s in zip(rr.r_over_s, rr.sgr, strict=True) if abs(x - 0.01) < 1e-9), None)
    if not rr.any:
        ours = "SGR = 0 at every radius tried"
    else:
        ours = (
            f"SGR > 0 for {rr.r_min:.3g} S <= R <= {rr.r_max:.3g} S (upper end between "
            f"{rr.r_max:.3g} S and {_g(rr.above_max)} S); Q_grasp = {rr.q / math.pi:.3f} pi"
        )
        if s001 is not None:
            ours += f"; SGR = {s001:.3f} at R = 0.01 S"
    parts = []
    if rr.any:
        parts.append(
            "Lower end agrees (R_crit = 0 when P = 2E)."
            if rr.r_min <= 0.01 + 1e-9
            else "Lower end differs."
        )
        up = rr.r_max
        new_max = PAPER.value("new_design_R_max_over_S")
        parts.append(
            f"Upper end {up:.3g} S against the paper's about {new_max:g} S "
            f"({'lower' if up < new_max else 'higher'} here)."
        )
        cnt = _above_counts(a, "fig20_new_R", "P_2E", "R_over_S", rr.above_max, 1.0)
        if cnt:
            parts.append(
                cnt[0].upper() + cnt[1:] + _above_text(a, "new") + ". The paper names "
                "the reach of the upper links as the limit; the reach at which the "
                "upper links still enclose the disk depends on their tip shape and "
                "their travel limit against their own lower link (MODEL.md 2), "
                "neither given by the paper."
            )
    return Row(
        "new",
        "",
        "",
        ours,
        f"P = 2E = {base.P * MM:.0f} mm ({base.P / base.S:g} S), L_r = 0.75 (L_L = "
        f"{base.L_L * MM:.0f} mm, L_U = {base.L_U * MM:.0f} mm), otherwise Table 2; R = "
        f"{_list(c.new_R_over_S)} S; {_cells(c.fine_over_S, 0.4)}",
        " ".join(parts),
    )


def _row_experiment(a: Analysis) -> Row:
    return Row(
        "experiment",
        "",
        "",
        "not reproduced: the measured trajectories (Fig. 9) are not in the text",
        "section 4: prototype hand, aluminium disks on Perspex (mu_S = 0.31)",
        "No experimental data are available to this project, so no R^2 can be "
        "computed. The engine is checked instead against closed forms, invariances "
        "and properties of the mechanics (test/core/test_physics_closed_form.py, "
        "test_physics_invariance.py, test_physics_properties.py).",
    )


_ROW_BUILDERS: dict[str, Callable[[Analysis], Row]] = {
    "sgr_ref": _row_sgr_ref,
    "lr_opt": _row_lr_opt,
    "lr_slow": _row_lr_slow,
    "E": _row_E,
    "mu_S": _row_mu,
    "omega": _row_omega,
    "nylon": _row_nylon,
    "r_crit": _row_r_crit,
    "r_range": _row_r_range,
    "q_grasp": _row_q,
    "palm": _row_palm,
    "new": _row_new,
    "experiment": _row_experiment,
}


def headline_rows(a: Analysis) -> list[Row]:
    """One filled row per headline result of paper_numbers.json, in its order."""
    rows = []
    for key, result, paper in HEADLINES:
        r = _ROW_BUILDERS[key](a)
        rows.append(Row(key, result, paper, r.ours, r.inputs, r.why))
    return rows
