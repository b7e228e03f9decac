"""Fig. 9: the object's trajectory over the hand, and snapshots at the trial's events."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.patches import Patch

from .hand import (
    BODY_COLORS,
    MM,
    _bodies_label,
    _drawing_limits,
    _event_rows,
    _new_figure,
    _nice_floor,
    _phase_label,
    _save,
    _time_label,
    draw_hand,
)

__all__ = ["plot_trajectory", "snapshot_rows", "plot_snapshots"]

if TYPE_CHECKING:
    from ...model.engine import Trial


# --------------------------------------------------------------------------- Fig. 9
def plot_trajectory(trial: Trial, path: str | Path) -> Path:
    """The object centroid's path (x, y in mm; hand drawn faintly at start and end) and
    its angle theta (deg) against time, as the paper's Fig. 9. Writes a PNG."""
    inputs = trial.inputs
    fig = _new_figure(12.5, 5.0)
    gs = fig.add_gridspec(1, 2, width_ratios=[1.65, 1.0])
    ax = fig.add_subplot(gs[0, 0])
    ax_th = fig.add_subplot(gs[0, 1])
    n = len(trial.t)
    draw_hand(ax, inputs, trial.q[0], trial.x[0], trial.y[0], trial.theta[0], alpha=0.22)
    draw_hand(
        ax,
        inputs,
        trial.q[-1],
        trial.x[-1],
        trial.y[-1],
        trial.theta[-1],
        alpha=0.5,
        workspace=False,
    )
    xs, ys = trial.x * MM, trial.y * MM
    ax.plot(xs, ys, color="black", lw=1.6, zorder=6, label="object centroid")
    # time marks along the path
    step = _nice_floor(max(trial.time, 1e-3) / 8.0)
    marks = [int(k) for k in np.searchsorted(trial.t, np.arange(step, trial.time, step))]
    marks = [k for k in marks if 0 < k < n - 1]
    if marks:
        ax.plot(
            xs[marks],
            ys[marks],
            ls="none",
            marker="o",
            ms=3,
            color="black",
            zorder=6,
            label=f"every {step:g} s",
        )
    ax.plot(
        xs[0],
        ys[0],
        marker="s",
        ms=6,
        color="#1a9850",
        ls="none",
        zorder=7,
        label=f"start ({xs[0]:.1f}, {ys[0]:.1f}) mm",
    )
    ax.plot(
        xs[-1],
        ys[-1],
        marker="*",
        ms=10,
        color="#d73027",
        ls="none",
        zorder=7,
        label=f"end ({xs[-1]:.1f}, {ys[-1]:.1f}) mm",
    )
    x0, x1, y0, y1 = _drawing_limits(
        inputs, [trial.q[0], trial.q[-1]], zip(trial.x.tolist(), trial.y.tolist(), strict=True)
    )
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal", adjustable="box")
    handles, _ = ax.get_legend_handles_labels()
    handles += [
        Patch(facecolor=BODY_COLORS["A"], alpha=0.22, label="hand at start"),
        Patch(facecolor=BODY_COLORS["A"], alpha=0.5, label=f"hand at end ({trial.time:.3f} s)"),
    ]
    ax.legend(
        handles=handles,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.13),
        ncol=3,
        fontsize=8,
        frameon=False,
    )
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_title("(a) Trajectory of object centroid")
    ax.grid(True, lw=0.4, alpha=0.5)

    ax_th.plot(trial.t, np.degrees(trial.theta), color="black", lw=1.6, label="θ")
    for k in _event_rows(trial):
        ax_th.axvline(trial.t[k], color="0.6", lw=0.6, ls=":")
    ax_th.plot([], [], color="0.6", lw=0.6, ls=":", label="contact change")
    th = np.degrees(trial.theta)
    lo, hi = float(th.min()), float(th.max())
    if hi - lo < 2.0:  # a (nearly) constant angle: show +-1 deg around it, not noise
        mid = 0.5 * (lo + hi)
        ax_th.set_ylim(mid - 1.0, mid + 1.0)
    ax_th.set_xlabel("t (s)")
    ax_th.set_ylabel("θ (deg)")
    ax_th.set_xlim(0.0, max(trial.time, 1e-3))
    ax_th.set_title("(b) Angular position of object")
    ax_th.grid(True, lw=0.4, alpha=0.5)
    ax_th.legend(loc="best", fontsize=8)
    fig.suptitle(
        f"{_time_label(trial)} at t = {trial.time:.3f} s, "
        f"contacts {_bodies_label(trial.final_contact)}",
        fontsize=11,
    )
    return _save(fig, path)


# --------------------------------------------------------------------------- snapshots
def snapshot_rows(trial: Trial, max_panels: int = 12) -> list[int]:
    """Rows shown by `plot_snapshots`: the start, every CONTACT change, the end (at most
    `max_panels`; with more events an evenly spread subset of them is kept)."""
    events = _event_rows(trial)
    last = len(trial.t) - 1
    events = [k for k in events if 0 < k < last]
    room = max(max_panels - 2, 0)
    if len(events) > room:
        pick: list[int] = np.linspace(0, len(events) - 1, room).round().astype(int).tolist()
        events = [events[i] for i in sorted(set(pick))]
    rows = [0, *events]
    if last > 0:
        rows.append(last)
    return rows


def plot_snapshots(trial: Trial, path: str | Path, max_panels: int = 12) -> Path:
    """The hand and disk at the start, at each contact event (CONTACT changes) and at the
    end, one panel each, titled with time, CONTACT bodies and drive phases. Writes a PNG."""
    inputs = trial.inputs
    rows = snapshot_rows(trial, max_panels)
    n_events = len([k for k in _event_rows(trial) if 0 < k < len(trial.t) - 1])
    ncol = min(len(rows), 3)
    nrow = math.ceil(len(rows) / ncol)
    x0, x1, y0, y1 = _drawing_limits(
        inputs, [trial.q[k] for k in rows], [(trial.x[k], trial.y[k]) for k in rows]
    )
    panel_w = 4.4
    panel_h = panel_w * (y1 - y0) / (x1 - x0) + 0.75
    fig = _new_figure(panel_w * ncol, panel_h * nrow + 0.5)
    axs = fig.subplots(nrow, ncol, squeeze=False)
    for i, k in enumerate(rows):
        ax = axs[i // ncol, i % ncol]
        forces = np.column_stack([trial.force_normal[k], trial.force_tangential[k]])
        draw_hand(
            ax,
            inputs,
            trial.q[k],
            trial.x[k],
            trial.y[k],
            trial.theta[k],
            contacts=int(trial.contact[k]),
            forces=forces,
        )
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal", adjustable="box")
        what = "start" if k == 0 else ("end" if k == len(trial.t) - 1 else "contact change")
        ax.set_title(
            f"({i + 1}) {what}, t = {trial.t[k]:.3f} s\n"
            f"CONTACT {_bodies_label(int(trial.contact[k]))}; drive {_phase_label(trial, k)}",
            fontsize=9,
        )
        ax.tick_params(labelsize=7)
        ax.set_xlabel("x (mm)", fontsize=8)
        ax.set_ylabel("y (mm)", fontsize=8)
    for j in range(len(rows), nrow * ncol):
        axs[j // ncol, j % ncol].set_axis_off()
    shown = len(rows) - 2 if len(rows) >= 2 else 0
    more = f" ({shown} of {n_events} contact changes shown)" if shown < n_events else ""
    fig.suptitle(
        f"{_time_label(trial)} at t = {trial.time:.3f} s{more}\n"
        "drive phases: finger 1 / finger 2; red: contact points and the force on the object "
        "(scale per panel, upper left)",
        fontsize=10,
    )
    return _save(fig, path)


# --------------------------------------------------------------------------- time series
