"""The `gripper-sim` command line: one module per subcommand, listed in SUBCOMMANDS.

Each subcommand module defines `NAME`, `HELP`, `add_arguments(parser)` and
`run(args) -> int`. Bad input ends with exit status 2 and one line on stderr.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from ..errors import GripperSimError, InputError

__all__ = ["main", "emit", "SUBCOMMANDS"]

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


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `gripper-sim`; returns the process exit status."""
    parser = build_parser()
    args = parser.parse_args(list(argv) if argv is not None else None)
    try:
        return int(args._run(args))
    except InputError as exc:
        sys.stderr.write(f"gripper-sim {args.command}: {exc}\n")
        return 2
    except GripperSimError as exc:
        sys.stderr.write(f"gripper-sim {args.command}: error: {exc}\n")
        return 1
    except KeyboardInterrupt:
        sys.stderr.write(f"gripper-sim {args.command}: interrupted\n")
        return 130
    except BrokenPipeError:  # stdout closed early (e.g. piped into head): not an error
        import os

        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
