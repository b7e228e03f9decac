"""A finished sweep's outputs: CSV table, SGR profiles and heat maps."""

from __future__ import annotations

import csv
import itertools
import math
import os
import re
from pathlib import Path

import numpy as np

from .quantities import Quantity, display_unit, from_si, quantity
from .runner import SweepResult, write_json_atomic

__all__ = [
    "write_outputs",
]


# --------------------------------------------------------------------------- outputs
def _profile(result: SweepResult, name: str) -> tuple[list[float], list[float], list[float]]:
    """For each value of axis `name`: the highest SGR over the other axes, and its time."""
    axis = next(a for a in result.spec.axes if a.name == name)
    vals: list[float] = []
    sgr: list[float] = []
    tt: list[float] = []
    for v in sorted(x for x in axis.values if isinstance(x, float)):
        rows = [r for r in result.results if r.point.value(name) == v]
        best = max(rows, key=lambda r: (r.sgr, -r.point.index))
        vals.append(v)
        sgr.append(best.sgr)
        tt.append(best.mean_grasp_time)
    return vals, sgr, tt


def _heat_map(result: SweepResult, a: str, b: str, path: Path, units: str) -> Path:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    qa, qb = quantity(a), quantity(b)
    ax_a = sorted(
        v for v in next(x for x in result.spec.axes if x.name == a).values if isinstance(v, float)
    )
    ax_b = sorted(
        v for v in next(x for x in result.spec.axes if x.name == b).values if isinstance(v, float)
    )
    grid = np.full((len(ax_b), len(ax_a)), np.nan)
    for r in result.results:
        va, vb = r.point.value(a), r.point.value(b)
        if isinstance(va, float) and isinstance(vb, float):
            i, j = ax_b.index(vb), ax_a.index(va)
            grid[i, j] = r.sgr if math.isnan(grid[i, j]) else max(grid[i, j], r.sgr)
    fig = Figure(figsize=(7.0, 5.0))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis", interpolation="nearest")
    fig.colorbar(
        im, ax=ax, label="SGR" + (" (max over the other axes)" if len(result.spec.axes) > 2 else "")
    )
    i, j = (int(k) for k in np.unravel_index(int(np.nanargmax(grid)), grid.shape))
    ax.plot(
        [j],
        [i],
        marker="*",
        ms=16,
        color="#c92a2a",
        mec="white",
        label=f"peak SGR {grid[i, j]:.4f}",
    )

    def ticks(vals: list[float], q: Quantity) -> list[str]:
        return [f"{from_si(q, v, units):.4g}" for v in vals]

    step_a = max(1, len(ax_a) // 12)
    step_b = max(1, len(ax_b) // 12)
    ax.set_xticks(range(0, len(ax_a), step_a), ticks(ax_a, qa)[::step_a], rotation=45)
    ax.set_yticks(range(0, len(ax_b), step_b), ticks(ax_b, qb)[::step_b])
    ua, ub = display_unit(qa, units), display_unit(qb, units)
    ax.set_xlabel(a + (f" [{ua}]" if ua else ""))
    ax.set_ylabel(b + (f" [{ub}]" if ub else ""))
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(f"SGR over {a} x {b}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return path


def _csv(result: SweepResult, path: Path) -> Path:
    names = [a.name for a in result.spec.axes]
    heads = []
    for n in names:
        u = display_unit(quantity(n), "si")
        heads.append(f"{n} [{u}]" if u else n)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with tmp.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(
            [
                "index",
                *heads,
                "sgr",
                "mean_grasp_time_s",
                "enveloping",
                "non_enveloping",
                "failed",
                "interfering",
                "n_starts",
                "grid_step_m",
                "reused",
                "key",
            ]
        )
        for r in result.results:
            c = r.counts
            mgt = r.mean_grasp_time
            w.writerow(
                [
                    r.point.index,
                    *[("" if r.point.value(n) is None else r.point.value(n)) for n in names],
                    repr(r.sgr),
                    "" if math.isnan(mgt) else repr(mgt),
                    c.get("enveloping", 0),
                    c.get("non_enveloping", 0),
                    c.get("failed", 0),
                    c.get("interfering", 0),
                    r.summary.get("n_starts"),
                    repr(r.point.grid_step),
                    int(r.reused),
                    r.point.key,
                ]
            )
    os.replace(tmp, path)
    return path


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]", "_", name)


def write_outputs(
    result: SweepResult, out: str | Path, *, plots: bool = True, units: str = "si"
) -> dict[str, str]:
    """sweep.csv, summary.json and the plots into `out`; returns name -> path.

    sweep_<name>.png per numeric axis: SGR and mean grasp time against it; with several
    axes, the highest SGR over the other axes at each value (the "peak SGR" of Fig. 12)
    and the time of that point. heatmap_<a>_<b>.png per pair of numeric axes.
    """
    from ...viz.maps import plot_sweep

    directory = Path(out)
    files: dict[str, str] = {"csv": str(_csv(result, directory / "sweep.csv"))}
    if plots:
        numeric = [a.name for a in result.spec.axes if a.numeric]
        for n in numeric:
            q = quantity(n)
            vals, sgr, tt = _profile(result, n)
            shown = [float(from_si(q, v, units)) for v in vals]  # type: ignore[arg-type]
            u = display_unit(q, units)
            p = directory / f".sweep_{_safe(n)}.png.tmp-{os.getpid()}.png"
            plot_sweep(n, shown, sgr, tt, p, unit=f" {u}" if u else "")
            final = directory / f"sweep_{_safe(n)}.png"
            os.replace(p, final)
            files[f"sweep_{n}"] = str(final)
        for a, b in itertools.combinations(numeric, 2):
            p = directory / f".heatmap.tmp-{os.getpid()}.png"
            _heat_map(result, a, b, p, units)
            final = directory / f"heatmap_{_safe(a)}_{_safe(b)}.png"
            os.replace(p, final)
            files[f"heatmap_{a}_{b}"] = str(final)
    files["summary"] = str(directory / "summary.json")
    write_json_atomic(directory / "summary.json", {**result.summary(), "files": files})
    return files
