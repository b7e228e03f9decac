"""`gripper-sim demo`: the main job on the built-in reference hand (Table 2).

Computes the reference successful grasp range (the number and the Fig. 15-style map) on
the grid engine and simulates two single grasps with their pictures: the centred start
(0, 0.12) m and the off-centre start (0.09, 0.06) m, where the disk is pushed and rolled
up link A first. Everything goes into `--out` (default results/demo).
"""

from __future__ import annotations

import argparse
import json
import sys

from ..errors import InputError
from ..model.params import GraspInputs
from . import sgr as _sgr
from . import simulate as _simulate
from .guards import positive_number, writable_dir, write_failure

NAME = "demo"
HELP = "Main job: the reference SGR map and two single grasps with pictures."

__all__ = ["NAME", "HELP", "add_arguments", "run", "DEMO_STARTS"]

#: (directory name, x_i m, y_i m) of the single trials.
DEMO_STARTS: tuple[tuple[str, float, float], ...] = (
    ("trial_centred", 0.0, 0.12),
    ("trial_off_centre", 0.09, 0.06),
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--out",
        default="results/demo",
        metavar="DIR",
        help="output directory (default results/demo)",
    )
    parser.add_argument(
        "--grid-step",
        type=float,
        default=None,
        metavar="DELTA",
        help="SGR grid step in m (default 0.0125 S = 5 mm)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    from ..analysis.sgr import compute_sgr, grid_starts
    from ..model.engine import simulate

    inputs = GraspInputs()
    step = positive_number("--grid-step", args.grid_step)
    try:  # a step the grid refuses is named before any work
        grid_starts(inputs, step)
    except InputError as exc:
        raise InputError("--grid-step", args.grid_step, exc.allowed) from None
    out = writable_dir(args.out)
    result = compute_sgr(
        inputs,
        step,
        on_plan=lambda p: print(f"demo: SGR grid of {p.line()}", file=sys.stderr, flush=True),
        progress=None,
    )
    files: dict[str, object] = {}
    trials: dict[str, object] = {}
    try:
        files["sgr"] = _sgr.write_outputs(result, out / "sgr")
        for name, x, y in DEMO_STARTS:
            trial = simulate(inputs, x_i=x, y_i=y)
            files[name] = _simulate.write_trial_outputs(trial, out / name, plots=True)
            trials[name] = {"start": [x, y], "line": _simulate.outcome_line(trial)}
        summary = {**result.summary(), "trials": trials, "files": files}
        text = json.dumps(summary, indent=2) + "\n"
        (out / "summary.json").write_text(text, encoding="utf-8")
    except OSError as exc:
        done = ", ".join(files) or "nothing"
        raise write_failure(out, exc, f"complete so far: {done}") from None
    if args.json:
        print(json.dumps(summary))
        return 0
    c = result.counts
    print(
        f"reference hand (Table 2): SGR = {result.sgr:.4f} (paper: 0.105); "
        f"{c['enveloping']} enveloping of {result.grid.n} starts, "
        f"{c['interfering']} interfering; mean grasp time {result.mean_grasp_time:.3f} s; "
        f"grid {result.wall_time:.2f} s wall"
    )
    for name, x, y in DEMO_STARTS:
        print(f"start ({x:g}, {y:g}) m: {trials[name]['line']}")  # type: ignore[index]
    print(f"pictures and data in {out}/ (sgr/sgr_map.png, trial_*/trajectory.png, ...)")
    return 0
