"""Pictures of a successful grasp range: the map of Fig. 15 and sweep curves."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Patch, Polygon, Rectangle

from ..analysis.sgr import SGRResult
from ..core import layout as L
from ..core.geometry import body_segments
from ..model.engine import pack_params
from .plots import body_outline

__all__ = ["OUTCOME_COLOURS", "draw_open_hand", "plot_sgr_map", "plot_sweep"]

MM = 1.0e3
OUTCOME_COLOURS = {
    L.OUTCOME_ENVELOPING: "#2b8a3e",
    L.OUTCOME_NON_ENVELOPING: "#f2c14e",
    L.OUTCOME_FAILED: "#d9d9d9",
    L.OUTCOME_INTERFERING: "#7f7f7f",
}
OUTCOME_LABELS = {
    L.OUTCOME_ENVELOPING: "enveloping (counts in SGR)",
    L.OUTCOME_NON_ENVELOPING: "non-enveloping, in equilibrium",
    L.OUTCOME_FAILED: "failed",
    L.OUTCOME_INTERFERING: "interfering (start overlaps the hand)",
}


def draw_open_hand(ax: Axes, result: SGRResult) -> None:
    """The hand at its initial angles and the workspace outline, in mm."""
    inputs = result.inputs
    prm = pack_params(inputs)
    seg = np.zeros((5, 5))
    body_segments(prm, np.asarray(inputs.q_initial, dtype=np.float64), seg)
    for b in range(5):
        outline = body_outline(inputs, seg, b)
        colour = "#4a4a4a" if b == 4 else "#1f4e79"
        ax.add_patch(Polygon(outline * MM, closed=True, fc=colour, ec="black", lw=0.6, zorder=3))
    r = inputs.workspace_radius * MM
    phi = np.linspace(0.0, math.pi, 361)
    ax.plot(r * np.cos(phi), r * np.sin(phi), color="black", lw=1.0, zorder=4)
    ax.plot([-r, r], [0.0, 0.0], color="black", lw=1.0, zorder=4)


def plot_sgr_map(result: SGRResult, path: str | Path, title: str | None = None) -> Path:
    """Each start coloured by outcome (cells of size Delta), the open hand, the workspace."""
    fig = Figure(figsize=(8.0, 4.9))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    d = result.grid.step * MM
    for k in range(result.grid.n):
        code = int(result.outcome[k])
        ax.add_patch(
            Rectangle(
                (result.grid.x[k] * MM - d / 2, result.grid.y[k] * MM - d / 2),
                d,
                d,
                fc=OUTCOME_COLOURS[code],
                ec="none",
                zorder=1,
            )
        )
    draw_open_hand(ax, result)
    r = result.inputs.workspace_radius * MM
    ax.set_xlim(-1.05 * r, 1.05 * r)
    ax.set_ylim(-0.08 * r, 1.05 * r)
    ax.set_aspect("equal")
    ax.set_xlabel("initial x of the object centre [mm]")
    ax.set_ylabel("initial y [mm]")
    inp = result.inputs
    ax.set_title(
        title
        or (
            f"SGR = {result.sgr:.3f}   (L_r = {inp.L_r:.2f}, R = {inp.R * MM:.0f} mm, "
            f"mu_S = {inp.mu_S:.2f}, omega = {inp.omega_A:.2f} rad/s, Delta = {d:.1f} mm)"
        ),
        fontsize=10,
    )
    counts = result.counts
    names = {
        L.OUTCOME_ENVELOPING: "enveloping",
        L.OUTCOME_NON_ENVELOPING: "non_enveloping",
        L.OUTCOME_FAILED: "failed",
        L.OUTCOME_INTERFERING: "interfering",
    }
    handles = [
        Patch(fc=OUTCOME_COLOURS[c], ec="none", label=f"{OUTCOME_LABELS[c]}: {counts[names[c]]}")
        for c in OUTCOME_COLOURS
    ]
    ax.legend(handles=handles, loc="upper left", fontsize=8, framealpha=0.9)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=120)
    return out


def plot_sweep(
    name: str,
    values: Sequence[float],
    sgr: Sequence[float],
    mean_time: Sequence[float],
    path: str | Path,
    unit: str = "",
) -> Path:
    """SGR and mean successful grasp time against a swept input, the peak marked."""
    v = np.asarray(values, dtype=np.float64)
    s = np.asarray(sgr, dtype=np.float64)
    t = np.asarray(mean_time, dtype=np.float64)
    fig = Figure(figsize=(7.0, 4.2))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    ax.plot(v, s, "o-", color="#2b8a3e", label="SGR")
    k = int(np.nanargmax(s)) if np.any(np.isfinite(s)) else 0
    ax.plot(
        [v[k]],
        [s[k]],
        marker="*",
        ms=14,
        color="#c92a2a",
        zorder=5,
        label=f"peak SGR {s[k]:.3f} at {name} = {v[k]:.4g}{unit}",
    )
    ax.set_xlabel(f"{name}{' [' + unit.strip() + ']' if unit.strip() else ''}")
    ax.set_ylabel("SGR")
    ax.grid(alpha=0.3)
    ax2 = ax.twinx()
    ax2.plot(v, t, "s--", color="#1f4e79", ms=4, label="mean successful grasp time")
    ax2.set_ylabel("mean successful grasp time [s]")
    lines = ax.get_legend_handles_labels()
    lines2 = ax2.get_legend_handles_labels()
    ax.legend(lines[0] + lines2[0], lines[1] + lines2[1], fontsize=8, loc="best")
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=120)
    return out
