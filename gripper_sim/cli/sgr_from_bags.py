"""`gripper-sim sgr-from-bags BAG...`: the SGR, outcome counts and map from trial bags.

BAG: trial bag directories, or directories holding them (a `ros-sweep` output; the bags
its manifest lists as idle, trials without a grasp, are left out). Each bag's
/grasp/outcome gives its start, outcome and time (see gripper_sim.bags.sgr). The grid step
is `--grid-step`, else the manifest's, else 0.0125 S; the inputs are the shared flags if
any is given, else the manifest's, else the reference. Writes sgr_map.png (Fig. 15),
sgr_starts.csv and summary.json into `--out` (default results/sgr_from_bags), as
`gripper-sim sgr` does.

stdout: one line (and the files), or with `--json` one object: sgr, counts,
mean_grasp_time, grid_step, n_starts, n_bags, files. Bad input (no outcome in a bag,
duplicate starts, starts off the grid, an incomplete grid, inputs that differ from the
recorded ones): exit 2, one line.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..model.params import GraspInputs
from . import emit
from . import sgr as _sgr
from . import simulate as _simulate
from .guards import writable_dir, write_failure

NAME = "sgr-from-bags"
HELP = "SGR, outcome counts and map (Fig. 15) from recorded trial bags (e.g. of ros-sweep)."

__all__ = ["NAME", "HELP", "add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    _sgr.add_arguments(parser)
    parser.description = HELP + " --x/--y are ignored."
    parser.epilog = (
        "Inputs: the shared flags if any is given (reference < --config < flags), else the "
        "manifest of the ros-sweep output, else the reference (Table 2)."
    )
    parser.set_defaults(out="results/sgr_from_bags")
    parser.add_argument("bags", nargs="+", metavar="BAG", help="trial bag or directory of bags")


def _input_flags_given(args: argparse.Namespace) -> bool:
    dests = ("config", *_simulate._FLAG_FIELDS, *_simulate._NORMALISED)
    return bool(args.set_) or any(getattr(args, d, None) is not None for d in dests)


def _manifest_inputs(doc: dict[str, Any], where: Path | None) -> GraspInputs:
    try:
        return GraspInputs.from_mapping(doc["inputs"], units="si")
    except (KeyError, TypeError, InputError) as exc:
        raise InputError("manifest", str(where), f"has no valid inputs ({exc})") from None


def run(args: argparse.Namespace) -> int:
    """Run `gripper-sim sgr-from-bags`; returns the exit status."""
    from ..bags.sgr import select_bags, sgr_from_bags

    out = writable_dir(args.out)
    selection = select_bags(args.bags)
    doc = selection.manifest
    if _input_flags_given(args) or doc is None:
        inputs = _simulate.build_inputs(args)
    else:
        inputs = _manifest_inputs(doc, selection.manifest_path)
    step = args.grid_step
    if step is not None:
        if not math.isfinite(step) or step <= 0:
            raise InputError("--grid-step", step, "must be a positive length")
        if args.units == "paper":
            step *= 1e-3
    elif doc is not None:
        step = doc.get("grid_step")
        if not isinstance(step, int | float) or not step > 0:
            raise InputError("manifest", str(selection.manifest_path), "has no valid grid_step")
    result = sgr_from_bags(selection.bags, inputs, step)
    try:
        files = _sgr.write_outputs(result, out, plots=not args.no_plots)
    except OSError as exc:
        raise write_failure(out, exc, "its earlier files, if any, are unchanged") from None
    mgt = result.mean_grasp_time
    if args.json:
        summary = {
            "sgr": result.sgr,
            "counts": result.counts,
            "mean_grasp_time": None if math.isnan(mgt) else mgt,
            "grid_step": result.grid.step,
            "n_starts": result.grid.n,
            "n_bags": len(selection.bags),
            "files": files,
        }
        emit([json.dumps(summary)])
        return 0
    c = result.counts
    emit(
        [
            f"SGR = {result.sgr:.4f}  ({c['enveloping']} enveloping, {c['non_enveloping']} "
            f"non-enveloping, {c['failed']} failed, {c['interfering']} interfering of "
            f"{result.grid.n} starts, Delta = {result.grid.step * 1e3:.2f} mm) from "
            f"{len(selection.bags)} bags; mean grasp time {mgt:.3f} s",
            "wrote " + ", ".join(files.values()),
        ]
    )
    return 0
