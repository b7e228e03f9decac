"""Pictures of one grasp: the hand and disk to scale, the object's trajectory, snapshots at
every contact event, and the joint/contact time series.

Every drawing is in frame `palm` in millimetres (the paper's user units), angles in
degrees. Bodies are drawn in their real shapes (MODEL-NOTES item 3): each link is the
capsule of its joint-to-tip segment with radius E (so it is 2E thick), the palm is the
capsule of radius P_O between the lower joints. Force arrows show the force *on the
object* (normal plus tangential), drawn from the contact point on the disk's rim.

Only matplotlib's object API is used (a `Figure` on an Agg canvas): nothing touches pyplot
or the global rcParams, so plotting from a library or a thread leaves no state behind.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle, FancyArrowPatch, Patch, Polygon

from ..core.geometry import (
    CT_NX,
    CT_NY,
    CT_PX,
    CT_PY,
    SEG_AX,
    SEG_AY,
    SEG_BX,
    SEG_BY,
    SEG_RAD,
    body_segments,
    disk_contacts,
)
from ..model.engine import PHASES, contact_bodies, pack_params
from ..model.params import BODY_NAMES, GraspInputs

if TYPE_CHECKING:
    from ..model.engine import Trial

__all__ = [
    "DPI",
    "BODY_COLORS",
    "capsule_outline",
    "draw_hand",
    "drawing_limits",
    "snapshot_rows",
    "plot_trajectory",
    "plot_snapshots",
    "plot_time_series",
]

FloatArray = npt.NDArray[np.float64]

DPI = 120
MM = 1.0e3  # m -> mm

#: One colour per CONTACT body (finger 1 blue, finger 2 orange, palm grey); the same in
#: every picture.
BODY_COLORS: dict[str, str] = {
    "A": "#2b6cb0",
    "B": "#c05621",
    "C": "#63a4e0",
    "D": "#ed9a5a",
    "palm": "#6b6b6b",
}
_EDGE = "#222222"
_DISK_FACE = "#c6e8c0"
_DISK_EDGE = "#2f6b2a"
_FORCE = "#c21818"
_JOINT_COLORS = ("#2b6cb0", "#c05621", "#63a4e0", "#ed9a5a")  # A, B, C, D
_PHASE_COLORS = {"lower": "#cbc9e2", "upper": "#6a51a3", "off": "#d9d9d9"}
_JOINTS = ("A", "B", "C", "D")
# finger 2 dashed, so that the two fingers of a symmetric grasp stay visible on top of each other
_JOINT_STYLES = ("-", (0, (4, 2)), "-", (0, (4, 2)))
_BODY_STYLES = ("-", (0, (4, 2)), "-", (0, (4, 2)), "-")


# --------------------------------------------------------------------------- helpers
def _new_figure(width: float, height: float) -> Figure:
    """A Figure on its own Agg canvas (no pyplot), constrained layout."""
    fig = Figure(figsize=(width, height), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path: str | Path) -> Path:
    p = Path(path)
    fig.savefig(p, dpi=DPI, format="png")
    return p


def _nice_floor(v: float) -> float:
    """Largest of 1, 2, 5 x 10^k not above v (v > 0)."""
    k = math.floor(math.log10(v))
    base = 10.0**k
    for m in (5.0, 2.0, 1.0):
        if m * base <= v * (1.0 + 1e-12):
            return m * base
    return base  # pragma: no cover


def _mask_of(contacts: int | Iterable[str] | None) -> int:
    if contacts is None:
        return 0
    if isinstance(contacts, int | np.integer):
        return int(contacts)
    mask = 0
    for name in contacts:
        mask |= 1 << BODY_NAMES.index(name)
    return mask


def _bodies_label(mask: int) -> str:
    names = contact_bodies(mask)
    return "+".join(names) if names else "none"


def _segments(inputs: GraspInputs, q: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    prm = pack_params(inputs)
    qa = np.ascontiguousarray(q, dtype=np.float64)
    if qa.shape != (4,):
        raise ValueError(f"q must hold the 4 joint coordinates, got shape {qa.shape}")
    seg = np.zeros((5, 5))
    body_segments(prm, qa, seg)
    return prm, seg


def capsule_outline(
    a: Sequence[float], b: Sequence[float], radius: float, n_arc: int = 25
) -> FloatArray:
    """Closed outline (m x 2) of the capsule swept by a disc of `radius` along a-b."""
    ax_, ay = float(a[0]), float(a[1])
    bx, by = float(b[0]), float(b[1])
    phi = math.atan2(by - ay, bx - ax_) if (bx, by) != (ax_, ay) else 0.0
    t_b = np.linspace(phi - 0.5 * math.pi, phi + 0.5 * math.pi, n_arc)
    t_a = np.linspace(phi + 0.5 * math.pi, phi + 1.5 * math.pi, n_arc)
    pts_b = np.column_stack([bx + radius * np.cos(t_b), by + radius * np.sin(t_b)])
    pts_a = np.column_stack([ax_ + radius * np.cos(t_a), ay + radius * np.sin(t_a)])
    return np.vstack([pts_b, pts_a])


def _force_scale(fmax: float, span_mm: float) -> float:
    """mm per N so that the largest force is drawn about 0.15 S long (a round number)."""
    if not fmax > 0.0:
        return 10.0
    return _nice_floor(0.15 * span_mm / fmax)


def bar_outline(a: Sequence[float], b: Sequence[float], half: float) -> FloatArray:
    """Closed outline (4 x 2) of the flat-ended bar of half thickness `half` along a-b."""
    ax_, ay = float(a[0]), float(a[1])
    bx, by = float(b[0]), float(b[1])
    length = math.hypot(bx - ax_, by - ay)
    nx, ny = (-(by - ay) / length * half, (bx - ax_) / length * half) if length else (0.0, half)
    return np.array(
        [[ax_ - nx, ay - ny], [bx - nx, by - ny], [bx + nx, by + ny], [ax_ + nx, ay + ny]]
    )


def body_outline(inputs: GraspInputs, seg: FloatArray, b: int, scale: float = 1.0) -> FloatArray:
    """Outline of body b (0-3 the links A-D, 4 the palm) at the pose `seg`, times `scale`:
    a capsule, or a flat-ended bar for a link of the `square` end shape."""
    a_pt = (seg[b, SEG_AX] * scale, seg[b, SEG_AY] * scale)
    b_pt = (seg[b, SEG_BX] * scale, seg[b, SEG_BY] * scale)
    shape = inputs.end_shape_lower if b in (0, 1) else inputs.end_shape_upper
    if b != 4 and shape == "square":
        return bar_outline(a_pt, b_pt, seg[b, SEG_RAD] * scale)
    return capsule_outline(a_pt, b_pt, seg[b, SEG_RAD] * scale)


# --------------------------------------------------------------------------- the hand
def draw_hand(
    ax: Axes,
    inputs: GraspInputs,
    q: npt.ArrayLike,
    x: float,
    y: float,
    theta: float,
    contacts: int | Iterable[str] | None = None,
    forces: npt.ArrayLike | None = None,
    *,
    alpha: float = 1.0,
    force_scale: float | None = None,
    scale_note: bool = True,
    workspace: bool = True,
    zorder: float = 2.0,
) -> dict[str, Any]:
    """Draw the hand at joint coordinates `q` (closing, rad) and the disk at (x, y) (m),
    turned by `theta` (rad), into `ax`, in mm.

    `contacts`: a CONTACT mask or body names; their contact points on the rim are marked.
    `forces`: per body (A, B, C, D, palm) the normal force (shape (5,)) or the normal and
    tangential force (shape (5, 2), tangential along t = z x n), N, on the object; each
    non-zero one is drawn as an arrow from its contact point, `force_scale` mm per N
    (default: a round number making the largest about 0.15 S long), with a note of the
    scale in the lower left corner when `scale_note`. `alpha` fades the whole drawing.
    Returns the artists by name: the bodies "A".."palm" (capsule polygons), "axes" (link
    centre lines), "joints", "disk", "disk_radius", "workspace", "contact_points",
    "forces" (list of arrows), "force_vectors" (body -> (x, y, dx, dy) of its arrow, mm),
    "force_scale" (mm per N or None).
    """
    prm, seg = _segments(inputs, q)
    out: dict[str, Any] = {}
    if workspace:
        r = inputs.workspace_radius * MM
        phi = np.linspace(0.0, math.pi, 181)
        xs = np.concatenate([r * np.cos(phi), [r]])
        ys = np.concatenate([r * np.sin(phi), [0.0]])
        (out["workspace"],) = ax.plot(
            xs, ys, color="0.55", lw=0.8, ls="--", alpha=alpha, zorder=zorder - 1.5
        )
    # bodies: palm first, then the links
    axes_lines = []
    for b in (4, 0, 1, 2, 3):
        name = BODY_NAMES[b]
        a_pt = (seg[b, SEG_AX] * MM, seg[b, SEG_AY] * MM)
        b_pt = (seg[b, SEG_BX] * MM, seg[b, SEG_BY] * MM)
        poly = Polygon(
            body_outline(inputs, seg, b, MM),
            closed=True,
            facecolor=BODY_COLORS[name],
            edgecolor=_EDGE,
            lw=0.7,
            alpha=alpha * (0.85 if name != "palm" else 0.75),
            zorder=zorder + (0.1 if name != "palm" else 0.0),
        )
        poly.set_gid(f"body:{name}")
        ax.add_patch(poly)
        out[name] = poly
        if name != "palm":
            (line,) = ax.plot(
                [a_pt[0], b_pt[0]],
                [a_pt[1], b_pt[1]],
                color=_EDGE,
                lw=0.6,
                alpha=alpha,
                zorder=zorder + 0.3,
            )
            axes_lines.append(line)
    out["axes"] = axes_lines
    # joints: lower joints A, B at the palm; upper joints at the lower links' tips
    jx = [seg[k, SEG_AX] * MM for k in (0, 1, 2, 3)]
    jy = [seg[k, SEG_AY] * MM for k in (0, 1, 2, 3)]
    (out["joints"],) = ax.plot(
        jx,
        jy,
        ls="none",
        marker="o",
        ms=3.5,
        mfc="white",
        mec=_EDGE,
        mew=0.8,
        alpha=alpha,
        zorder=zorder + 0.5,
    )
    # the disk, with a radius line that turns with it
    cx, cy, rad = x * MM, y * MM, inputs.R * MM
    disk = Circle(
        (cx, cy),
        rad,
        facecolor=_DISK_FACE,
        edgecolor=_DISK_EDGE,
        lw=1.0,
        alpha=alpha,
        zorder=zorder - 0.5,
    )
    disk.set_gid("disk")
    ax.add_patch(disk)
    out["disk"] = disk
    (out["disk_radius"],) = ax.plot(
        [cx, cx + rad * math.cos(theta)],
        [cy, cy + rad * math.sin(theta)],
        color=_DISK_EDGE,
        lw=1.2,
        marker="o",
        markevery=[0],
        ms=2.5,
        alpha=alpha,
        zorder=zorder - 0.4,
    )
    # contacts and forces
    mask = _mask_of(contacts)
    arrows: list[FancyArrowPatch] = []
    vectors: dict[str, tuple[float, float, float, float]] = {}
    out["contact_points"] = None
    out["force_scale"] = None
    fa = None if forces is None else np.asarray(forces, dtype=np.float64)
    if mask or fa is not None:
        ct = np.zeros((5, 6))
        disk_contacts(prm, seg, float(x), float(y), ct)
        pts = [b for b in range(5) if mask & (1 << b)]
        if pts:
            (out["contact_points"],) = ax.plot(
                [ct[b, CT_PX] * MM for b in pts],
                [ct[b, CT_PY] * MM for b in pts],
                ls="none",
                marker="o",
                ms=4.0,
                mfc=_FORCE,
                mec="white",
                mew=0.6,
                alpha=alpha,
                zorder=zorder + 1.0,
            )
        if fa is not None:
            if fa.shape == (5,):
                fa = np.column_stack([fa, np.zeros(5)])
            if fa.shape != (5, 2):
                raise ValueError(f"forces must have shape (5,) or (5, 2), got {fa.shape}")
            mag = np.hypot(fa[:, 0], fa[:, 1])
            scale = force_scale
            if scale is None:
                scale = _force_scale(float(mag.max()), inputs.S * MM)
            out["force_scale"] = scale
            for b in range(5):
                if not mag[b] > 1e-9:
                    continue
                nx, ny = ct[b, CT_NX], ct[b, CT_NY]
                fx = fa[b, 0] * nx - fa[b, 1] * ny
                fy = fa[b, 0] * ny + fa[b, 1] * nx
                px, py = ct[b, CT_PX] * MM, ct[b, CT_PY] * MM
                arrow = FancyArrowPatch(
                    (px, py),
                    (px + fx * scale, py + fy * scale),
                    arrowstyle="-|>",
                    mutation_scale=9,
                    color=_FORCE,
                    lw=1.3,
                    alpha=alpha,
                    zorder=zorder + 1.2,
                    shrinkA=0.0,
                    shrinkB=0.0,
                )
                arrow.set_gid(f"force:{BODY_NAMES[b]}")
                ax.add_patch(arrow)
                arrows.append(arrow)
                vectors[BODY_NAMES[b]] = (px, py, fx * scale, fy * scale)
            if scale_note and arrows:
                ax.text(
                    0.015,
                    0.975,
                    f"force arrows: {scale:g} mm per N\n(largest {float(mag.max()):.3g} N)",
                    transform=ax.transAxes,
                    fontsize=7.5,
                    color=_FORCE,
                    ha="left",
                    va="top",
                    bbox={"boxstyle": "round,pad=0.25", "fc": "white", "ec": "none", "alpha": 0.8},
                    zorder=zorder + 2.0,
                )
    out["forces"] = arrows
    out["force_vectors"] = vectors
    ax.set_aspect("equal", adjustable="datalim")
    return out


def _drawing_limits(
    inputs: GraspInputs,
    qs: Iterable[npt.ArrayLike],
    disks: Iterable[tuple[float, float]] = (),
) -> tuple[float, float, float, float]:
    """(x0, x1, y0, y1) in mm holding the workspace, every drawn hand pose (q) and every
    drawn disk (centre in m)."""
    r = inputs.workspace_radius * MM
    x0, x1, y0, y1 = -r, r, 0.0, r
    rd = inputs.R * MM
    for cx, cy in disks:
        x0, x1 = min(x0, cx * MM - rd), max(x1, cx * MM + rd)
        y0, y1 = min(y0, cy * MM - rd), max(y1, cy * MM + rd)
    for q in qs:
        _, seg = _segments(inputs, q)
        rad = seg[:, SEG_RAD] * MM
        xs = np.concatenate([seg[:, SEG_AX], seg[:, SEG_BX]]) * MM
        ys = np.concatenate([seg[:, SEG_AY], seg[:, SEG_BY]]) * MM
        rr = np.concatenate([rad, rad])
        x0, x1 = min(x0, float((xs - rr).min())), max(x1, float((xs + rr).max()))
        y0, y1 = min(y0, float((ys - rr).min())), max(y1, float((ys + rr).max()))
    pad = 0.025 * (x1 - x0)
    return x0 - pad, x1 + pad, y0 - pad, y1 + pad


def drawing_limits(
    inputs: GraspInputs,
    qs: Iterable[npt.ArrayLike],
    disks: Iterable[tuple[float, float]] = (),
) -> tuple[float, float, float, float]:
    """Axis limits (mm) that hold the workspace and the given hand poses and disks."""
    return _drawing_limits(inputs, qs, disks)


def _phase_label(trial: Trial, k: int) -> str:
    return f"{PHASES[int(trial.phase[k, 0])]} / {PHASES[int(trial.phase[k, 1])]}"


def _event_rows(trial: Trial) -> list[int]:
    """Rows where the CONTACT state changes (row k differs from row k - 1)."""
    c = trial.contact
    return [int(k) for k in np.flatnonzero(c[1:] != c[:-1]) + 1]


def _time_label(trial: Trial) -> str:
    return f"{trial.outcome}" + (f" ({trial.reason})" if trial.reason else "")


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
