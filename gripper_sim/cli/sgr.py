"""`gripper-sim sgr`: the successful grasp range of one hand and object (Eqs. 20-21).

Takes the same input options as `simulate` (the start position is ignored: every cell of
the grid is a start). Prints SGR, the outcome counts and the mean successful grasp time,
and writes the map (sgr_map.png, in the style of Fig. 15), a CSV of every start
(sgr_starts.csv) and summary.json into `--out` (default results/sgr), written into a
temporary directory first and moved into place when complete.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import uuid
from pathlib import Path

from ..errors import InputError
from . import simulate as _simulate

NAME = "sgr"
HELP = "Successful grasp range of a hand: grid of starts, map (PNG), CSV, summary."

__all__ = ["NAME", "HELP", "add_arguments", "run", "write_outputs"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    _simulate.add_arguments(parser)
    parser.description = (
        "Successful grasp range: every cell centre of a grid of step --grid-step (default "
        "0.0125 S) in the half-disc workspace is a start; --x/--y are ignored."
    )
    parser.set_defaults(out="results/sgr")
    parser.add_argument(
        "--grid-step",
        type=float,
        default=None,
        metavar="DELTA",
        help="grid step Delta (m, or mm with --units paper); default 0.0125 S",
    )


def write_outputs(result, out: Path, plots: bool = True) -> dict[str, str]:  # type: ignore[no-untyped-def]
    """Write map, CSV and summary of an SGRResult into `out` atomically; return the files."""
    from ..viz.maps import plot_sgr_map

    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.parent / f".{out.name}.tmp-{uuid.uuid4().hex[:8]}"
    tmp.mkdir()
    try:
        names = {"csv": "sgr_starts.csv", "summary": "summary.json"}
        result.write_csv(tmp / names["csv"])
        if plots:
            names["map"] = "sgr_map.png"
            plot_sgr_map(result, tmp / names["map"])
        files = {k: str(out / v) for k, v in names.items()}
        summary = {**result.summary(), "inputs": result.inputs.as_dict(), "files": files}
        (tmp / names["summary"]).write_text(json.dumps(summary, indent=2), encoding="utf-8")
        out.mkdir(parents=True, exist_ok=True)
        for v in names.values():
            os.replace(tmp / v, out / v)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return files


def run(args: argparse.Namespace) -> int:
    from ..analysis.sgr import compute_sgr

    inputs = _simulate.build_inputs(args)
    step = args.grid_step
    if step is not None:
        if not math.isfinite(step) or step <= 0:
            raise InputError("--grid-step", step, "must be a positive length")
        if args.units == "paper":
            step *= 1e-3
    result = compute_sgr(inputs, step)
    files = write_outputs(result, Path(args.out), plots=not args.no_plots)
    if args.json:
        print(json.dumps({**result.summary(), "files": files}))
        return 0
    c = result.counts
    mgt = result.mean_grasp_time
    print(
        f"SGR = {result.sgr:.4f}  ({c['enveloping']} enveloping, {c['non_enveloping']} "
        f"non-enveloping, {c['failed']} failed, {c['interfering']} interfering of "
        f"{result.grid.n} starts, Delta = {result.grid.step * 1e3:.2f} mm); mean grasp time "
        f"{mgt:.3f} s; {result.wall_time:.2f} s wall, "
        f"{result.steps / max(result.wall_time, 1e-9) / 1e6:.2f} M trial-steps/s"
    )
    print("wrote " + ", ".join(files.values()))
    return 0
