"""`gripper-sim animate`: a GIF or MP4 of a grasp, from a simulated trial or a bag.

Without `--bag` the trial is simulated from the same input options as `simulate`; with
`--bag DIR` (a recorded trial: /joint_states, /object/pose, /contact/state, /grasp/phase)
the frames come from the bag and the input options give the hand's dimensions (default:
the reference hand). The time, the drive phases and the CONTACT bodies are overlaid.
"""

from __future__ import annotations

import argparse
import json

from . import simulate as _simulate

NAME = "animate"
HELP = "Animate a grasp (GIF or MP4) from a simulated trial or a recorded bag."

__all__ = ["NAME", "HELP", "add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    _simulate.add_arguments(parser)
    parser.set_defaults(out="results/grasp.gif")
    parser.add_argument("--bag", metavar="DIR", help="animate this recorded trial instead")
    parser.add_argument("--fps", type=float, default=20.0, help="frames per second (20)")
    parser.add_argument(
        "--speed", type=float, default=1.0, help="simulated seconds per second of video (1)"
    )
    parser.add_argument("--dpi", type=int, default=80, help="resolution of the frames (80)")


def run(args: argparse.Namespace) -> int:
    from ..model.engine import simulate
    from ..viz.animate import animate, frames_from_bag, frames_from_trial

    inputs = _simulate.build_inputs(args)
    frames = frames_from_bag(args.bag, inputs) if args.bag else frames_from_trial(simulate(inputs))
    path, n = animate(frames, args.out, fps=args.fps, speed=args.speed, dpi=args.dpi)
    duration = float(frames.t[-1])
    if args.json:
        print(json.dumps({"file": str(path), "frames": n, "duration": duration}))
    else:
        print(f"wrote {path}: {n} frames, {duration:.3f} s of grasp at {args.fps:g} fps")
    return 0
