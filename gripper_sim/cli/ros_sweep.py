"""`gripper-sim ros-sweep`: every start of the SGR grid through the ROS 2 nodes, recorded.

Starts sim_node (lockstep), grasp_controller and the recorder (`split:=trial`) as child
processes in a private ROS domain on loopback (ROS_DOMAIN_ID from the environment, else
a free one), with the inputs of the shared flags (written to `<bags>/params.yaml` for both
nodes), runs every non-interfering start of the grid (`--grid-step`, default 0.0125 S)
with GraspClient, stops the nodes with SIGINT and writes `<bags>/manifest.json`. Then
`gripper-sim sgr-from-bags <bags>` computes the SGR from the bags alone.

stdout: two lines (what ran, where it is), or with `--json` one JSON object. Progress on
stderr. Bad input: exit 2, one line, nothing started. Ctrl-C: the nodes are stopped, the
bags recorded so far and the manifest are kept; exit 130. A trial that fails through ROS
(timeout, a node that exits): the same, exit 1.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from datetime import datetime
from pathlib import Path

from ..errors import InputError
from . import emit
from . import simulate as _simulate
from .guards import writable_dir

NAME = "ros-sweep"
HELP = "Run the SGR grid through the ROS 2 nodes (lockstep) and record one bag per trial."

__all__ = ["NAME", "HELP", "add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    _simulate.add_input_arguments(parser)
    parser.description = HELP + " --x/--y are ignored: every cell centre is a start."
    parser.epilog = (
        "Inputs: the reference (Table 2) < --config < flags, as for `simulate`. Writes into "
        "--bags: one bag per trial (sweep_trialNNNN), params.yaml, logs/ and manifest.json."
    )
    parser.add_argument(
        "--bags",
        metavar="DIR",
        default=None,
        help="new (or empty) output directory (default results/ros_sweep_YYYYmmdd_HHMMSS)",
    )
    parser.add_argument(
        "--grid-step",
        type=float,
        default=None,
        metavar="DELTA",
        help="grid step Delta (m, or mm with --units paper); default 0.0125 S",
    )
    parser.add_argument(
        "--timeout",
        type=float,
        default=60.0,
        metavar="S",
        help="wall-clock limit of one trial through ROS, s (default 60)",
    )
    parser.add_argument(
        "--recording",
        choices=("sim", "node"),
        default="sim",
        help="who writes the bags: 'sim' (sim_node itself, record_output: lossless at any "
        "lockstep rate; default) or 'node' (the recorder node, as `recorder` in a ROS "
        "graph; it can lose messages when lockstep outruns it)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def run(args: argparse.Namespace) -> int:
    """Run `gripper-sim ros-sweep`; returns the exit status."""
    from ..ros.sweep import run_ros_sweep

    _simulate.refuse_output_flags(args, "ros-sweep", "give --bags DIR")
    inputs = _simulate.build_inputs(args)
    step = args.grid_step
    if step is not None:
        if not math.isfinite(step) or step <= 0:
            raise InputError("--grid-step", step, "must be a positive length")
        if args.units == "paper":
            step *= 1e-3
    if not (math.isfinite(args.timeout) and args.timeout > 0):
        raise InputError("--timeout", args.timeout, "must be a positive number of seconds")
    bags = Path(args.bags or f"results/ros_sweep_{datetime.now():%Y%m%d_%H%M%S}")
    writable_dir(bags, "--bags")
    result = run_ros_sweep(
        inputs,
        bags,
        step,
        timeout=args.timeout,
        progress=not args.no_progress,
        recording=args.recording,
    )
    summary = result.summary()
    if args.json:
        emit([json.dumps(summary)])
    else:
        c = result.counts
        per = result.time_per_trial
        each = f", {per:.2f} s per trial" if per is not None else ""
        delta = result.starts.grid.step * 1e3
        emit(
            [
                f"ran {len(result.trials)} of {result.starts.n} starts through ROS "
                f"({c['interfering']} interfering skipped, Delta = {delta:.2f} mm) in "
                f"{result.wall_time:.1f} s{each}: {c['enveloping']} enveloping, "
                f"{c['non_enveloping']} non-enveloping, {c['failed']} failed",
                f"bags and manifest in {bags}; SGR from them: gripper-sim sgr-from-bags {bags}",
            ]
        )
    if result.missing_bags:
        sys.stderr.write(
            f"gripper-sim ros-sweep: warning: no bag of {len(result.missing_bags)} trials (first "
            f"{result.missing_bags[0]}): the recorder missed their /trial_id and filed their "
            "messages in an earlier trial's bag, where sgr-from-bags finds their outcomes\n"
        )
    if result.status == "interrupted":
        sys.stderr.write(
            f"gripper-sim ros-sweep: interrupted after {len(result.trials)} of "
            f"{result.starts.n} starts; nodes stopped, bags and manifest kept in {bags}\n"
        )
        return 130
    if result.status != "complete":
        sys.stderr.write(f"gripper-sim ros-sweep: error: {result.error}\n")
        return 1
    return 0
