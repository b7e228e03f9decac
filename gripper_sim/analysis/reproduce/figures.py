"""The study's figures (Figs. 11-22) drawn from an Analysis."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ...core import layout as L
from ...model.engine import Trial
from ..sgr import SGRResult
from .results import Analysis, _q_from_crit, _r_crit_of
from .study import MM, _f, conventional_base

__all__ = [
    "FIGURES",
    "draw_map",
    "draw_final",
    "write_figures",
]

# --------------------------------------------------------------------------- figures
_GREEN, _BLUE, _RED, _GREY = "#2b8a3e", "#1f4e79", "#c92a2a", "#7f7f7f"
_MU_COLOURS = ("#1f4e79", "#2b8a3e", "#c05621", "#6a51a3", "#7f7f7f")
FIGURES: dict[str, str] = {
    "fig11": "fig11_L_r.png",
    "fig12": "fig12_E.png",
    "fig13": "fig13_mu_S.png",
    "fig14": "fig14_omega.png",
    "reference": "reference_maps.png",
    "fig15": "fig15_nylon.png",
    "fig16": "fig16_R.png",
    "fig18": "fig18_P_R.png",
    "fig19": "fig19_Q_grasp.png",
    "fig22": "fig22_extremes.png",
}


def _figure(w: float, h: float) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def draw_map(ax: Any, res: SGRResult, title: str) -> None:
    """The outcome of every start (cells of size Delta), the open hand, the workspace."""
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Patch, Rectangle

    from ...viz.maps import OUTCOME_COLOURS, draw_open_hand

    d = res.grid.step * MM
    rects = [
        Rectangle((x * MM - d / 2, y * MM - d / 2), d, d)
        for x, y in zip(res.grid.x, res.grid.y, strict=True)
    ]
    colours = [OUTCOME_COLOURS[int(o)] for o in res.outcome]
    ax.add_collection(PatchCollection(rects, facecolors=colours, edgecolors="none", zorder=1))
    draw_open_hand(ax, res)
    r = res.inputs.workspace_radius * MM
    ax.set_xlim(-1.03 * r, 1.03 * r)
    ax.set_ylim(-0.06 * r, 1.03 * r)
    ax.set_aspect("equal")
    ax.set_title(f"{title}\nSGR = {res.sgr:.3f} (Delta = {d:.1f} mm)", fontsize=9)
    ax.tick_params(labelsize=7)
    c = res.counts
    names = {
        L.OUTCOME_ENVELOPING: "enveloping",
        L.OUTCOME_NON_ENVELOPING: "non-enveloping",
        L.OUTCOME_FAILED: "failed",
        L.OUTCOME_INTERFERING: "interfering",
    }
    keys = {
        L.OUTCOME_ENVELOPING: "enveloping",
        L.OUTCOME_NON_ENVELOPING: "non_enveloping",
        L.OUTCOME_FAILED: "failed",
        L.OUTCOME_INTERFERING: "interfering",
    }
    ax.legend(
        handles=[Patch(fc=OUTCOME_COLOURS[k], label=f"{names[k]} {c[keys[k]]}") for k in names],
        loc="upper left",
        fontsize=6.5,
        framealpha=0.85,
    )


def _draw_final_pose(
    ax: Any, trial: Trial, *, workspace: bool = True, scale_note: bool = True
) -> None:
    """The hand and disk of `trial` at its last sample, with its contact forces."""
    from ...viz.plots import draw_hand

    forces = np.column_stack([trial.force_normal[-1], trial.force_tangential[-1]])
    draw_hand(
        ax,
        trial.inputs,
        trial.q[-1],
        float(trial.x[-1]),
        float(trial.y[-1]),
        float(trial.theta[-1]),
        contacts=trial.final_contact,
        forces=forces,
        workspace=workspace,
        scale_note=scale_note,
    )


def draw_final(ax: Any, trial: Trial, title: str) -> None:
    """The final configuration of one trial (hand, disk, contact forces), in mm."""
    _draw_final_pose(ax, trial)
    r = trial.inputs.workspace_radius * MM
    top = (float(trial.y[-1]) + trial.inputs.R) * MM
    ax.set_xlim(-0.75 * r, 0.75 * r)
    ax.set_ylim(-0.08 * r, max(1.03 * r, top + 0.04 * r))
    ax.set_aspect("equal", adjustable="box")
    ax.tick_params(labelsize=7)
    if trial.inputs.R < 0.04 * trial.inputs.S:  # a small disk: zoom in on it
        ins = ax.inset_axes((0.62, 0.55, 0.36, 0.36))
        _draw_final_pose(ins, trial, workspace=False, scale_note=False)
        cx, cy, h = float(trial.x[-1]) * MM, float(trial.y[-1]) * MM, 4.0 * trial.inputs.R * MM
        ins.set_xlim(cx - h, cx + h)
        ins.set_ylim(cy - h, cy + h)
        ins.set_aspect("equal", adjustable="box")
        ins.tick_params(labelsize=5)
        ins.set_title("zoom", fontsize=6)
    a = np.degrees(trial.alpha[-1])
    ax.set_title(
        f"{title}\n{trial.outcome.replace('_', '-')} ({'+'.join(trial.contacts) or 'no contact'})"
        f", start ({trial.inputs.x_i * MM:.1f}, {trial.inputs.y_i * MM:.1f}) mm, "
        f"t = {trial.time:.2f} s\nalpha_A..D = {a[0]:.0f}, {a[1]:.0f}, {a[2]:.0f}, "
        f"{a[3]:.0f} deg",
        fontsize=8,
    )


def _fig11(a: Analysis, path: Path) -> None:
    fig = _figure(7.5, 4.3)
    ax = fig.add_subplot(1, 1, 1)
    ax2 = ax.twinx()
    styles = {"impulse": ("o-", _GREEN), "paper": ("^--", "#8fbf6a")}
    for k, p in a.fig11.items():
        st, col = styles.get(k, ("o-", _GREY))
        ax.plot(p.values, p.peak, st, color=col, ms=4, label=f"SGR, first_contact = {k}")
        k_best = int(np.argmax(p.peak))
        ax.plot([p.values[k_best]], [p.peak[k_best]], "*", color=_RED, ms=13, zorder=5)
    p = a.fig11["impulse"]
    ax2.plot(
        p.values, p.time, "s:", color=_BLUE, ms=3.5, label="mean successful grasp time (impulse)"
    )
    slow = a.fig11_slowest["impulse"]
    if not math.isnan(slow):
        ax2.axvline(slow, color=_BLUE, lw=0.8, ls=":", label=f"slowest at L_r = {slow:g}")
    ax.axvline(0.75, color=_GREY, lw=0.8, ls="--", label="paper's optimum L_r = 0.75")
    ax.set_xlabel("link length ratio L_r = L_L / (L_L + L_U)")
    ax.set_ylabel("SGR")
    ax2.set_ylabel("mean successful grasp time [s]")
    ax.grid(alpha=0.3)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=7.5, loc="upper left")
    ax.set_title("Fig. 11: SGR and grasp time vs L_r (reference inputs; star = peak)", fontsize=10)
    fig.savefig(path)


def _fig12(a: Analysis, path: Path) -> None:
    fig = _figure(10.0, 4.0)
    ax = fig.add_subplot(1, 2, 1)
    p = a.fig12
    ax.plot(p.values, p.peak, "o-", color=_GREEN, label="peak SGR")
    axr = ax.twinx()
    xs = [v for v, arg in zip(p.values, p.argmax, strict=True) for _ in arg]
    ys = [x for arg in p.argmax for x in arg]
    axr.plot(xs, ys, "s", color=_GREY, ms=4, mfc="none", label="L_r of the peak (all ties)")
    axr.set_ylim(0.0, 1.05)
    axr.set_ylabel("L_r of the peak", color=_GREY)
    ax.set_xlabel("offset E / S (E_1 = E_2 = P_O = E)")
    ax.set_ylabel("peak SGR over L_r")
    ax.grid(alpha=0.3)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = axr.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=7.5, loc="lower center")
    ax.set_title("Fig. 12: peak SGR vs E", fontsize=9)
    ax = fig.add_subplot(1, 2, 2)
    pts = a.run.points("fig12_E")
    cmap = _cmap("viridis")
    for i, e in enumerate(p.values):
        rows = sorted(
            (r for r in pts if _f(r.point.value("E_over_S")) == e),
            key=lambda r: _f(r.point.value("L_r")),
        )
        ax.plot(
            [_f(r.point.value("L_r")) for r in rows],
            [r.sgr for r in rows],
            "-",
            color=cmap(i / max(1, len(p.values) - 1)),
            lw=1.2,
            label=f"E = {e:g} S",
        )
    ax.set_xlabel("L_r")
    ax.set_ylabel("SGR")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    step = a.run.config.coarse_over_S
    ax.set_title(f"SGR vs L_r for each E (Delta = {step:g} S)", fontsize=9)
    fig.savefig(path)


def _cmap(name: str) -> Any:
    from matplotlib import colormaps

    return colormaps[name]


def _fig13(a: Analysis, path: Path) -> None:
    fig = _figure(10.0, 4.0)
    p = a.fig13
    hi = [a.fig13_F_r.get(v, 0.4) > 0.4 + 1e-12 for v in p.values]
    ax = fig.add_subplot(1, 2, 1)
    ax.plot(p.values, p.peak, "-", color=_GREEN)
    for v, s, h in zip(p.values, p.peak, hi, strict=True):
        ax.plot([v], [s], "s" if h else "o", color=_RED if h else _GREEN, ms=5)
    ax.plot([], [], "o", color=_GREEN, label="F_r = 0.4")
    ax.plot(
        [],
        [],
        "s",
        color=_RED,
        label=f"F_r = {a.run.config.high_mu_F_r:g} (mu_S > {a.run.config.high_mu_above:g})",
    )
    ax.set_xlabel("object-surface friction mu_S")
    ax.set_ylabel("peak SGR over L_r")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7.5)
    ax.set_title("Fig. 13: peak SGR vs mu_S", fontsize=9)
    ax = fig.add_subplot(1, 2, 2)
    ax.plot(p.values, p.time, "s--", color=_BLUE, ms=4)
    ax.set_xlabel("mu_S")
    ax.set_ylabel("mean successful grasp time at the peak [s]")
    ax.grid(alpha=0.3)
    ax.set_title("grasp time at the peak L_r", fontsize=9)
    fig.savefig(path)


def _fig14(a: Analysis, path: Path) -> None:
    fig = _figure(10.5, 4.2)
    ax = fig.add_subplot(1, 2, 1)
    ax2 = fig.add_subplot(1, 2, 2)
    tol = a.run.config.omega_tolerance
    for i, cv in enumerate(a.fig14):
        col = _MU_COLOURS[i % len(_MU_COLOURS)]
        pr = cv.profile
        ax.plot(pr.values, pr.peak, "o-", color=col, ms=4, label=f"mu_S = {cv.mu_S:g}")
        if cv.top > 0:
            ax.axhline((1 - tol) * cv.top, color=col, lw=0.6, ls=":")
        if cv.crit is not None:
            ax.plot(
                [cv.crit], [pr.peak[pr.at(cv.crit)]], "v", color=col, ms=10, mec="black", mew=0.5
            )
        ax2.plot(pr.values, pr.time, "s--", color=col, ms=3.5, label=f"mu_S = {cv.mu_S:g}")
    ax.set_xlabel("joint speed omega [rad/s]")
    ax.set_ylabel("peak SGR over L_r in " + ", ".join(f"{v:g}" for v in a.run.config.omega_L_r))
    ax.grid(alpha=0.3)
    ax.legend(
        fontsize=7.5,
        title=f"triangle: critical omega ({tol:.0%} tolerance, dotted)",
        title_fontsize=7,
    )
    ax.set_title("Fig. 14: SGR vs omega", fontsize=9)
    ax2.set_xlabel("omega [rad/s]")
    ax2.set_ylabel("mean successful grasp time [s]")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=7.5)
    ax2.set_title("grasp time at the peak", fontsize=9)
    fig.savefig(path)


def _fig_maps(
    results: Sequence[tuple[SGRResult, str]],
    path: Path,
    trials: Sequence[tuple[Trial | None, str]] = (),
) -> None:
    n = len(results)
    rows = 2 if trials else 1
    fig = _figure(5.2 * n, 3.6 * rows + (0.6 if trials else 0.0))
    for i, (res, title) in enumerate(results):
        draw_map(fig.add_subplot(rows, n, i + 1), res, title)
    for i, (tr, title) in enumerate(trials):
        ax = fig.add_subplot(rows, n, n + i + 1)
        if tr is None:
            ax.text(0.5, 0.5, "every start interferes", ha="center", transform=ax.transAxes)
            ax.set_axis_off()
        else:
            draw_final(ax, tr, title)
    fig.savefig(path)


def _fig16(a: Analysis, path: Path) -> None:
    fig = _figure(7.5, 4.2)
    ax = fig.add_subplot(1, 1, 1)
    rr = a.fig16
    rc = a.r_crit_over_s
    x = [v / rc for v in rr.r_over_s]
    ax.plot(x, rr.sgr, "o-", color=_GREEN, ms=4, label="SGR (L_r = 0.75)")
    ax.axvline(1.0, color=_RED, lw=1.0, ls="--", label=f"R_crit = (P - 2E)/2 = {rc:g} S")
    if rr.any:
        ax.axvspan(
            rr.r_min / rc,
            rr.r_max / rc,
            color=_GREEN,
            alpha=0.08,
            label=f"SGR > 0: {rr.r_min:.3g} S to {rr.r_max:.3g} S",
        )
    ref = conventional_base()
    ax.axvline(0.5 * ref.P / ref.S / rc, color=_GREY, lw=0.8, ls=":", label="R_char = 0.5 P")
    ax.set_xlabel("R / (0.5 (P - 2E)) = R / R_crit")
    ax.set_ylabel("SGR")
    ax.grid(alpha=0.3)
    sec = ax.secondary_xaxis("top", functions=(lambda v: v * rc, lambda v: v / rc))
    sec.set_xlabel("R / S", fontsize=8)
    ax.legend(fontsize=7.5)
    ax.set_title(
        f"Fig. 16: SGR vs object radius, conventional hand (Q_grasp = {rr.q / math.pi:.3f} pi)",
        fontsize=9,
    )
    fig.savefig(path)


def _fig18(a: Analysis, path: Path) -> None:
    fig = _figure(7.5, 4.3)
    ax = fig.add_subplot(1, 1, 1)
    cmap = _cmap("plasma")
    keys = sorted(a.fig18)
    for i, P in enumerate(keys):
        rr = a.fig18[P]
        ax.plot(
            rr.r_over_s,
            rr.sgr,
            "o-",
            ms=3.5,
            color=cmap(0.85 * i / max(1, len(keys) - 1)),
            label=f"P = {P:g} S" + (" (= 2E, new design)" if abs(P - 0.04) < 1e-9 else ""),
        )
    ax.set_xlabel("object radius R / S")
    ax.set_ylabel("SGR (L_r = 0.75)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7.5)
    step = a.run.config.fine_over_S
    ax.set_title(f"Fig. 18: SGR vs P and R at L_r = 0.75 (Delta = {step:g} S)", fontsize=9)
    fig.savefig(path)


def _fig19(a: Analysis, path: Path) -> None:
    fig = _figure(6.5, 4.0)
    ax = fig.add_subplot(1, 1, 1)
    keys = sorted(a.fig18)
    ax.plot(
        keys,
        [a.fig18[k].q / math.pi for k in keys],
        "o-",
        color=_BLUE,
        label="Q_grasp, all radii with SGR > 0",
    )
    ax.plot(
        keys,
        [_q_from_crit(a.fig18[k], _r_crit_of(k)) / math.pi for k in keys],
        "s--",
        color=_RED,
        label="counted from R_crit = (P - 2E)/2 (the paper's reading)",
    )
    ax.legend(fontsize=7.5, loc="lower left")
    for k in keys:
        rr = a.fig18[k]
        ax.annotate(
            f"{rr.r_min:g}-{rr.r_max:g} S",
            (k, rr.q / math.pi),
            textcoords="offset points",
            xytext=(0, 6),
            ha="center",
            fontsize=7,
        )
    ax.set_xlabel("palm width P / S (span S fixed)")
    ax.set_ylabel("Q_grasp / pi = Delta R / S")
    ax.margins(y=0.15)
    ax.grid(alpha=0.3)
    ax.set_title("Fig. 19: grasping ability vs P (labels: radii with SGR > 0)", fontsize=9)
    fig.savefig(path)


def _fig21_name(r: float) -> str:
    return f"fig21_R{r:g}S.png"


def write_figures(a: Analysis, directory: str | Path) -> dict[str, str]:
    """Every figure of the document into `directory`; returns key -> file name."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    run = a.run
    files = dict(FIGURES)
    _fig11(a, d / files["fig11"])
    _fig12(a, d / files["fig12"])
    _fig13(a, d / files["fig13"])
    _fig14(a, d / files["fig14"])
    _fig_maps(
        [
            (a.ref["impulse"], "reference, first_contact = impulse"),
            (a.ref["paper"], "reference, first_contact = paper"),
        ],
        d / files["reference"],
    )
    c = run.config
    _fig_maps(
        [(a.nylon, f"nylon: mu_S = {c.nylon_mu_S:g}, omega = {c.nylon_omega:g} rad/s")],
        d / files["fig15"],
    )
    _fig16(a, d / files["fig16"])
    _fig18(a, d / files["fig18"])
    _fig19(a, d / files["fig19"])
    for r in c.compare_R_over_S:
        keys = (f"conventional_R{r:g}", f"new_R{r:g}")
        titles = (f"conventional (P = 0.2 S), R = {r:g} S", f"new design (P = 2E), R = {r:g} S")
        name = _fig21_name(r)
        _fig_maps(
            [(run.maps[k], t) for k, t in zip(keys, titles, strict=True)],
            d / name,
            [(run.trials.get(k), "typical final configuration") for k in keys],
        )
        files[f"fig21_{r:g}"] = name
    ext = [
        (k, t)
        for k, t in (
            ("conventional_largest", "conventional: largest graspable"),
            ("new_largest", "new design: largest graspable"),
            ("conventional_smallest", "conventional: smallest graspable"),
            ("new_smallest", "new design: smallest graspable"),
        )
        if k in run.trials
    ]
    if ext:
        fig = _figure(10.0, 9.6)
        for i, (k, t) in enumerate(ext):
            tr = run.trials[k]
            draw_final(
                fig.add_subplot(2, 2, i + 1),
                tr,
                f"{t}: R = {tr.inputs.R / tr.inputs.S:.3g} S (SGR {run.maps[k].sgr:.4f})",
            )
        fig.savefig(d / files["fig22"])
    else:
        files.pop("fig22")
    return files
