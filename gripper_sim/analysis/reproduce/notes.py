"""The document's closing lists: design guidelines and observations, from the results."""

from __future__ import annotations

import math

import numpy as np

from ...core import layout as L
from .results import Analysis
from .rows_size import _below_crit_text, _off_centre
from .study import MM
from .text import _argmax, _cell_sgr, _lr_text, _p

__all__ = ["guidelines", "observations"]


def guidelines(a: Analysis) -> list[str]:
    """Section 6.2.5-style statements, each from the results (with the evidence)."""
    out = []
    arg = _argmax(a.fig11["impulse"])
    if arg:
        v = float(np.mean(arg))
        ratio = f"{v / (1 - v):.2g}:1" if v < 1 else "no upper link"
        out.append(
            f"(i) Link ratio: SGR is highest at L_r = {_lr_text(arg)}, a lower-to-upper "
            f"link ratio of about {ratio} (Fig. 11; the paper: 3:1)."
        )
    t, tp = a.fig12_trend, a.fig12_trend_positive
    singular = (
        a.fig12.values
        and a.fig12.values[0] == 0.0
        and len(a.fig12.peak) > 1
        and a.fig12.peak[0] < max(a.fig12.peak[1:])
    )
    if t.verdict == "falls":
        out.append(
            f"(ii) Offset: SGR falls as E grows ({t.text()}): make E as small as "
            "possible" + (" but not zero (E = 0 is singular here, row 4)." if singular else ".")
        )
    elif tp.verdict == "falls":
        out.append(
            f"(ii) Offset: for E > 0, SGR falls as E grows ({tp.text()}): make E small; "
            f"but E = 0 itself is singular here (row 4; over all E: {t.phrase})."
        )
    else:
        out.append(f"(ii) Offset: no guideline on E from these results ({t.verdict}; {t.text()}).")
    t = a.fig13_trend
    if t.verdict == "rises":
        out.append(
            f"(iii) Surface friction: SGR rises with mu_S ({t.text()}, with F_r raised "
            f"to {a.run.config.high_mu_F_r:g} above mu_S = "
            f"{a.run.config.high_mu_above:g} so the links can push the disk): choose the "
            "highest mu_S the joint torques can still push."
        )
    else:
        out.append(
            f"(iii) Surface friction: no guideline on mu_S from these results "
            f"({t.verdict}; {t.text()})."
        )
    speeds = []
    for cv in a.fig14:
        if cv.crit is None:
            speeds.append(f"mu_S = {cv.mu_S:g}: below the lowest omega tried")
            continue
        tt = cv.profile.time[cv.profile.at(cv.crit)]
        speeds.append(
            f"mu_S = {cv.mu_S:g}: omega = {cv.crit:g} rad/s (mean grasp time {_p(tt, 2)} s)"
        )
    out.append(
        "(iv) Link speed: the highest omega that keeps SGR within "
        f"{a.run.config.omega_tolerance:.0%} of its maximum is " + "; ".join(speeds) + "."
    )
    nylon = next((cv for cv in a.fig14 if abs(cv.mu_S - a.run.config.nylon_mu_S) < 1e-9), None)
    if nylon is not None and nylon.crit is not None:
        ok = nylon.crit >= a.run.config.nylon_omega - 1e-9
        out.append(
            f"Nylon scenario: omega_crit at mu_S = {nylon.mu_S:g} is {nylon.crit:g} rad/s, "
            f"so the paper's {a.run.config.nylon_omega:g} rad/s "
            + (
                "keeps the maximum SGR here too."
                if ok
                else "is above it in this model (SGR already below the tolerance)."
            )
        )
    t = a.fig18_trend
    out.append(
        f"(v) Palm width (section 6.3.2): at a fixed R, SGR {t.phrase} as P grows "
        f"({t.text()}); Q_grasp/pi over P = "
        + ", ".join(f"{k:g} S: {a.fig18[k].q / math.pi:.2f}" for k in sorted(a.fig18))
        + "."
    )
    return out


def observations(a: Analysis) -> list[str]:
    """Behaviour of the model worth the physics owner's attention, from the results."""
    out = []
    if a.fig16_positive_below_crit:
        pinch = _below_crit_text(a)
        out.append(
            "Enveloping grasps at or below R_crit (Eq. 24): SGR > 0 at R = "
            + ", ".join(f"{x:g} S" for x in a.fig16_positive_below_crit)
            + f" for the conventional hand. {pinch}"
        )
    off = [(k, *_off_centre(v)) for k, v in a.run.maps.items()]
    off = [o for o in off if o[1] > 0]
    if off:
        out.append(
            "Enveloping grasps off the centreline (section 5 says every successful grasp "
            "ends on it when the fingers move symmetrically and can push the disk), "
            "maps with more than 1 mm: "
            + "; ".join(f"{k}: {n} of {m} (up to {xm * MM:.0f} mm)" for k, n, m, xm in off)
            + "."
        )
    p12 = a.fig12
    if p12.values and p12.values[0] == 0.0 and len(p12.peak) > 1:
        out.append(
            f"E = 0 is a singular limit: peak SGR {p12.peak[0]:.4f} at E = 0 against "
            f"{p12.peak[1]:.4f} at E = {p12.values[1]:g} S (the reference disk is then "
            "exactly R_crit; see row 4)."
        )
    ref = a.ref["impulse"]
    four = int(
        np.count_nonzero(
            (ref.outcome == L.OUTCOME_NON_ENVELOPING) & ((ref.contact & 0b1111) == 0b1111)
        )
    )
    if four:
        out.append(
            f"At the reference, {four} starts end with all four links touching but no "
            "translational form closure (classified non-enveloping, as MODEL.md 5.4 "
            "says); the paper's text never mentions four-contact grasps that are not "
            "enveloping."
        )
    cell = _cell_sgr(a.run.config.fine_over_S)
    flat = []
    for cv in a.fig14:
        if cv.crit is None:
            continue
        low = [
            s
            for w, s in zip(cv.profile.values, cv.profile.peak, strict=True)
            if w <= cv.crit + 1e-12
        ]
        spread = (max(low) - min(low)) / cell
        if spread > 0.5:
            flat.append(
                f"mu_S = {cv.mu_S:g}: {spread:.0f} grid cells ({min(low):.4f} to "
                f"{max(low):.4f}) up to omega_crit = {cv.crit:g} rad/s"
            )
    if flat:
        out.append(
            "Below the critical omega SGR still changes a little with omega ("
            + "; ".join(flat)
            + "), within the tolerance; section 6.2.4 expects no "
            "dependence there (the disk rolls without slip, purely geometrically)."
        )
    p = a.fig11["impulse"]
    if p.values and p.values[-1] >= 1.0 - 1e-9:
        out.append(f"At L_r = 1 (no upper links) SGR = {p.peak[-1]:.4f}.")
    return out
