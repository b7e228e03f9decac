"""`gripper-sim simulate`: run one grasp and write its time series and pictures.

Inputs, lowest precedence first: the built-in reference (Table 2), `--config FILE.yaml`,
then the flags. `--set NAME=VALUE` (repeatable) sets any `GraspInputs` field (and the
aliases `omega`, `E`, `T`); the dedicated flags `--x`, `--y`, `--omega`, `--mu-S`, `--mu-L`,
`--R`, `--F-r`, `--first-contact` are shorthands for `--set x_i=...` etc. Naming one field
twice on the command line is refused. The normalised options of section 5 (`--S`,
`--L-r`, `--P-over-S`, `--E-over-S`, `--R-over-S`) are applied last: each keeps the other
ratios of the hand built so far and recomputes the lengths they fix (`--S` rescales every
hand length and R, keeping the start position).

Units: `--units si` (default; m, rad) or `--units paper` (mm, degrees) for every length
and angle flag, `--set` value and a YAML file that has no `units:` key of its own (a file
that states its units keeps them).

Output (in `--out`, default results/simulate): trial.csv (see gripper_sim.model.timeseries),
summary.json (the result, the inputs in SI and the file list), and unless `--no-plots`
trajectory.png, snapshots.png, time_series.png. Everything is written into a temporary
directory next to `--out` and moved into place only when all files are complete. If
`--out` already exists, only this run's files are replaced there; other files stay
(including pictures of an earlier run made without `--no-plots`).

stdout: one line with the outcome (and one with the files), or with `--json` exactly one
JSON object: `Trial.summary()` plus "files" (name -> path). Bad input: exit status 2 and
one line on stderr naming the field, the value and what is allowed; nothing is written.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import sys
import uuid
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import InputError
from ..model.params import FIELD_UNITS, GraspInputs, load_inputs, unknown_input
from ..protocol.parameters import STRING_FIELDS
from .guards import writable_dir, write_failure

if TYPE_CHECKING:
    from ..model.engine import Trial

NAME = "simulate"
HELP = "Simulate one grasp; write its time series (CSV) and pictures (PNG)."

__all__ = [
    "NAME",
    "HELP",
    "add_arguments",
    "run",
    "build_inputs",
    "add_input_arguments",
    "refuse_output_flags",
    "outcome_line",
    "write_trial_outputs",
]

#: Output files by key, in writing order (pictures only without --no-plots).
FILE_NAMES: dict[str, str] = {
    "csv": "trial.csv",
    "trajectory": "trajectory.png",
    "snapshots": "snapshots.png",
    "time_series": "time_series.png",
    "summary": "summary.json",
}
_PLOTS = ("trajectory", "snapshots", "time_series")

#: Aliases accepted by GraspInputs.from_mapping, expanded here so that a field named
#: twice is noticed.
_ALIASES: dict[str, tuple[str, ...]] = {
    "omega": ("omega_A", "omega_B", "omega_C", "omega_D"),
    "E": ("E_1", "E_2", "P_O"),
    "T": ("T_A", "T_B", "T_C", "T_D"),
}
_ALIAS_UNITS = {"omega": "rad/s", "E": "length", "T": "N m"}
_OPTIONAL_FIELDS = ("F_r", "mass")
_NONE_WORDS = ("none", "null", "~", "")

# dedicated flag (argparse dest) -> field or alias
_FLAG_FIELDS: dict[str, str] = {
    "x": "x_i",
    "y": "y_i",
    "omega": "omega",
    "mu_S": "mu_S",
    "mu_L": "mu_L",
    "R": "R",
    "F_r": "F_r",
    "first_contact": "first_contact",
}
# normalised option (argparse dest) -> name used in messages
_NORMALISED: dict[str, str] = {
    "S": "S",
    "L_r": "L_r",
    "P_over_S": "P_over_S",
    "E_over_S": "E_over_S",
    "R_over_S": "R_over_S",
}


# --------------------------------------------------------------------------- arguments
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The flags of `gripper-sim simulate`."""
    parser.epilog = (
        "Inputs: the reference (Table 2) < --config < flags. Lengths in m and angles in rad "
        "unless --units paper (mm, deg). Output files: "
        + ", ".join(FILE_NAMES.values())
        + " (pictures unless --no-plots), written into a temporary directory next to DIR and "
        "moved into place when complete; existing files of the same names in DIR are "
        "replaced, other files there are kept."
    )
    src = parser.add_argument_group("inputs")
    src.add_argument("--config", metavar="FILE.yaml", help="YAML input file (see config/)")
    src.add_argument(
        "--units",
        choices=("si", "paper"),
        default="si",
        help="units of the length/angle flags and of a YAML file without 'units:' "
        "(si: m, rad; paper: mm, deg; default si)",
    )
    src.add_argument("--x", type=float, help="start x_i of the object centre")
    src.add_argument("--y", type=float, help="start y_i of the object centre")
    src.add_argument("--omega", type=float, help="closing speed of all four joints, rad/s")
    src.add_argument("--mu-S", dest="mu_S", type=float, help="object-surface friction (static)")
    src.add_argument("--mu-L", dest="mu_L", type=float, help="object-link friction (static)")
    src.add_argument("--R", type=float, help="object radius")
    src.add_argument("--F-r", dest="F_r", type=float, help="torque limit factor F_r (Eq. 19)")
    src.add_argument(
        "--first-contact",
        dest="first_contact",
        choices=("impulse", "paper"),
        help="first-contact velocity model (docs/MODEL.md section 5.2)",
    )
    src.add_argument(
        "--set",
        dest="set_",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="set any input field (repeatable), e.g. --set L_L=0.1 --set F_r=none",
    )
    norm = parser.add_argument_group("normalised hand (section 5; applied after the other inputs)")
    norm.add_argument("--S", type=float, help="span S = 2 (L_L + L_U) + P (length)")
    norm.add_argument("--L-r", dest="L_r", type=float, help="link ratio L_r = L_L / (L_L + L_U)")
    norm.add_argument("--P-over-S", dest="P_over_S", type=float, help="palm width P / S")
    norm.add_argument(
        "--E-over-S", dest="E_over_S", type=float, help="offset E / S (sets E_1 = E_2 = P_O)"
    )
    norm.add_argument("--R-over-S", dest="R_over_S", type=float, help="object radius R / S")
    out = parser.add_argument_group("output")
    out.add_argument(
        "--out",
        default="results/simulate",
        metavar="DIR",
        help="output directory (default results/simulate)",
    )
    out.add_argument("--no-plots", action="store_true", help="write only the CSV and summary")
    out.add_argument("--json", action="store_true", help="print one JSON object")


# --------------------------------------------------------------------------- inputs
#: simulate's output flags, which commands that reuse its input flags do not take.
OUTPUT_FLAGS = ("out", "no_plots")


def add_input_arguments(parser: argparse.ArgumentParser) -> None:
    """simulate's input flags for another command (its output flags hidden)."""
    add_arguments(parser)
    for action in parser._actions:
        if action.dest in OUTPUT_FLAGS:
            action.help = argparse.SUPPRESS
    parser.set_defaults(out=None, no_plots=None)


def refuse_output_flags(args: argparse.Namespace, command: str, instead: str) -> None:
    """InputError naming an output flag of simulate given to `command`."""
    for dest in OUTPUT_FLAGS:
        if getattr(args, dest, None):
            flag = "--" + dest.replace("_", "-")
            raise InputError(flag, getattr(args, dest), f"not used by {command} ({instead})")


def _unknown(name: str, value: object, where: str) -> InputError:
    return unknown_input(name, value, where)


def _kind(name: str) -> str:
    return _ALIAS_UNITS.get(name) or FIELD_UNITS[name]


def _to_si(name: str, value: Any, units: str) -> Any:
    """A value given in `units` for field/alias `name`, in SI (strings and None pass)."""
    if value is None or isinstance(value, str | bool) or units == "si":
        return value
    if not isinstance(value, int | float):
        return value  # GraspInputs refuses it with the field's name
    kind = _kind(name)
    if kind == "length":
        return float(value) * 1e-3
    if kind == "angle":
        return math.radians(float(value))
    return value


def _expand(name: str, value: Any) -> dict[str, Any]:
    return {f: value for f in _ALIASES[name]} if name in _ALIASES else {name: value}


def _parse_set_value(name: str, text: str) -> Any:
    if name in STRING_FIELDS:
        return text
    if text.strip().lower() in _NONE_WORDS:
        return None
    try:
        return float(text)
    except ValueError:
        return text  # refused by GraspInputs: "<name> = '<text>': must be a number"


def _read_config(path: str, default_units: str) -> GraspInputs:
    """GraspInputs from a YAML file (params.load_inputs); a file without its own `units:`
    key is read in `default_units`."""
    return load_inputs(path, default_units=default_units, field="--config")


def _normalised(base: GraspInputs, given: Mapping[str, float], units: str) -> dict[str, float]:
    """Fields (SI) recomputed from the normalised options `given` (dest -> value)."""
    S0 = base.S
    S = given.get("S")
    if S is not None:
        S = float(_to_si("P", S, units))  # a length
        if not S > 0.0:
            raise InputError("S", given["S"], "the span must be > 0")
    else:
        S = S0
    L_r = given.get("L_r", base.L_r)
    if not 0.0 < L_r <= 1.0:
        raise InputError("L_r", L_r, "must satisfy 0 < L_r <= 1")
    p_s = given.get("P_over_S", base.P / S0)
    if not 0.0 < p_s < 1.0:
        raise InputError("P_over_S", p_s, "must satisfy 0 < P/S < 1")
    r_s = given.get("R_over_S", base.R / S0)
    if not r_s > 0.0:
        raise InputError("R_over_S", r_s, "must be > 0")
    e_s = given.get("E_over_S")
    if e_s is not None and not e_s >= 0.0:
        raise InputError("E_over_S", e_s, "must be >= 0")
    out: dict[str, float] = {}
    if {"S", "L_r", "P_over_S"} & set(given):
        P = p_s * S
        finger = 0.5 * (S - P)
        out.update(P=P, L_L=L_r * finger, L_U=finger - L_r * finger)
    if "S" in given or "E_over_S" in given:
        for f in ("E_1", "E_2", "P_O"):
            out[f] = (e_s if e_s is not None else getattr(base, f) / S0) * S
    if "S" in given or "R_over_S" in given:
        out["R"] = r_s * S
    return out


def build_inputs(args: argparse.Namespace) -> GraspInputs:
    """The trial's inputs from the parsed flags (no files written; InputError if bad)."""
    units: str = args.units
    base = _read_config(args.config, units) if args.config else GraspInputs()

    changes: dict[str, Any] = {}
    origin: dict[str, str] = {}

    def put(name: str, value: Any, flag: str) -> None:
        for field, v in _expand(name, _to_si(name, value, units)).items():
            if field in changes:
                raise InputError(
                    field, value, f"given twice (by {origin[field]} and {flag}); give it once"
                )
            changes[field] = v
            origin[field] = flag

    for item in args.set_:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise InputError("--set", item, "expected NAME=VALUE, e.g. --set L_L=0.12")
        if name not in FIELD_UNITS and name not in _ALIASES:
            raise _unknown(name, text, " (--set)")
        put(name, _parse_set_value(name, text), f"--set {name}")
    for dest, name in _FLAG_FIELDS.items():
        value = getattr(args, dest, None)
        if value is not None:
            put(name, value, "--" + dest.replace("_", "-"))
    inputs = base.replace(**changes) if changes else base

    given = {
        dest: float(getattr(args, dest))
        for dest in _NORMALISED
        if getattr(args, dest, None) is not None
    }
    if given:
        derived = _normalised(inputs, given, units)
        for field in derived:
            if field in changes:
                raise InputError(
                    field,
                    changes[field],
                    f"given by {origin[field]} and also fixed by the normalised options "
                    f"{', '.join('--' + _NORMALISED[d].replace('_', '-') for d in given)}",
                )
        inputs = inputs.replace(**derived)
    return inputs


# --------------------------------------------------------------------------- output
def _mm(v: float) -> str:
    s = f"{v * 1e3:.1f}"
    return "0.0" if s == "-0.0" else s


def outcome_line(trial: Trial) -> str:
    """The one-line result, e.g. `enveloping (translational form closure) at t = 1.628 s,
    final (x, y, theta) = (0.0 mm, 120.0 mm, 0.0 deg), contacts A+B+C+D`."""
    f = trial.final
    th = f"{math.degrees(f['theta']):.1f}"
    th = "0.0" if th == "-0.0" else th
    reason = f" ({trial.reason})" if trial.reason else ""
    contacts = "+".join(trial.contacts) or "none"
    return (
        f"{trial.outcome}{reason} at t = {trial.time:.3f} s, final (x, y, theta) = "
        f"({_mm(f['x'])} mm, {_mm(f['y'])} mm, {th} deg), contacts {contacts}"
    )


def _check_out(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise InputError("--out", str(out), "exists and is not a directory")
    for parent in out.parents:
        if parent.exists():
            if not parent.is_dir():
                raise InputError("--out", str(out), f"{parent} is not a directory")
            break
    if out.is_dir():
        for name in FILE_NAMES.values():
            if (out / name).is_dir():
                raise InputError("--out", str(out), f"{out / name} is a directory")


def write_trial_outputs(trial: Trial, out: Path, plots: bool) -> dict[str, str]:
    """Write this run's files into a fresh directory next to `out`, then move them into
    place; on any failure the temporary directory is removed and `out` is untouched."""
    from ..model.timeseries import write_trial_csv

    keys = [k for k in FILE_NAMES if plots or k not in _PLOTS]
    final = {k: str(out / FILE_NAMES[k]) for k in keys}
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.parent / f".{out.name}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    tmp.mkdir()
    try:
        write_trial_csv(trial, tmp / FILE_NAMES["csv"])
        if plots:
            from ..viz import plots as pl

            pl.plot_trajectory(trial, tmp / FILE_NAMES["trajectory"])
            pl.plot_snapshots(trial, tmp / FILE_NAMES["snapshots"])
            pl.plot_time_series(trial, tmp / FILE_NAMES["time_series"])
        summary = {
            **trial.summary(),
            "inputs": trial.inputs.as_dict("si"),
            "files": {k: FILE_NAMES[k] for k in keys},
        }
        (tmp / FILE_NAMES["summary"]).write_text(
            json.dumps(summary, indent=2) + "\n", encoding="utf-8"
        )
        moved = False
        if not out.exists():
            try:
                os.rename(tmp, out)
                moved = True
            except OSError:  # created meanwhile by someone else: fall back to file moves
                moved = False
        if not moved:
            for k in keys:
                os.replace(tmp / FILE_NAMES[k], out / FILE_NAMES[k])
            tmp.rmdir()
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return final


def run(args: argparse.Namespace) -> int:
    """Run `gripper-sim simulate`; returns the exit status."""
    from ..model.engine import simulate

    try:
        inputs = build_inputs(args)
        out = Path(args.out)
        _check_out(out)
        writable_dir(out)
        trial = simulate(inputs)
    except InputError as exc:
        if args.units == "paper" and exc.field not in ("--config", "--out", "--set", "units"):
            # the record's own checks quote values in SI; say so when the user typed mm/deg
            raise InputError(
                exc.field, exc.value, f"{exc.allowed} (values in SI: m, rad)"
            ) from None
        raise
    try:
        files = write_trial_outputs(trial, out, plots=not args.no_plots)
    except OSError as exc:
        raise write_failure(out, exc, "its earlier files, if any, are unchanged") from None
    try:
        if args.json:
            sys.stdout.write(json.dumps({**trial.summary(), "files": files}) + "\n")
        else:
            sys.stdout.write(outcome_line(trial) + "\n")
            names = ", ".join(Path(p).name for p in files.values())
            sys.stdout.write(f"wrote {names} to {out}\n")
        sys.stdout.flush()
    except BrokenPipeError:  # e.g. piped into `head`: the results are written, stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    return 0
