"""`gripper-sim animate`: a GIF or MP4 of a grasp, from a simulated trial or a bag.

Without `--bag` the trial is simulated from the same input options as `simulate`; with
`--bag DIR` (a recorded trial: /joint_states, /object/pose, /contact/state, /grasp/phase)
the frames come from the bag and the input options give the hand's dimensions (default:
the reference hand). The time, the drive phases and the CONTACT bodies are overlaid.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..errors import BagError, BagInputError, InputError
from . import emit
from . import simulate as _simulate
from .guards import positive_int, positive_number, writable_file, write_failure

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


MAX_DPI = 600
MAX_FRAMES = 20_000


def _check_flags(args: argparse.Namespace) -> Path:
    """Every animate flag, checked before a trial runs or a bag is read; the output file."""
    positive_int("--dpi", args.dpi)
    if args.dpi > MAX_DPI:
        raise InputError("--dpi", args.dpi, f"must be at most {MAX_DPI}")
    positive_number("--fps", args.fps)
    positive_number("--speed", args.speed)
    out = Path(args.out)
    if out.suffix.lower() not in (".gif", ".mp4"):
        raise InputError("--out", str(out), "must end in .gif or .mp4")
    return writable_file(out)


def run(args: argparse.Namespace) -> int:
    from ..model.engine import simulate
    from ..viz.animate import animate, frames_from_bag, frames_from_trial

    inputs = _simulate.build_inputs(args)
    out = _check_flags(args)
    if args.bag:
        try:
            frames = frames_from_bag(args.bag, inputs)
        except BagInputError as exc:
            raise InputError("--bag", exc.value, exc.allowed) from None
        except BagError as exc:  # a bag, but not one of a trial (no joints, undecodable)
            raise InputError("--bag", args.bag, str(exc)) from None
    else:
        frames = frames_from_trial(simulate(inputs))
    duration = float(frames.t[-1])
    n_frames = duration * args.fps / args.speed
    if n_frames > MAX_FRAMES:
        raise InputError(
            "--fps",
            args.fps,
            f"gives {n_frames:,.0f} frames for {duration:.3f} s at --speed {args.speed:g}; "
            f"at most {MAX_FRAMES:,} (lower --fps or raise --speed)",
        )
    try:
        path, n = animate(frames, out, fps=args.fps, speed=args.speed, dpi=args.dpi)
    except OSError as exc:
        raise write_failure(out, exc, "an earlier file of that name is unchanged") from None
    if args.json:
        emit([json.dumps({"file": str(path), "frames": n, "duration": duration})])
    else:
        emit([f"wrote {path}: {n} frames, {duration:.3f} s of grasp at {args.fps:g} fps"])
    return 0
