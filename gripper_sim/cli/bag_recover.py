"""`gripper-sim bag-recover SRC [-o DST] [--json]`: rebuild a bag whose recorder was killed.

After SIGKILL (or a crash) a rosbags MCAP bag has no footer and no metadata.yaml, and
seeking readers reject it. This streams the .mcap, keeps every message of every complete
chunk and writes them into a new, readable bag. Prints one line: the messages recovered
per topic, the total and the output path (or a JSON object with --json).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..bags.tools import find_mcap, recover_bag
from ..errors import BagInputError, InputError
from . import emit
from .guards import writable_dir

NAME = "bag-recover"
HELP = "rebuild a readable bag from one whose recorder was killed (only the .mcap left)"


def default_output(src: str | Path) -> Path:
    """SRC + "_recovered", beside SRC (a .mcap file loses its suffix first)."""
    path = Path(src)
    if path.suffix == ".mcap" and not path.is_dir():
        path = path.with_suffix("")
    return path.with_name(path.name + "_recovered")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("src", metavar="SRC", help="the killed bag directory or its .mcap file")
    parser.add_argument(
        "-o",
        "--output",
        metavar="DST",
        default=None,
        help="new bag directory (default: SRC + '_recovered'); must not exist",
    )
    parser.add_argument("--json", action="store_true", help="print the report as JSON")


def run(args: argparse.Namespace) -> int:
    try:  # a missing, empty or foreign SRC is named before DST is looked at
        find_mcap(args.src)
    except BagInputError as exc:
        raise InputError("SRC", exc.value, exc.allowed) from None
    dst = Path(args.output) if args.output else default_output(args.src)
    if dst.exists():
        raise InputError("--output", str(dst), "destination exists already; not overwriting it")
    writable_dir(dst.parent, "--output")
    report = recover_bag(args.src, dst)
    if args.json:
        emit([json.dumps(report.as_dict(), sort_keys=True)])
    else:
        per_topic = ", ".join(f"{t}: {n}" for t, n in sorted(report.counts.items()))
        emit([f"recovered {report.total} messages ({per_topic}) -> {report.output}"])
    return 0
