"""An optimisation run's outputs: the evaluations plot, CSV and JSON."""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path
from typing import Any

from ..sweep import (
    display_unit,
    from_si,
    quantity,
    write_json_atomic,
)
from .settings import Evaluation, OptimizeResult

__all__ = ["plot_evaluations", "write_outputs"]


# --------------------------------------------------------------------------- outputs
def plot_evaluations(result: OptimizeResult, path: str | Path, units: str = "si") -> Path:
    """Every evaluated point (exploration and refinement) and the optimum."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.5, 4.8))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    bds = result.bounds
    qa = quantity(bds[0].name)

    def x(e: Evaluation, name: str) -> float:
        return float(from_si(quantity(name), e.value(name), units))  # type: ignore[arg-type]

    coarse = [e for e in result.evaluations if not e.fine]
    fine = [e for e in result.evaluations if e.fine]
    best = result.best
    ua = display_unit(qa, units)
    if len(bds) == 1:
        n = bds[0].name
        if coarse:
            ax.plot(
                [x(e, n) for e in coarse],
                [e.sgr for e in coarse],
                "s",
                mfc="none",
                color="#7f7f7f",
                label=f"explore, grid step {coarse[0].grid_step * 1e3:.1f} mm",
            )
        fs = sorted(fine, key=lambda e: e.value(n))
        ax.plot(
            [x(e, n) for e in fs],
            [e.sgr for e in fs],
            "o",
            color="#2b8a3e",
            label=f"grid step {best.grid_step * 1e3:.1f} mm",
        )
        ax.plot(
            [x(best, n)],
            [best.sgr],
            "*",
            ms=16,
            color="#c92a2a",
            zorder=5,
            label=f"optimum SGR {best.sgr:.4f} at {n} = {x(best, n):.4g}",
        )
        ax.set_ylabel("SGR")
    else:
        na, nb = bds[0].name, bds[1].name
        ub = display_unit(quantity(nb), units)
        allv = [e.sgr for e in result.evaluations]
        kw: dict[str, Any] = {"cmap": "viridis", "vmin": min(allv), "vmax": max(allv) or 1.0}
        if coarse:
            ax.scatter(
                [x(e, na) for e in coarse],
                [x(e, nb) for e in coarse],
                c=[e.sgr for e in coarse],
                marker="s",
                s=60,
                alpha=0.5,
                **kw,
                label=f"explore, grid step {coarse[0].grid_step * 1e3:.1f} mm",
            )
        sc = ax.scatter(
            [x(e, na) for e in fine],
            [x(e, nb) for e in fine],
            c=[e.sgr for e in fine],
            marker="o",
            s=22,
            edgecolors="black",
            linewidths=0.4,
            **kw,
            label=f"grid step {best.grid_step * 1e3:.1f} mm",
        )
        fig.colorbar(sc, ax=ax, label="SGR")
        ax.plot(
            [x(best, na)],
            [x(best, nb)],
            "*",
            ms=18,
            color="#c92a2a",
            mec="white",
            label=f"optimum SGR {best.sgr:.4f}",
        )
        ax.set_ylabel(nb + (f" [{ub}]" if ub else ""))
        if len(bds) > 2:
            ax.set_title(f"first two of {len(bds)} inputs shown", fontsize=9)
    ax.set_xlabel(bds[0].name + (f" [{ua}]" if ua else ""))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=120)
    return out


def write_outputs(
    result: OptimizeResult, out: str | Path, *, plots: bool = True, units: str = "si"
) -> dict[str, str]:
    """evaluations.csv, evaluations.png (unless plots=False) and summary.json in `out`."""
    directory = Path(out)
    directory.mkdir(parents=True, exist_ok=True)
    names = [b.name for b in result.bounds]
    heads = []
    for n in names:
        u = display_unit(quantity(n), "si")
        heads.append(f"{n} [{u}]" if u else n)
    csv_path = directory / "evaluations.csv"
    tmp = directory / f".evaluations.csv.tmp-{os.getpid()}"
    with tmp.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(
            [
                "order",
                "stage",
                "fine",
                *heads,
                "grid_step_m",
                "sgr",
                "mean_grasp_time_s",
                "enveloping",
                "n_starts",
                "reused",
                "key",
            ]
        )
        for i, e in enumerate(result.evaluations):
            w.writerow(
                [
                    i,
                    e.stage,
                    int(e.fine),
                    *[repr(e.value(n)) for n in names],
                    repr(e.grid_step),
                    repr(e.sgr),
                    "" if math.isnan(e.mean_grasp_time) else repr(e.mean_grasp_time),
                    e.counts.get("enveloping", 0),
                    e.n_starts,
                    int(e.reused),
                    e.key,
                ]
            )
    os.replace(tmp, csv_path)
    files = {"csv": str(csv_path)}
    if plots:
        png = directory / f".evaluations.png.tmp-{os.getpid()}.png"
        plot_evaluations(result, png, units)
        final = directory / "evaluations.png"
        os.replace(png, final)
        files["plot"] = str(final)
    files["summary"] = str(directory / "summary.json")
    write_json_atomic(directory / "summary.json", {**result.summary(), "files": files})
    return files
