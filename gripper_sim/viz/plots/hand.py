"""The hand and disk drawn to scale (capsule links, contact forces) and the drawing limits."""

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
from matplotlib.patches import Circle, FancyArrowPatch, Polygon

from ...core.geometry import (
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
from ...errors import InputError
from ...model.engine import PHASES, contact_bodies, pack_params
from ...model.params import BODY_NAMES, GraspInputs

__all__ = [
    "DPI",
    "BODY_COLORS",
    "bar_outline",
    "body_outline",
    "capsule_outline",
    "draw_hand",
    "drawing_limits",
]

if TYPE_CHECKING:
    from ...model.engine import Trial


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
        raise InputError("q", qa.shape, "must hold the 4 joint coordinates q_A..q_D (shape (4,))")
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


def _force_scale(fmax: float, span_mm: float) -> float:
    """mm per N so that the largest force is drawn about 0.15 S long (a round number)."""
    if not fmax > 0.0:
        return 10.0
    return _nice_floor(0.15 * span_mm / fmax)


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
                raise InputError("forces", fa.shape, "must have shape (5,) or (5, 2)")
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
