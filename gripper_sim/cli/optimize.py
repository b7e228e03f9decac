"""`gripper-sim optimize`: the inputs that maximise SGR, and design guidelines from the data.

Example: `gripper-sim optimize --vary L_r=0.5:1.0 --vary E_over_S=0:0.06 --grid-step 0.01`.
`--vary NAME=LO:HI` (repeatable) takes the names `gripper-sim sweep --param` takes (see
`gripper-sim sweep --list-params`); the base hand and object come from the shared input
flags. The search (gripper_sim.analysis.optimize) explores an evenly spaced lattice at a coarse
grid step (`--coarse-step`, default 2 x `--grid-step` but at most 0.05 S), then refines
around the best `--seeds` points at the requested step until the spacing is `--xtol` x
each range.

Output in `--out` (default results/optimize): points.jsonl (every evaluation, reused by a
rerun), evaluations.csv, evaluations.png (unless --no-plots) and summary.json. stdout: the
optimum, the number of grid evaluations and the design guidelines, or with --json one
JSON object. stderr: before the work, the lattice's size and a bound on the refinement
evaluations; after the first evaluation computed, the estimate of the rest (cli.estimate,
as for `sweep`).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

from ..analysis.optimize import (
    OptimizeSettings,
    OptimizeStart,
    design_guidelines,
    optimize,
    parse_bound,
    write_outputs,
)
from ..analysis.sweep import evaluator_for
from ..errors import InputError
from . import simulate as _simulate
from .estimate import Estimate, Stage
from .guards import positive_int, writable_dir, write_failure
from .sweep import add_scale_out_arguments, grid_step_si

NAME = "optimize"
HELP = "Find the inputs that maximise SGR (coarse-to-fine lattice search); design guidelines."

__all__ = ["NAME", "HELP", "add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    _simulate.add_arguments(parser)
    parser.description = HELP + " The start position flags (--x, --y) are ignored."
    parser.epilog = (
        "Output in DIR: points.jsonl, evaluations.csv, evaluations.png, summary.json. "
        "Names as for `gripper-sim sweep --list-params`."
    )
    parser.set_defaults(out="results/optimize")
    g = parser.add_argument_group("optimisation")
    g.add_argument(
        "--vary",
        action="append",
        default=[],
        metavar="NAME=LO:HI",
        help="an input to optimise over and its range (repeatable), e.g. --vary L_r=0.5:1.0",
    )
    g.add_argument(
        "--coarse-step",
        type=float,
        default=None,
        metavar="DELTA",
        help="grid step of the exploration lattice (default 2 x --grid-step, at most 0.05 S)",
    )
    g.add_argument(
        "--explore",
        type=int,
        default=None,
        metavar="N",
        help="exploration points per input (default 21 for one input, 9 for two, 5, 4)",
    )
    g.add_argument(
        "--seeds",
        type=int,
        default=2,
        metavar="K",
        help="best exploration points refined (default 2)",
    )
    g.add_argument(
        "--xtol",
        type=float,
        default=0.01,
        metavar="FRACTION",
        help="final spacing as a fraction of each range (default 0.01)",
    )
    g.add_argument(
        "--resume",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="reuse the evaluations stored in DIR/points.jsonl (default on)",
    )
    add_scale_out_arguments(parser)


def run(args: argparse.Namespace) -> int:
    if not args.vary:
        raise InputError("--vary", None, "give at least one NAME=LO:HI to optimise over")
    base = _simulate.build_inputs(args)
    bounds = [parse_bound(t, args.units) for t in args.vary]
    settings = OptimizeSettings(
        grid_step=grid_step_si(args.grid_step, args.units),
        coarse_step=grid_step_si(args.coarse_step, args.units, "--coarse-step"),
        explore=args.explore,
        seeds=args.seeds,
        xtol=args.xtol,
    )
    settings.check()
    positive_int("--task-threads", args.task_threads)
    out = writable_dir(args.out)
    evaluator = evaluator_for(args.scheduler, args.task_threads)

    estimate = Estimate("optimize", "evaluation")

    def started(s: OptimizeStart) -> None:
        stored = (
            f"; {s.stored} stored evaluations in {out} (those that match are reused)"
            if s.stored
            else ""
        )
        if s.stale:
            stored += (
                f"; {s.stale} stored evaluations were computed by another version of "
                "the model and are not reused"
            )
        print(
            f"optimize: exploring {s.explore} points ({s.explore_todo} to compute), then "
            f"refining: up to {s.refine_at_most} evaluations at the requested grid step "
            f"({evaluator.description})" + stored,
            file=sys.stderr,
            flush=True,
        )
        estimate.started(
            Stage(s.explore_todo, "exploration points"),
            Stage(
                s.refine_at_most,
                "refinement evaluations"
                + (
                    f" (each about {s.refine_cost:.1f}x the starts)" if s.refine_cost > 1.05 else ""
                ),
                cost=s.refine_cost,
                at_most=True,
            ),
        )

    try:
        result = optimize(
            base,
            bounds,
            settings,
            evaluator=evaluator,
            store_dir=out,
            resume=args.resume,
            progress=args.progress,
            on_start=started,
            on_evaluation=lambda e: estimate.point(e, 0 if e.stage == "explore" else 1),
        )
    except OSError as exc:  # the store could not be written (e.g. a full disk)
        raise write_failure(out, exc, f"the evaluations stored before are kept in {out}") from None
    except KeyboardInterrupt:
        print(
            f"gripper-sim optimize: finished evaluations are stored in {out}; rerun the same "
            "command to resume",
            file=sys.stderr,
        )
        raise
    finally:
        evaluator.close()
    if args.units != "si":
        result = replace(result, guidelines=design_guidelines(result, args.units))
    try:
        files = write_outputs(result, out, plots=not args.no_plots, units=args.units)
    except OSError as exc:
        raise write_failure(out, exc, "the evaluations are kept in points.jsonl") from None
    if args.json:
        print(json.dumps({**result.summary(), "files": files}))
        return 0
    best = result.best
    where = ", ".join(f"{n} = {v:.6g}" for n, v in best.values)
    print(
        f"optimum: {where}: SGR = {best.sgr:.4f} at grid step {best.grid_step * 1e3:.2f} mm "
        f"({best.counts.get('enveloping', 0)} enveloping of {best.n_starts} starts)"
    )
    n_fine = sum(1 for e in result.evaluations if e.fine)
    print(
        f"grid evaluations: {len(result.evaluations)} ({len(result.evaluations) - n_fine} at "
        f"the coarse step, {n_fine} at the requested step; {result.computed} computed, "
        f"{result.reused} reused; {result.wall_time:.1f} s, {result.executor})"
    )
    print("design guidelines (computed from the evaluated points):")
    for g in result.guidelines:
        print(f"  - {g.text}")
    print("wrote " + ", ".join(Path(p).name for p in files.values()) + f" to {out}")
    return 0
