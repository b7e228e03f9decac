"""`gripper-sim reproduce`: the paper's design study (Figs. 11-22) and docs/REPRODUCTION.md.

Runs every sweep of the study (`gripper_sim.analysis.reproduce`) into `--out` (default
results/reproduce), one resumable point store per part, so an interrupted run continues
where it stopped; then draws the figures into `--fig-dir` (default: `reproduction/` next to
`--doc`) and writes the document `--doc` (default docs/REPRODUCTION.md) with the headline
table, paper against ours. `--quick` uses coarser grids and shorter value lists (about
3 minutes on 2 cores; the full study takes about 15). Progress goes to stderr. `--out`,
`--doc` and `--fig-dir` are probed by writing before any sweep starts: an unwritable
path or a file where a directory is wanted is exit status 2 at once.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import time

from .guards import writable_dir, writable_file

NAME = "reproduce"
HELP = "Regenerate the paper's design study (Figs. 11-22) and docs/REPRODUCTION.md."

__all__ = ["NAME", "HELP", "add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--quick",
        action="store_true",
        help="coarser grids and shorter value lists (about 3 min on 2 cores)",
    )
    parser.add_argument(
        "--out",
        default="results/reproduce",
        metavar="DIR",
        help="sweep stores, maps and run log (default results/reproduce)",
    )
    parser.add_argument(
        "--doc",
        default="docs/REPRODUCTION.md",
        metavar="PATH",
        help="the document to write (default docs/REPRODUCTION.md)",
    )
    parser.add_argument(
        "--fig-dir",
        default=None,
        metavar="DIR",
        help="figures (PNG); default: reproduction/ next to --doc",
    )
    parser.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDR",
        help="Dask scheduler (tcp://host:port) for the sweep points; default "
        "$GRIPPER_SIM_SCHEDULER, else local; maps are computed locally",
    )
    parser.add_argument(
        "--fresh", action="store_true", help="discard the stored points and maps of --out first"
    )


def _command(args: argparse.Namespace) -> str:
    words = ["gripper-sim", "reproduce"]
    if args.quick:
        words.append("--quick")
    for flag, value, default in (
        ("--out", args.out, "results/reproduce"),
        ("--doc", args.doc, "docs/REPRODUCTION.md"),
        ("--fig-dir", args.fig_dir, None),
    ):
        if value != default:
            words += [flag, str(value)]
    if args.scheduler:
        words += ["--scheduler", args.scheduler]
    if args.fresh:
        words.append("--fresh")
    return shlex.join(words)


def run(args: argparse.Namespace) -> int:
    # every output path is probed before the study (minutes of sweeps) starts
    out = writable_dir(args.out)
    doc = writable_file(args.doc, "--doc")
    fig_dir = writable_dir(args.fig_dir or doc.parent / "reproduction", "--fig-dir")
    from ..analysis.reproduce import FULL, QUICK, analyse, render_document, run_study, summary_json
    from ..analysis.reproduce import write_figures as _write_figures

    config = QUICK if args.quick else FULL
    result = run_study(
        config, out, scheduler=args.scheduler, resume=not args.fresh, command=_command(args)
    )
    analysis = analyse(result)
    sys.stderr.write("drawing figures ...\n")
    t0 = time.perf_counter()
    files = _write_figures(analysis, fig_dir)
    prefix = os.path.relpath(fig_dir, doc.parent).replace(os.sep, "/") + "/"
    text = render_document(analysis, files, prefix, time.perf_counter() - t0)
    doc.parent.mkdir(parents=True, exist_ok=True)
    tmp = doc.with_name(f".{doc.name}.tmp-{os.getpid()}")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, doc)
    (out / "reproduce.json").write_text(
        json.dumps(summary_json(analysis), indent=2) + "\n", encoding="utf-8"
    )
    print(f"wrote {doc} and {len(files)} figures in {fig_dir} ({result.wall_time:.0f} s)")
    return 0
