"""Joint angles, torques, contacts and object motion against time."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt
from matplotlib.axes import Axes
from matplotlib.patches import Patch

from ...model.engine import PHASES
from ...model.params import BODY_NAMES
from .hand import (
    _BODY_STYLES,
    _JOINT_COLORS,
    _JOINT_STYLES,
    _JOINTS,
    _PHASE_COLORS,
    BODY_COLORS,
    MM,
    FloatArray,
    _event_rows,
    _new_figure,
    _save,
    _time_label,
)

__all__ = ["plot_time_series"]

if TYPE_CHECKING:
    from ...model.engine import Trial


def _runs(flags: npt.NDArray[np.bool_]) -> list[tuple[int, int]]:
    """(start, stop) index pairs of the runs of True in `flags` (stop exclusive)."""
    f = np.concatenate([[False], flags.astype(bool), [False]])
    d = np.flatnonzero(f[1:] != f[:-1])
    return [(int(d[i]), int(d[i + 1])) for i in range(0, len(d), 2)]


def _bar_spans(
    t: FloatArray, runs: list[tuple[int, int]], min_width: float = 0.0
) -> list[tuple[float, float]]:
    """(start, width) in time of each run of rows (a row's state holds from its time to
    the next row's; the last row ends the plot). Runs shorter than `min_width` are widened
    (to the left at the end of the trial) so that one-step contacts stay visible."""
    out = []
    t_end = float(t[-1])
    for a, b in runs:
        t0 = float(t[a])
        t1 = float(t[b]) if b < len(t) else t_end
        if t1 - t0 < min_width:
            if t0 + min_width > t_end:
                t0 = t_end - min_width
            t1 = t0 + min_width
        out.append((t0, t1 - t0))
    return out


def _clip_to_bulk(
    ax: Axes,
    t: FloatArray,
    values: FloatArray,
    names: Sequence[str],
    unit: str,
    floor: float,
) -> None:
    """Set the y range to the bulk of `values` (n, k) so that a few extreme samples (the
    jam at the end of a grasp) do not flatten the rest; the clipped samples are marked at
    the top edge and the largest one is written in the panel."""
    v = np.asarray(values, dtype=np.float64)
    nz = np.abs(v[v != 0.0])
    if nz.size:
        # samples more than 10 times the 90th percentile count as extreme
        normal = nz[nz <= 10.0 * float(np.percentile(nz, 90.0))]
        bulk = float(normal.max()) if normal.size else 0.0
    else:
        bulk = 0.0
    top = max(1.15 * bulk, floor)
    low = min(0.0, float(v.min()) * 1.1) if v.size else 0.0
    if not v.size or float(v.max()) <= top:
        return
    ax.set_ylim(low, top)
    over = np.argwhere(v > top)
    ax.plot(
        t[over[:, 0]],
        np.full(len(over), top),
        ls="none",
        marker="^",
        ms=6,
        color="black",
        clip_on=False,
        zorder=5,
        label="off scale",
    )
    k, j = (int(i) for i in np.unravel_index(int(np.argmax(v)), v.shape))
    ax.text(
        0.99,
        0.96,
        f"off scale (^): up to {v[k, j]:.4g} {unit} ({names[j]}, t = {t[k]:.3f} s)",
        transform=ax.transAxes,
        ha="right",
        va="top",
        fontsize=8,
        bbox={"boxstyle": "round", "fc": "white", "ec": "0.7", "alpha": 0.9},
    )


def plot_time_series(trial: Trial, path: str | Path) -> Path:
    """Joint angles (paper angles alpha, deg), joint efforts with their torque thresholds
    (dashed), contact normal forces per body, and the CONTACT state (with the drive phases)
    against time. Writes a PNG."""
    inputs = trial.inputs
    t = trial.t
    fig = _new_figure(11.0, 11.0)
    axs = fig.subplots(4, 1, sharex=True, height_ratios=[1.0, 1.0, 1.0, 0.85])
    events = _event_rows(trial)

    ax = axs[0]
    alpha = np.degrees(trial.alpha)
    for j, name in enumerate(_JOINTS):
        ax.plot(
            t, alpha[:, j], color=_JOINT_COLORS[j], lw=1.5, ls=_JOINT_STYLES[j], label=f"α_{name}"
        )
    ax.set_ylabel("joint angle α (deg)")
    ax.set_title(
        "Joint angles (paper angles: α_A, α_B from +x; α_C, α_D relative to the lower link)",
        fontsize=10,
    )

    ax = axs[1]
    for j, name in enumerate(_JOINTS):
        ax.plot(
            t,
            trial.effort[:, j],
            color=_JOINT_COLORS[j],
            lw=1.5,
            ls=_JOINT_STYLES[j],
            label=f"joint {name}",
        )
    limits = inputs.torque_limits
    by_value: dict[float, list[str]] = {}
    for j, v in enumerate(limits):
        by_value.setdefault(round(v, 12), []).append(_JOINTS[j])
    for v, names in by_value.items():
        color = "black" if len(names) > 1 else _JOINT_COLORS[_JOINTS.index(names[0])]
        ax.axhline(
            v,
            color=color,
            lw=1.0,
            ls="--",
            label=f"threshold T_{'/'.join(names)} = {v:.3f} N m",
        )
    _clip_to_bulk(ax, t, trial.effort, [f"joint {n}" for n in _JOINTS], "N m", 1.3 * max(limits))
    ax.set_ylabel("joint effort (N m)")
    ax.set_title(
        "Joint efforts (closing-positive resisting torque) and torque thresholds", fontsize=10
    )

    ax = axs[2]
    for b, name in enumerate(BODY_NAMES):
        fn = trial.force_normal[:, b]
        ax.plot(t, fn, color=BODY_COLORS[name], lw=1.4, ls=_BODY_STYLES[b], label=name)
    _clip_to_bulk(ax, t, trial.force_normal, BODY_NAMES, "N", 0.5 * inputs.m * inputs.g)
    ax.set_ylabel("normal force (N)")
    ax.set_title("Contact normal forces on the object, per body", fontsize=10)

    ax = axs[3]
    dt = inputs.dt
    min_w = 0.004 * max(float(t[-1]), dt)
    labels = [*BODY_NAMES, "drive 1", "drive 2"]
    n_rows = len(labels)
    for b, name in enumerate(BODY_NAMES):
        row = n_rows - 1 - b
        runs = _runs((trial.contact & (1 << b)) != 0)
        ax.broken_barh(_bar_spans(t, runs, min_w), (row - 0.35, 0.7), facecolors=BODY_COLORS[name])
    for f in range(2):
        row = 1 - f
        for code, pname in PHASES.items():
            runs = _runs(trial.phase[:, f] == code)
            if runs:
                ax.broken_barh(
                    _bar_spans(t, runs, min_w),
                    (row - 0.35, 0.7),
                    facecolors=_PHASE_COLORS[pname],
                )
    ax.set_yticks(range(n_rows), labels[::-1])
    ax.set_ylim(-0.6, n_rows - 0.4)
    ax.set_ylabel("CONTACT / drive")
    ax.set_title(
        "CONTACT state (bar = body touches the object) and drive phase per finger", fontsize=10
    )
    ax.legend(
        handles=[Patch(facecolor=c, label=f"drive: {p}") for p, c in _PHASE_COLORS.items()],
        loc="upper left",
        bbox_to_anchor=(1.005, 1.0),
        fontsize=8,
    )
    ax.set_xlabel("t (s)")
    ax.set_xlim(0.0, max(float(t[-1]), 1e-3))

    for a in axs[:3]:
        a.grid(True, lw=0.4, alpha=0.5)
        a.legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=8)
    for a in axs:
        for k in events:
            a.axvline(t[k], color="0.7", lw=0.5, ls=":", zorder=0)
    fig.suptitle(
        f"{_time_label(trial)} at t = {trial.time:.3f} s; start "
        f"({inputs.x_i * MM:.1f}, {inputs.y_i * MM:.1f}) mm; dotted: CONTACT changes",
        fontsize=11,
    )
    return _save(fig, path)
