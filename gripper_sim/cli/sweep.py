"""`gripper-sim sweep`: SGR over a cross product of inputs, resumable, local or on Dask.

Example: `gripper-sim sweep --param L_r=0.5:1.0:0.05 --param mu_S=0.31,0.56
--grid-step 0.01 --out results/sweep_Lr`. The base hand and object come from the same
input flags as `simulate` (reference < --config < flags; the start position is ignored).
`--param NAME=VALUES` (repeatable) names any input field, an alias (omega, E, T) or a
normalised quantity of section 5 (S, L_r, P_over_S, E_over_S, R_over_S, R_over_Rcrit; see
`--list-params`); VALUES is a list `a,b,c`, a range `START:STOP:STEP` (STOP included when
on the step) or `START:STOP:COUNTj` (COUNT evenly spaced values). Lengths and angles are
in m and rad, or mm and deg with `--units paper`.

Every point is validated before any work starts. Finished points are appended to
DIR/points.jsonl as they complete, keyed by their full input set, grid step and model
source; a rerun into the same DIR reuses every matching point (`--no-resume` clears the
store first). With `--scheduler tcp://host:port` (or $GRIPPER_SIM_SCHEDULER) each point is
one task on that Dask cluster; `--scheduler local` forces the local run.

Output in DIR: points.jsonl, sweep.json (the definition), sweep.csv, summary.json and
unless --no-plots sweep_<name>.png per numeric axis (SGR and mean grasp time; with several
axes the highest SGR over the others) and heatmap_<a>_<b>.png per pair of axes.
stdout: a table of the points and the best one, or with --json one JSON object.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from ..analysis.sweep import (
    DERIVED,
    SCHEDULER_ENV,
    Quantity,
    SweepResult,
    SweepSpec,
    SweepStart,
    display_unit,
    evaluator_for,
    from_si,
    parse_axis,
    quantity,
    run_sweep,
    write_outputs,
)
from ..errors import InputError
from . import simulate as _simulate
from .estimate import Estimate
from .guards import positive_int, writable_dir, write_failure

NAME = "sweep"
HELP = "Sweep inputs (cross product): SGR at every point, resumable, local or on Dask."

__all__ = [
    "NAME",
    "HELP",
    "add_arguments",
    "run",
    "add_scale_out_arguments",
    "grid_step_si",
    "params_table",
    "start_message",
]


def add_scale_out_arguments(parser: argparse.ArgumentParser) -> None:
    """--grid-step, --scheduler, --task-threads, --progress (shared with `optimize`)."""
    g = parser.add_argument_group("grid and scale-out")
    g.add_argument(
        "--grid-step",
        type=float,
        default=None,
        metavar="DELTA",
        help="grid step Delta (m, or mm with --units paper); default 0.0125 S of each point",
    )
    g.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help=f"Dask scheduler, e.g. tcp://host:8786 (default ${SCHEDULER_ENV}, else local; "
        "'local' forces the local run)",
    )
    g.add_argument(
        "--task-threads",
        type=int,
        default=None,
        metavar="N",
        help="numba threads per Dask task (default: a worker host's cores / its worker threads)",
    )
    g.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="tqdm progress bar on stderr (default: when stderr is a terminal)",
    )


def add_arguments(parser: argparse.ArgumentParser) -> None:
    _simulate.add_arguments(parser)
    parser.description = HELP + " The start position flags (--x, --y) are ignored."
    parser.epilog = (
        "VALUES: a,b,c | START:STOP:STEP | START:STOP:COUNTj. Output in DIR: points.jsonl, "
        "sweep.json, sweep.csv, summary.json, sweep_<name>.png, heatmap_<a>_<b>.png."
    )
    parser.set_defaults(out="results/sweep")
    g = parser.add_argument_group("sweep")
    g.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=VALUES",
        help="a swept input (repeatable; several give their cross product), "
        "e.g. --param L_r=0.5:1.0:0.05 --param mu_S=0.31,0.56",
    )
    g.add_argument(
        "--resume",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="reuse the points already stored in DIR (default on)",
    )
    g.add_argument("--list-params", action="store_true", help="list the sweepable names")
    add_scale_out_arguments(parser)


def grid_step_si(step: float | None, units: str, flag: str = "--grid-step") -> float | None:
    """A grid step flag in SI (None: the default 0.0125 S of each point); an InputError
    names `flag`."""
    if step is None:
        return None
    if not math.isfinite(step) or step <= 0.0:
        raise InputError(flag, step, "must be a positive length")
    return step * 1e-3 if units == "paper" else step


def params_table() -> str:
    """The derived quantities and the other sweepable names, as printed by --list-params."""
    lines = ["derived (normalised, section 5; applied after absolute inputs, in this order):"]
    for q in DERIVED.values():
        lines.append(f"  {q.name:<13} {q.meaning}; sets {', '.join(q.writes)}")
    lines.append("aliases:")
    for n in ("omega", "E", "T"):
        lines.append(f"  {n:<13} {quantity(n).meaning}")
    from ..model.params import FIELD_UNITS

    lines.append("fields (absolute): " + ", ".join(FIELD_UNITS))
    return "\n".join(lines)


def start_message(start: SweepStart, what: str = "sweep") -> str:
    """One line on stderr before the work: points, reuse, where it runs."""
    where = f"{start.directory}"
    if start.cleared:
        head = f"{what}: --no-resume, cleared {start.points_file}; "
    elif start.previous == "same" and start.reused:
        head = f"{what}: resuming the sweep in {where}: {start.reused} of {start.total} points "
        head += "reused; "
    elif start.previous == "model" and not start.reused:
        head = f"{what}: the model source changed since the sweep in {where} was computed; "
    elif start.reused:
        head = (
            f"{what}: {where} held another sweep; {start.reused} of its stored points match "
            "this one and are reused; "
        )
    else:
        head = f"{what}: "
    todo = start.total - start.reused
    msg = f"{head}{todo} of {start.total} points to compute ({start.executor})"
    if start.stale:
        msg += (
            f"; {start.stale} stored points were computed by another version of the "
            "model and are not reused"
        )
    if start.damaged_lines:
        msg += f"; skipped {start.damaged_lines} damaged line(s) of {start.points_file}"
    return msg


def _fmt(q: Quantity, v: object, units: str) -> str:
    shown = from_si(q, v if isinstance(v, float | str) or v is None else None, units)
    if isinstance(shown, float):
        return f"{shown:.6g}"
    return "none" if shown is None else str(shown)


def _table(result: SweepResult, units: str) -> str:
    names = [a.name for a in result.spec.axes]
    qs = [quantity(n) for n in names]
    heads = ["#"]
    for n, q in zip(names, qs, strict=True):
        u = display_unit(q, units)
        heads.append(f"{n} [{u}]" if u else n)
    heads += ["SGR", "mean time [s]", "enveloping/starts", ""]
    rows = []
    best = result.best.point.index
    for r in result.results:
        mgt = r.mean_grasp_time
        rows.append(
            [
                str(r.point.index),
                *[_fmt(q, r.point.value(n), units) for n, q in zip(names, qs, strict=True)],
                f"{r.sgr:.4f}",
                "-" if math.isnan(mgt) else f"{mgt:.3f}",
                f"{r.counts.get('enveloping', 0)}/{r.summary.get('n_starts')}",
                ("best" if r.point.index == best else "") + (" (reused)" if r.reused else ""),
            ]
        )
    widths = [max(len(h), *(len(row[i]) for row in rows)) for i, h in enumerate(heads)]
    out = ["  ".join(h.rjust(w) for h, w in zip(heads, widths, strict=True)).rstrip()]
    for row in rows:
        out.append("  ".join(c.rjust(w) for c, w in zip(row, widths, strict=True)).rstrip())
    return "\n".join(out)


def run(args: argparse.Namespace) -> int:
    if args.list_params:
        print(params_table())
        return 0
    if not args.param:
        raise InputError("--param", None, "give at least one NAME=VALUES to sweep")
    base = _simulate.build_inputs(args)
    axes = tuple(parse_axis(t, args.units) for t in args.param)
    spec = SweepSpec(base, axes, grid_step_si(args.grid_step, args.units))
    spec.plan()  # every point validated before any connection, file or computation
    positive_int("--task-threads", args.task_threads)
    out = writable_dir(args.out)
    evaluator = evaluator_for(args.scheduler, args.task_threads)
    estimate = Estimate("sweep")

    def started(s: SweepStart) -> None:
        print(start_message(s), file=sys.stderr, flush=True)
        estimate.started(s.total - s.reused)

    try:
        result = run_sweep(
            spec,
            out,
            resume=args.resume,
            evaluator=evaluator,
            progress=args.progress,
            on_start=started,
            on_point=estimate.point,
        )
    except OSError as exc:  # the store could not be written (e.g. a full disk)
        raise write_failure(out, exc, f"the points stored before are kept in {out}") from None
    except KeyboardInterrupt:
        print(
            f"gripper-sim sweep: finished points are stored in {out}; rerun the same command "
            "to resume",
            file=sys.stderr,
        )
        raise
    finally:
        evaluator.close()
    try:
        files = write_outputs(result, out, plots=not args.no_plots, units=args.units)
    except OSError as exc:
        raise write_failure(out, exc, "the computed points are kept in points.jsonl") from None
    if args.json:
        print(json.dumps({**result.summary(), "files": files}))
        return 0
    print(_table(result, args.units))
    b = result.best
    mgt = b.mean_grasp_time
    tt = "no successful grasp" if math.isnan(mgt) else f"mean grasp time {mgt:.3f} s"
    ties = sum(1 for r in result.results if r.sgr == b.sgr) - 1
    tie = f"; {ties} other point(s) have the same SGR" if ties else ""
    print(
        f"best: {b.point.label(args.units)}: SGR = {b.sgr:.4f} ({tt}; grid step "
        f"{b.point.grid_step * 1e3:.2f} mm{tie})"
    )
    print(
        f"{result.computed} computed, {result.reused} reused, {result.wall_time:.1f} s "
        f"({result.executor}); wrote "
        + ", ".join(Path(p).name for p in files.values())
        + f" to {out}"
    )
    return 0
