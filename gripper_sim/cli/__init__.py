"""The `gripper-sim` command line: one module per subcommand, listed in SUBCOMMANDS.

Each subcommand module defines `NAME`, `HELP`, `add_arguments(parser)` and
`run(args) -> int`. The rule for all of them (README, "Errors and exit status"): exit
status 2 and one line on stderr naming the input for anything the user gave wrong
(InputError), 1 and one line for a failure of the run itself (GripperSimError, or an
OSError no subcommand turned into one), 130 on Ctrl-C; never a traceback for a user's
mistake.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import sys
from collections.abc import Sequence

from ..errors import GripperSimError, InputError

__all__ = [
    "main",
    "emit",
    "SUBCOMMANDS",
    "EXIT_OK",
    "EXIT_FAILED",
    "EXIT_BAD_INPUT",
    "EXIT_INTERRUPTED",
]

#: Modules (relative to this package) that provide a subcommand, in help order.
SUBCOMMANDS: tuple[str, ...] = (
    "demo",
    "simulate",
    "sgr",
    "animate",
    "live",
    "sweep",
    "optimize",
    "reproduce",
    "bag_recover",
    "ros_sweep",
    "sgr_from_bags",
)


def emit(lines: list[str]) -> None:
    """Write `lines` to stdout; a closed pipe (e.g. `| head -1`) ends the output quietly,
    so the caller still returns its own exit status."""
    import os

    try:
        sys.stdout.write("".join(line + "\n" for line in lines))
        sys.stdout.flush()
    except BrokenPipeError:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)


class _Parser(argparse.ArgumentParser):
    """argparse that reports bad flags as one line and exit status 2 (no usage dump)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="gripper-sim", description=__doc__.splitlines()[0] if __doc__ else None)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in SUBCOMMANDS:
        mod = importlib.import_module(f".{name}", __name__)
        p = sub.add_parser(mod.NAME, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


EXIT_OK = 0
EXIT_FAILED = 1  # the run itself failed (e.g. a disk filled up while writing)
EXIT_BAD_INPUT = 2  # anything the user gave wrong: flags, files, paths, bags, parameters
EXIT_INTERRUPTED = 130  # Ctrl-C (SIGINT)


def _exit_now(status: int) -> None:
    """Flush stdout/stderr and end the process at once. After numba's parallel runs the
    interpreter's teardown takes up to a second on a busy machine; everything the
    interrupted run keeps is already written and closed when this is called."""
    import os

    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):
            stream.flush()
    os._exit(status)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `gripper-sim`; returns the process exit status."""
    parser = build_parser()
    args = parser.parse_args(list(argv) if argv is not None else None)
    try:
        return int(args._run(args))
    except InputError as exc:
        sys.stderr.write(f"gripper-sim {args.command}: {exc}\n")
        return EXIT_BAD_INPUT
    except GripperSimError as exc:
        sys.stderr.write(f"gripper-sim {args.command}: error: {exc}\n")
        return EXIT_FAILED
    except KeyboardInterrupt:
        sys.stderr.write(f"gripper-sim {args.command}: interrupted\n")
        if argv is None:  # the program itself: stop now, not after the interpreter's teardown
            _exit_now(EXIT_INTERRUPTED)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # stdout closed early (e.g. piped into head): not an error
        import os

        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except OSError as exc:  # a file a subcommand did not check first: one line, no traceback
        where = f" {exc.filename}:" if exc.filename else ""
        sys.stderr.write(f"gripper-sim {args.command}: error:{where} {exc.strerror or exc}\n")
        return EXIT_FAILED


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
