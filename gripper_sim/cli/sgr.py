"""`gripper-sim sgr`: the successful grasp range of one hand and object (Eqs. 20-21).

Takes the same input options as `simulate` (the start position is ignored: every cell of
the grid is a start). Prints SGR, the outcome counts and the mean successful grasp time,
and writes the map (sgr_map.png, in the style of Fig. 15), a CSV of every start
(sgr_starts.csv) and summary.json into `--out` (default results/sgr), written into a
temporary directory first and moved into place when complete. `--out` is checked
before the grid runs.

On stderr: the grid's size at once, then an estimate timed on a random sample of its
starts, and a tqdm bar on a terminal. Ctrl-C stops within about a chunk (0.2 s) with exit
status 130; the finished starts are written to sgr_starts.partial.csv when there are at
most PARTIAL_MAX of them.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import uuid
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import InputError
from ..model.params import GraspInputs
from . import emit
from . import simulate as _simulate
from .guards import positive_number, writable_dir, write_failure

if TYPE_CHECKING:
    from ..analysis.sgr import GridInterrupted

NAME = "sgr"
HELP = "Successful grasp range of a hand: grid of starts, map (PNG), CSV, summary."

__all__ = ["NAME", "HELP", "add_arguments", "run", "write_outputs", "grid_step"]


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


PARTIAL_CSV = "sgr_starts.partial.csv"
#: Finished starts kept on Ctrl-C only up to this many (a CSV of them takes < 0.5 s).
PARTIAL_MAX = 50_000


def grid_step(args: argparse.Namespace, flag: str = "--grid-step") -> float | None:
    """--grid-step in m (None: the default 0.0125 S)."""
    step = positive_number(flag, args.grid_step)
    if step is not None and args.units == "paper":
        step *= 1e-3
    return step


def _keep_partial(stop: GridInterrupted, inputs: GraspInputs, out: Path) -> str:
    """Write the finished starts of an interrupted grid (when cheap); what was kept."""
    import numpy as np

    from ..analysis.sgr import GridSpec, SGRResult

    done = int(stop.done.sum())
    if done == 0:
        return "no start had finished"
    if done > PARTIAL_MAX:
        return f"{done:,} of {stop.grid.n:,} starts had finished (not written: too many)"
    k = np.flatnonzero(stop.done)
    rows = stop.out[k]
    grid = GridSpec(stop.grid.step, stop.grid.x[k], stop.grid.y[k])
    part = SGRResult(
        inputs=inputs,
        grid=grid,
        outcome=rows[:, 0].astype(np.int64),
        reason=rows[:, 1].astype(np.int64),
        time=rows[:, 2].copy(),
        final=rows[:, 4:7].copy(),
        contact=rows[:, 7].astype(np.int64),
        wall_time=0.0,
        steps=int(rows[:, 3].sum()),
    )
    try:
        out.mkdir(parents=True, exist_ok=True)
        part.write_csv(out / PARTIAL_CSV)
    except OSError as exc:
        return f"{done:,} starts had finished; writing them failed ({exc.strerror})"
    return f"the {done:,} finished of {stop.grid.n:,} starts are in {out / PARTIAL_CSV}"


def run(args: argparse.Namespace) -> int:
    from ..analysis.sgr import GridInterrupted, compute_sgr, grid_starts

    inputs = _simulate.build_inputs(args)
    step = grid_step(args)
    try:  # the step is checked before anything is written
        n = grid_starts(inputs, step).n
    except InputError as exc:
        raise InputError("--grid-step", args.grid_step, exc.allowed) from None
    out = writable_dir(args.out)
    print(f"sgr: {n:,} starts ...", file=sys.stderr, flush=True)
    try:
        result = compute_sgr(
            inputs,
            step,
            on_plan=lambda plan: print(f"sgr: {plan.line()}", file=sys.stderr, flush=True),
            progress=None,
        )
    except GridInterrupted as stop:
        print(f"gripper-sim sgr: {_keep_partial(stop, inputs, out)}", file=sys.stderr)
        raise
    try:
        files = write_outputs(result, out, plots=not args.no_plots)
    except OSError as exc:
        raise write_failure(out, exc, "its earlier files, if any, are unchanged") from None
    if args.json:
        emit([json.dumps({**result.summary(), "files": files})])
        return 0
    c = result.counts
    mgt = result.mean_grasp_time
    emit(
        [
            f"SGR = {result.sgr:.4f}  ({c['enveloping']} enveloping, {c['non_enveloping']} "
            f"non-enveloping, {c['failed']} failed, {c['interfering']} interfering of "
            f"{result.grid.n} starts, Delta = {result.grid.step * 1e3:.2f} mm); mean grasp "
            f"time {mgt:.3f} s; {result.wall_time:.2f} s wall, "
            f"{result.steps / max(result.wall_time, 1e-9) / 1e6:.2f} M trial-steps/s",
            "wrote " + ", ".join(files.values()),
        ]
    )
    return 0
