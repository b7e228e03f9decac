"""Parameter sweeps of the successful grasp range: cross products, resumable, scale-out.

A sweep varies one or more *sweepable quantities* over lists or ranges and computes the
SGR (Eqs. 20-21) at every point of their cross product. A quantity is

* any `GraspInputs` field (SI inside; `to_si` converts paper units at the edge),
* an alias: `omega` (all four joint speeds), `E` (E_1 = E_2 = P_O), `T` (T_A..T_D),
* a normalised quantity of section 5 (see `DERIVED`), which keeps the other normalised
  ratios of the hand fixed: e.g. `L_r` re-splits the finger length (S - P) / 2 between
  L_L and L_U at the same span S and palm P.

Derived quantities are applied after the absolute ones, in the order of `DERIVED`
(S first: it rescales the whole hand, then the others act on the rescaled hand).

Every point is keyed by a hash of its full input set, its grid step and the model source
(`model_hash`), and stored as one JSON line in `<dir>/points.jsonl` as soon as it is
finished; `run_sweep` reuses every stored point whose key matches, so an interrupted sweep
resumes without recomputing and a changed base or grid step never reuses stale points.
Points run one after another on all local cores (`LocalEvaluator`, compute_sgr is already
parallel) or as one task each on a Dask distributed cluster (`DaskEvaluator`).
"""

from __future__ import annotations

import contextlib
import csv
import difflib
import fcntl
import functools
import hashlib
import itertools
import json
import math
import os
import re
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Protocol

import numpy as np

from ..errors import GripperSimError, InputError
from ..model.params import FIELD_UNITS, GraspInputs
from .sgr import DEFAULT_STEP_OVER_S, grid_starts

__all__ = [
    "Value",
    "Quantity",
    "DERIVED",
    "ALIASES",
    "SCHEDULER_ENV",
    "POINTS_FILE",
    "INDEX_FILE",
    "quantity",
    "sweepable_names",
    "parse_values",
    "to_si",
    "from_si",
    "display_unit",
    "nice",
    "Axis",
    "parse_axis",
    "SweepSpec",
    "SweepPoint",
    "make_point",
    "apply_values",
    "check_axes",
    "stale_count",
    "model_hash",
    "point_key",
    "PointResult",
    "PointStore",
    "DirectoryLock",
    "write_json_atomic",
    "Evaluator",
    "ComputeFn",
    "compute_point",
    "LocalEvaluator",
    "DaskEvaluator",
    "evaluator_for",
    "SweepStart",
    "SweepResult",
    "run_sweep",
    "write_outputs",
]

#: A swept value: a number (SI), a string (first_contact, torque_reference) or None
#: (F_r or mass unset).
Value = float | str | None

#: What a sweep directory held before a run: nothing, this sweep, this sweep computed by
#: another version of the model, or another sweep.
Previous = Literal["none", "same", "model", "other"]

#: Environment variable naming a Dask scheduler; `--scheduler` overrides it.
SCHEDULER_ENV = "GRIPPER_SIM_SCHEDULER"
POINTS_FILE = "points.jsonl"
INDEX_FILE = "sweep.json"
MAX_POINTS = 100_000

_STRING_FIELDS = (
    "first_contact",
    "torque_reference",
    "end_shape_lower",
    "end_shape_upper",
    "finger_interference",
)
_OPTIONAL_FIELDS = ("F_r", "mass")
_NONE_WORDS = ("none", "null")

#: Aliases: name -> (fields it sets, unit kind).
ALIASES: dict[str, tuple[tuple[str, ...], str]] = {
    "omega": (("omega_A", "omega_B", "omega_C", "omega_D"), "rad/s"),
    "E": (("E_1", "E_2", "P_O"), "length"),
    "T": (("T_A", "T_B", "T_C", "T_D"), "N m"),
}

_HAND = ("P", "L_L", "L_U", "E_1", "E_2", "P_O")


def _span(d: Mapping[str, Any]) -> float:
    return 2.0 * (float(d["L_L"]) + float(d["L_U"])) + float(d["P"])


def _apply_S(d: dict[str, Any], v: float) -> None:
    k = v / _span(d)
    for f in (*_HAND, "R"):
        d[f] = float(d[f]) * k


def _split_finger(d: dict[str, Any], S: float, P: float, L_r: float) -> None:
    finger = 0.5 * (S - P)
    d["P"] = P
    d["L_L"] = L_r * finger
    d["L_U"] = finger - L_r * finger


def _apply_P_over_S(d: dict[str, Any], v: float) -> None:
    S = _span(d)
    L_r = float(d["L_L"]) / (float(d["L_L"]) + float(d["L_U"]))
    _split_finger(d, S, v * S, L_r)


def _apply_L_r(d: dict[str, Any], v: float) -> None:
    _split_finger(d, _span(d), float(d["P"]), v)


def _apply_E_over_S(d: dict[str, Any], v: float) -> None:
    S = _span(d)
    for f in ("E_1", "E_2", "P_O"):
        d[f] = v * S


def _apply_R_over_S(d: dict[str, Any], v: float) -> None:
    d["R"] = v * _span(d)


def _apply_R_over_Rcrit(d: dict[str, Any], v: float) -> None:
    r_crit = 0.5 * (float(d["P"]) - float(d["E_1"]) - float(d["E_2"]))
    if r_crit <= 0.0:
        raise InputError(
            "R_over_Rcrit",
            v,
            f"needs P > E_1 + E_2 (R_crit = (P - E_1 - E_2)/2 = {r_crit:.4g} m)",
        )
    d["R"] = v * r_crit


@dataclass(frozen=True)
class Quantity:
    """One sweepable name: what it means, its unit kind and the fields it sets."""

    name: str
    kind: Literal["field", "alias", "derived"]
    unit: str  # "length" | "angle" | a unit string ("1", "rad/s", ...)
    writes: tuple[str, ...]  # GraspInputs fields it sets
    meaning: str
    numeric: bool = True
    lower: float | None = None  # valid range of a derived quantity
    upper: float | None = None
    lower_open: bool = True
    upper_open: bool = True
    defines: str = ""  # derived: the one thing it fixes (two axes may not fix the same)
    apply: Callable[[dict[str, Any], float], None] | None = None

    def check(self, value: Value) -> None:
        """Refuse a value outside the valid range of a derived quantity (InputError)."""
        if self.kind != "derived" or not isinstance(value, float):
            return
        lo_bad = self.lower is not None and (
            value <= self.lower if self.lower_open else value < self.lower
        )
        hi_bad = self.upper is not None and (
            value >= self.upper if self.upper_open else value > self.upper
        )
        if lo_bad or hi_bad:
            lo = "" if self.lower is None else f"{self.lower:g} {'<' if self.lower_open else '<='} "
            hi = "" if self.upper is None else f" {'<' if self.upper_open else '<='} {self.upper:g}"
            raise InputError(self.name, value, f"must satisfy {lo}{self.name}{hi}")


#: Normalised quantities of section 5, in the order they are applied.
DERIVED: dict[str, Quantity] = {
    q.name: q
    for q in (
        Quantity(
            "S",
            "derived",
            "length",
            (*_HAND, "R"),
            "span 2 (L_L + L_U) + P: rescales every hand length and R (all ratios kept)",
            lower=0.0,
            defines="scale",
            apply=_apply_S,
        ),
        Quantity(
            "P_over_S",
            "derived",
            "1",
            ("P", "L_L", "L_U"),
            "palm width P / S at the same S and L_r (E and R kept)",
            lower=0.0,
            upper=1.0,
            defines="P",
            apply=_apply_P_over_S,
        ),
        Quantity(
            "L_r",
            "derived",
            "1",
            ("L_L", "L_U"),
            "link ratio L_L / (L_L + L_U) at the same S and P",
            lower=0.0,
            upper=1.0,
            upper_open=False,
            defines="L_r",
            apply=_apply_L_r,
        ),
        Quantity(
            "E_over_S",
            "derived",
            "1",
            ("E_1", "E_2", "P_O"),
            "offset E / S, the same for both fingers and the palm (S kept)",
            lower=0.0,
            lower_open=False,
            defines="E",
            apply=_apply_E_over_S,
        ),
        Quantity(
            "R_over_S",
            "derived",
            "1",
            ("R",),
            "object radius R / S",
            lower=0.0,
            defines="R",
            apply=_apply_R_over_S,
        ),
        Quantity(
            "R_over_Rcrit",
            "derived",
            "1",
            ("R",),
            "R / R_crit with R_crit = (P - E_1 - E_2) / 2 (Eq. 24, Fig. 16)",
            lower=0.0,
            defines="R",
            apply=_apply_R_over_Rcrit,
        ),
    )
}


def _field_quantity(name: str) -> Quantity:
    if name in ALIASES:
        fields, unit = ALIASES[name]
        return Quantity(name, "alias", unit, fields, f"sets {', '.join(fields)}")
    unit = FIELD_UNITS[name]
    numeric = name not in _STRING_FIELDS
    return Quantity(name, "field", unit, (name,), "GraspInputs field", numeric=numeric)


def sweepable_names() -> list[str]:
    """Every name `quantity` accepts: fields, aliases, derived."""
    return [*FIELD_UNITS, *ALIASES, *DERIVED]


def quantity(name: str, where: str = "--param") -> Quantity:
    """The sweepable quantity called `name`; unknown names are refused with close matches."""
    if name in DERIVED:
        return DERIVED[name]
    if name in FIELD_UNITS or name in ALIASES:
        return _field_quantity(name)
    known = sweepable_names()
    lower = {k.lower(): k for k in known}
    close = difflib.get_close_matches(name.lower(), list(lower), n=3, cutoff=0.6)
    hint = (
        ("did you mean " + " or ".join(lower[c] for c in close) + "?")
        if close
        else ("sweepable: " + ", ".join(known))
    )
    raise InputError(where, name, f"unknown parameter; {hint}")


# --------------------------------------------------------------------------- values
def nice(x: float) -> float:
    """`x` rounded to 12 significant digits (0.5 + 5 * 0.05 is 0.75, not 0.7500000000000001)."""
    return float(f"{x:.12g}")


def to_si(q: Quantity, value: Value, units: str) -> Value:
    """A value typed in `units` ("si" or "paper": mm, deg) for quantity `q`, in SI."""
    if not isinstance(value, float) or units == "si":
        return value
    if q.unit == "length":
        return value * 1e-3
    if q.unit == "angle":
        return math.radians(value)
    return value


def from_si(q: Quantity, value: Value, units: str) -> Value:
    """The inverse of `to_si` (for display)."""
    if not isinstance(value, float) or units == "si":
        return value
    if q.unit == "length":
        return value * 1e3
    if q.unit == "angle":
        return math.degrees(value)
    return value


def display_unit(q: Quantity, units: str) -> str:
    """Unit text of `q` in `units` ("" for ratios)."""
    if q.unit == "length":
        return "mm" if units == "paper" else "m"
    if q.unit == "angle":
        return "deg" if units == "paper" else "rad"
    if q.unit in ("1",) or "|" in q.unit:
        return ""
    return q.unit


_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_RANGE = re.compile(rf"^\s*({_NUM})\s*:\s*({_NUM})\s*:\s*({_NUM})\s*(j?)\s*$")
_VALUES_HELP = (
    "expected a list a,b,c, a range START:STOP:STEP (STOP included when on the step) or "
    "START:STOP:COUNTj (COUNT evenly spaced values, numpy's mgrid notation)"
)


def _number(where: str, text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise InputError(where, text, _VALUES_HELP) from None
    if not math.isfinite(v):
        raise InputError(where, text, "values must be finite numbers")
    return v


def parse_values(q: Quantity, text: str, where: str = "--param") -> tuple[Value, ...]:
    """The values (as typed, not yet converted to SI) of a list or range for `q`."""
    m = _RANGE.match(text)
    if m:
        if not q.numeric:
            raise InputError(where, text, f"{q.name} takes a list of words, not a range")
        a, b, c = (float(m.group(i)) for i in (1, 2, 3))
        if m.group(4):
            n = int(c)
            if n != c or n < 1:
                raise InputError(where, text, "COUNT in START:STOP:COUNTj must be an integer >= 1")
            if n == 1:
                return (nice(a),)
            return tuple(nice(a + (b - a) * i / (n - 1)) for i in range(n))
        if not c > 0.0:
            raise InputError(where, text, "STEP in START:STOP:STEP must be > 0")
        if b < a:
            raise InputError(where, text, "STOP must be >= START in START:STOP:STEP")
        n = math.floor((b - a) / c + 1e-9) + 1
        if n > MAX_POINTS:
            raise InputError(where, text, f"gives more than {MAX_POINTS} values")
        return tuple(nice(a + i * c) for i in range(n))
    items = [t.strip() for t in text.split(",")]
    if not text.strip() or any(not t for t in items):
        raise InputError(where, text, _VALUES_HELP)
    out: list[Value] = []
    for t in items:
        if not q.numeric:
            out.append(t)
        elif q.name in _OPTIONAL_FIELDS and t.lower() in _NONE_WORDS:
            out.append(None)
        else:
            out.append(nice(_number(where, t)))
    return tuple(out)


@dataclass(frozen=True)
class Axis:
    """One swept quantity and its values (SI)."""

    name: str
    values: tuple[Value, ...]

    @property
    def quantity(self) -> Quantity:
        return quantity(self.name)

    @property
    def numeric(self) -> bool:
        return all(isinstance(v, float) for v in self.values)


def parse_axis(text: str, units: str = "si", where: str = "--param") -> Axis:
    """`NAME=VALUES` (see `parse_values`) in `units`, as an Axis in SI."""
    name, sep, rest = text.partition("=")
    name = name.strip()
    if not sep or not name:
        raise InputError(where, text, "expected NAME=VALUES, e.g. L_r=0.5:1.0:0.05")
    q = quantity(name, where)
    raw = parse_values(q, rest, f"{where} {name}")
    values = tuple(to_si(q, v, units) for v in raw)
    seen: set[str] = set()
    for v, shown in zip(values, raw, strict=True):
        k = repr(v)
        if k in seen:
            raise InputError(f"{where} {name}", shown, "is given twice")
        seen.add(k)
        q.check(v)
    return Axis(name, values)


# --------------------------------------------------------------------------- points
@functools.lru_cache(maxsize=1)
def model_hash() -> str:
    """Hash of the model's source (core, engine, grid engine, inputs): part of every key."""
    here = Path(__file__).resolve().parents[1]  # the gripper_sim package
    h = hashlib.sha256()
    files = [
        *sorted((here / "core").glob("*.py")),
        here / "model" / "engine.py",
        here / "analysis" / "sgr.py",
        here / "model" / "params.py",
    ]
    for p in files:
        h.update(p.relative_to(here).as_posix().encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def _jsonable(inputs: GraspInputs) -> dict[str, Any]:
    return inputs.as_dict("si")


def point_key(inputs: GraspInputs, grid_step: float) -> str:
    """Key of one grid evaluation: full input set (SI), grid step and model hash."""
    doc = {"inputs": _jsonable(inputs), "grid_step": grid_step, "model": model_hash()}
    text = json.dumps(doc, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def _label(values: Sequence[tuple[str, Value]], units: str = "si") -> str:
    parts = []
    for name, v in values:
        shown = from_si(quantity(name), v, units)
        parts.append(f"{name}={shown:.6g}" if isinstance(shown, float) else f"{name}={shown}")
    return ", ".join(parts)


def apply_values(base: GraspInputs, values: Sequence[tuple[str, Value]]) -> GraspInputs:
    """`base` with the swept values set: absolute ones first, then derived in DERIVED order.

    The start position is irrelevant to a grid and fixed at (0, 0), so that no start
    check refuses a point (e.g. a smaller span). Errors name the field and the point.
    """
    d = base.as_dict("si")
    d["x_i"] = 0.0
    d["y_i"] = 0.0
    given = dict(values)
    try:
        for name, v in values:
            q = quantity(name)
            if q.kind != "derived":
                for f in q.writes:
                    d[f] = v
        for name, q in DERIVED.items():
            if name in given:
                v = given[name]
                q.check(v)
                if q.apply is None or not isinstance(v, float):
                    raise InputError(name, v, "must be a number")
                q.apply(d, v)
        return GraspInputs.from_mapping(d, units="si")
    except InputError as exc:
        where = f" (at the point {_label(values)})" if values else ""
        raise InputError(exc.field, exc.value, f"{exc.allowed}{where}") from None


@dataclass(frozen=True)
class SweepPoint:
    """One point of a sweep: its swept values, full inputs, resolved grid step and key."""

    index: int
    values: tuple[tuple[str, Value], ...]
    inputs: GraspInputs
    grid_step: float  # m
    key: str

    def value(self, name: str) -> Value:
        return dict(self.values)[name]

    def label(self, units: str = "si") -> str:
        return _label(self.values, units)


def _resolve_step(inputs: GraspInputs, grid_step: float | None) -> float:
    d = DEFAULT_STEP_OVER_S * inputs.S if grid_step is None else grid_step
    grid_starts(inputs, d)  # refuses a step that does not fit the workspace
    return d


def make_point(
    base: GraspInputs,
    values: Sequence[tuple[str, Value]],
    grid_step: float | None,
    index: int = 0,
) -> SweepPoint:
    """A validated point: inputs built, grid step checked against this point's workspace."""
    inputs = apply_values(base, values)
    try:
        step = _resolve_step(inputs, grid_step)
    except InputError as exc:
        where = f" (at the point {_label(values)})" if values else ""
        raise InputError(exc.field, exc.value, f"{exc.allowed}{where}") from None
    return SweepPoint(index, tuple(values), inputs, step, point_key(inputs, step))


def check_axes(axes: Sequence[Axis]) -> None:
    """Refuse an axis given twice or two axes that set the same input."""
    names = [a.name for a in axes]
    for n in names:
        if names.count(n) > 1:
            raise InputError("--param", n, "is swept twice; give each parameter once")
    qs = [quantity(n) for n in names]
    for i, a in enumerate(qs):
        for b in qs[i + 1 :]:
            # two derived quantities compose (applied in DERIVED order) unless they fix the
            # same thing; anything else may not set a field another axis sets
            if a.kind == "derived" and b.kind == "derived":
                clash = a.defines == b.defines
            else:
                clash = bool(set(a.writes) & set(b.writes))
            if clash:
                both = sorted(set(a.writes) & set(b.writes)) or [a.defines]
                raise InputError(
                    "--param",
                    f"{a.name} and {b.name}",
                    f"both set {', '.join(both)}; sweep only one of them",
                )


@dataclass(frozen=True)
class SweepSpec:
    """A sweep: the base hand, the swept axes (cross product) and the grid step."""

    base: GraspInputs
    axes: tuple[Axis, ...]
    grid_step: float | None = None  # m; None: 0.0125 S of each point

    @property
    def n_points(self) -> int:
        return math.prod(len(a.values) for a in self.axes)

    def plan(self) -> tuple[SweepPoint, ...]:
        """Every point of the cross product, validated (InputError before any work)."""
        if not self.axes:
            raise InputError("--param", None, "give at least one parameter to sweep")
        check_axes(self.axes)
        if self.grid_step is not None and not (
            math.isfinite(self.grid_step) and self.grid_step > 0.0
        ):
            raise InputError("--grid-step", self.grid_step, "must be a positive length")
        if self.n_points > MAX_POINTS:
            raise InputError("--param", self.n_points, f"more than {MAX_POINTS} points")
        combos = itertools.product(*[[(a.name, v) for v in a.values] for a in self.axes])
        return tuple(
            make_point(self.base, combo, self.grid_step, i) for i, combo in enumerate(combos)
        )

    def describe(self) -> dict[str, Any]:
        """JSON-ready definition (the index of a sweep directory)."""
        return {
            "axes": [{"name": a.name, "values": list(a.values)} for a in self.axes],
            "base": _jsonable(self.base),
            "grid_step": self.grid_step,
            "model": model_hash(),
        }


# --------------------------------------------------------------------------- results
@dataclass(frozen=True)
class PointResult:
    """The SGR summary (SGRResult.summary(), JSON-ready) of one point."""

    point: SweepPoint
    summary: Mapping[str, Any]
    reused: bool

    @property
    def sgr(self) -> float:
        return float(self.summary["sgr"])

    @property
    def counts(self) -> dict[str, int]:
        return {k: int(v) for k, v in self.summary["counts"].items()}

    @property
    def mean_grasp_time(self) -> float:
        t = self.summary.get("mean_grasp_time")
        return math.nan if t is None else float(t)


class PointStore:
    """Finished points, one JSON line each, appended and synced as they finish."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def load(self) -> tuple[dict[str, dict[str, Any]], int]:
        """(records by key, number of damaged lines skipped, e.g. one cut by a crash)."""
        found: dict[str, dict[str, Any]] = {}
        damaged = 0
        if not self.path.exists():
            return found, 0
        with self.path.open(encoding="utf-8") as fh:
            for line in fh:
                if not line.strip():
                    continue
                try:
                    rec = json.loads(line)
                    key = rec["key"]
                    rec["summary"]["sgr"]
                except (ValueError, KeyError, TypeError):
                    damaged += 1
                    continue
                found[str(key)] = rec
        return found, damaged

    def reset(self) -> None:
        with contextlib.suppress(FileNotFoundError):
            self.path.unlink()

    def append(self, point: SweepPoint, summary: Mapping[str, Any]) -> None:
        rec = {
            "key": point.key,
            "values": dict(point.values),
            "grid_step": point.grid_step,
            "model": model_hash(),
            "inputs": _jsonable(point.inputs),
            "summary": dict(summary),
        }
        line = json.dumps(rec, separators=(",", ":")) + "\n"
        # a crash may have cut the last line: start on a fresh line so this one is whole
        with self.path.open("ab+") as fh:
            if fh.tell() > 0:
                fh.seek(-1, os.SEEK_END)
                if fh.read(1) != b"\n":
                    fh.write(b"\n")
            fh.write(line.encode())
            fh.flush()
            os.fsync(fh.fileno())


# --------------------------------------------------------------------------- evaluators
ComputeFn = Callable[[GraspInputs, float], dict[str, Any]]


def compute_point(inputs: GraspInputs, grid_step: float) -> dict[str, Any]:
    """One grid evaluation on this machine: SGRResult.summary() plus the model hash."""
    from .sgr import compute_sgr

    summary = compute_sgr(inputs, grid_step).summary()
    summary["model"] = model_hash()
    return summary


class Evaluator(Protocol):
    """Runs grid evaluations and yields each (point, summary) as it finishes."""

    description: str

    def evaluate(
        self, points: Sequence[SweepPoint]
    ) -> Iterator[tuple[SweepPoint, dict[str, Any]]]: ...

    def close(self) -> None: ...


class LocalEvaluator:
    """Points one after another, each on every local core (compute_sgr is parallel)."""

    description = "local"

    def __init__(self, compute: ComputeFn = compute_point) -> None:
        self.compute = compute

    def evaluate(self, points: Sequence[SweepPoint]) -> Iterator[tuple[SweepPoint, dict[str, Any]]]:
        for p in points:
            yield p, self.compute(p.inputs, p.grid_step)

    def close(self) -> None:
        return None


def _dask_task(
    inputs_si: dict[str, Any], grid_step: float, threads: Mapping[str, int], fixed: int | None
) -> dict[str, Any]:
    """One grid point on a Dask worker, with a numba thread count fit for that worker."""
    import numba

    n = fixed
    if n is None:
        try:
            from distributed import get_worker

            n = threads.get(get_worker().address, 1)
        except (ImportError, ValueError):
            n = 1
    n = max(1, min(int(n), int(numba.config.NUMBA_NUM_THREADS)))  # type: ignore[attr-defined]
    before = numba.get_num_threads()
    numba.set_num_threads(n)  # thread-local: affects only this task's launches
    try:
        summary = compute_point(GraspInputs.from_mapping(inputs_si, units="si"), grid_step)
    finally:
        numba.set_num_threads(before)
    summary["numba_threads"] = n
    return summary


class DaskEvaluator:
    """Each point is one task on a Dask distributed cluster; results arrive as completed.

    Numba threads per task: `task_threads` if given, else each worker host's cores
    divided by the worker threads on that host (at least 1), so that the workers of one
    host together use its cores once.
    """

    def __init__(
        self, address: str, task_threads: int | None = None, timeout: float = 10.0
    ) -> None:
        if task_threads is not None and task_threads < 1:
            raise InputError("--task-threads", task_threads, "must be >= 1")
        try:
            from distributed import Client
        except ImportError:  # pragma: no cover - distributed is a runtime requirement
            raise GripperSimError("the Dask scheduler needs the 'distributed' package") from None
        self.address = address
        self.task_threads = task_threads
        try:
            self.client = Client(address, timeout=timeout, set_as_default=False)
        except (ValueError, TypeError) as exc:
            msg = f"is not a scheduler address ({exc})"
            raise InputError("--scheduler", address, msg) from None
        except (OSError, TimeoutError) as exc:
            msg = f"cannot connect to the Dask scheduler {address}: {exc}"
            raise GripperSimError(msg) from None
        self.description = f"dask {address}"

    def _threads(self) -> dict[str, int]:
        workers: dict[str, Any] = self.client.scheduler_info(n_workers=-1)["workers"]
        cores: dict[str, int] = self.client.run(os.cpu_count, on_error="ignore")
        per_host: dict[str, int] = {}
        for info in workers.values():
            host = str(info.get("host"))
            per_host[host] = per_host.get(host, 0) + int(info.get("nthreads", 1))
        out: dict[str, int] = {}
        for addr, info in workers.items():
            c = cores.get(addr)
            share = per_host.get(str(info.get("host")), 1)
            out[addr] = max(1, int(c) // max(share, 1)) if isinstance(c, int) else 1
        return out

    def evaluate(self, points: Sequence[SweepPoint]) -> Iterator[tuple[SweepPoint, dict[str, Any]]]:
        from distributed import as_completed

        if not points:
            return
        threads = self._threads() if self.task_threads is None else {}
        by_key: dict[str, SweepPoint] = {}
        futures = []
        for p in points:
            fut = self.client.submit(
                _dask_task,
                _jsonable(p.inputs),
                p.grid_step,
                threads,
                self.task_threads,
                key=f"gripper-sim-sgr-{p.key}",
            )
            by_key[str(fut.key)] = p
            futures.append(fut)
        try:
            done = as_completed(futures, loop=self.client.loop, with_results=True)
            for fut, summary in done:
                if summary.get("model") != model_hash():
                    raise GripperSimError(
                        f"a Dask worker runs another gripper_sim model (source hash "
                        f"{summary.get('model')} vs {model_hash()} here); install the same version"
                    )
                yield by_key[str(fut.key)], summary
        finally:
            self.client.cancel([f for f in futures if not f.done()])

    def close(self) -> None:
        self.client.close()


def evaluator_for(scheduler: str | None, task_threads: int | None = None) -> Evaluator:
    """`--scheduler` (or $GRIPPER_SIM_SCHEDULER; "local" forces local) -> an Evaluator."""
    address = scheduler if scheduler is not None else os.environ.get(SCHEDULER_ENV) or None
    if address is None or address.strip().lower() == "local":
        return LocalEvaluator()
    return DaskEvaluator(address.strip(), task_threads)


# --------------------------------------------------------------------------- running
@dataclass(frozen=True)
class SweepResult:
    """Every point's result in plan order, and how the run went."""

    spec: SweepSpec
    results: tuple[PointResult, ...]
    reused: int
    computed: int
    damaged_lines: int
    previous: Previous  # what the directory held before
    executor: str
    wall_time: float  # s

    @property
    def best(self) -> PointResult:
        """The point of highest SGR (the first of equals)."""
        return max(self.results, key=lambda r: (r.sgr, -r.point.index))

    def summary(self) -> dict[str, Any]:
        """JSON-ready: definition, every point and the best, values in SI."""

        def row(r: PointResult) -> dict[str, Any]:
            return {
                "index": r.point.index,
                "values": dict(r.point.values),
                "sgr": r.sgr,
                "mean_grasp_time": r.summary.get("mean_grasp_time"),
                "counts": r.counts,
                "n_starts": r.summary.get("n_starts"),
                "grid_step": r.point.grid_step,
                "reused": r.reused,
                "key": r.point.key,
            }

        return {
            **self.spec.describe(),
            "units": "si",
            "n_points": len(self.results),
            "reused": self.reused,
            "computed": self.computed,
            "damaged_lines": self.damaged_lines,
            "previous": self.previous,
            "executor": self.executor,
            "wall_time": self.wall_time,
            "best": row(self.best),
            "points": [row(r) for r in self.results],
        }


@dataclass(frozen=True)
class SweepStart:
    """What `run_sweep` found before computing (passed to its `on_start`)."""

    directory: Path
    points_file: Path
    total: int
    reused: int
    damaged_lines: int
    previous: Previous
    cleared: bool  # resume=False removed the stored points
    executor: str
    stale: int  # stored points of another model version (source hash), never reused


class DirectoryLock:
    """An exclusive lock on a sweep directory (refuses a second writer)."""

    def __init__(self, directory: Path) -> None:
        self.path = directory / ".lock"
        self.fd = -1

    def __enter__(self) -> DirectoryLock:
        self.fd = os.open(self.path, os.O_CREAT | os.O_RDWR, 0o644)
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(self.fd)
            raise InputError(
                "--out", str(self.path.parent), "is in use by another running sweep"
            ) from None
        return self

    def __exit__(self, *exc: object) -> None:
        fcntl.flock(self.fd, fcntl.LOCK_UN)
        os.close(self.fd)


def _previous(index: Path, spec: dict[str, Any]) -> Previous:
    try:
        old = json.loads(index.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return "none"
    if old == spec:
        return "same"
    if isinstance(old, dict) and {**old, "model": spec["model"]} == spec:
        return "model"
    return "other"


def stale_count(records: Mapping[str, Mapping[str, Any]]) -> int:
    """Stored records computed by another version of the model (never reused)."""
    return sum(1 for r in records.values() if r.get("model") != model_hash())


def write_json_atomic(path: Path, doc: Any) -> None:
    """Write `doc` as JSON to `path` via a temporary file and a rename."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    os.replace(tmp, path)


def run_sweep(
    spec: SweepSpec,
    out: str | Path,
    *,
    resume: bool = True,
    evaluator: Evaluator | None = None,
    progress: bool | None = None,
    on_point: Callable[[PointResult], None] | None = None,
    on_start: Callable[[SweepStart], None] | None = None,
) -> SweepResult:
    """Compute every point of `spec` not already stored in `out` (unless resume=False).

    Validation (every point's inputs and grid) happens before anything is written.
    `on_start` gets what was found (reuse) before any computation; `on_point` is called
    after each newly computed point has been stored.
    `progress`: tqdm bar on stderr (None: only when stderr is a terminal).
    """
    from tqdm import tqdm

    points = spec.plan()
    directory = Path(out)
    if directory.exists() and not directory.is_dir():
        raise InputError("--out", str(directory), "exists and is not a directory")
    ev = evaluator if evaluator is not None else LocalEvaluator()
    t0 = time.perf_counter()
    directory.mkdir(parents=True, exist_ok=True)
    with DirectoryLock(directory):
        store = PointStore(directory / POINTS_FILE)
        if not resume:
            store.reset()
        stored, damaged = store.load()
        desc = spec.describe()
        previous = _previous(directory / INDEX_FILE, desc)
        write_json_atomic(directory / INDEX_FILE, desc)
        results: dict[int, PointResult] = {}
        todo: dict[str, list[SweepPoint]] = {}
        for p in points:
            rec = stored.get(p.key)
            if rec is not None:
                results[p.index] = PointResult(p, rec["summary"], reused=True)
            else:
                todo.setdefault(p.key, []).append(p)
        reused = len(results)
        if on_start is not None:
            on_start(
                SweepStart(
                    directory,
                    store.path,
                    len(points),
                    reused,
                    damaged,
                    previous,
                    not resume,
                    ev.description,
                    stale_count(stored),
                )
            )
        bar = tqdm(
            total=len(points),
            initial=reused,
            file=sys.stderr,
            unit="pt",
            desc="sweep",
            disable=(not sys.stderr.isatty()) if progress is None else not progress,
            dynamic_ncols=True,
        )
        try:
            for p, summary in ev.evaluate([ps[0] for ps in todo.values()]):
                store.append(p, summary)
                for same in todo[p.key]:
                    res = PointResult(same, summary, reused=False)
                    results[same.index] = res
                    bar.update(1)
                    if on_point is not None:
                        on_point(res)
                bar.set_postfix_str(f"last SGR {float(summary['sgr']):.4f}", refresh=False)
        finally:
            bar.close()
    return SweepResult(
        spec=spec,
        results=tuple(results[p.index] for p in points),
        reused=reused,
        computed=len(points) - reused,
        damaged_lines=damaged,
        previous=previous,
        executor=ev.description,
        wall_time=time.perf_counter() - t0,
    )


# --------------------------------------------------------------------------- outputs
def _profile(result: SweepResult, name: str) -> tuple[list[float], list[float], list[float]]:
    """For each value of axis `name`: the highest SGR over the other axes, and its time."""
    axis = next(a for a in result.spec.axes if a.name == name)
    vals: list[float] = []
    sgr: list[float] = []
    tt: list[float] = []
    for v in sorted(x for x in axis.values if isinstance(x, float)):
        rows = [r for r in result.results if r.point.value(name) == v]
        best = max(rows, key=lambda r: (r.sgr, -r.point.index))
        vals.append(v)
        sgr.append(best.sgr)
        tt.append(best.mean_grasp_time)
    return vals, sgr, tt


def _heat_map(result: SweepResult, a: str, b: str, path: Path, units: str) -> Path:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    qa, qb = quantity(a), quantity(b)
    ax_a = sorted(
        v for v in next(x for x in result.spec.axes if x.name == a).values if isinstance(v, float)
    )
    ax_b = sorted(
        v for v in next(x for x in result.spec.axes if x.name == b).values if isinstance(v, float)
    )
    grid = np.full((len(ax_b), len(ax_a)), np.nan)
    for r in result.results:
        va, vb = r.point.value(a), r.point.value(b)
        if isinstance(va, float) and isinstance(vb, float):
            i, j = ax_b.index(vb), ax_a.index(va)
            grid[i, j] = r.sgr if math.isnan(grid[i, j]) else max(grid[i, j], r.sgr)
    fig = Figure(figsize=(7.0, 5.0))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis", interpolation="nearest")
    fig.colorbar(
        im, ax=ax, label="SGR" + (" (max over the other axes)" if len(result.spec.axes) > 2 else "")
    )
    i, j = (int(k) for k in np.unravel_index(int(np.nanargmax(grid)), grid.shape))
    ax.plot(
        [j],
        [i],
        marker="*",
        ms=16,
        color="#c92a2a",
        mec="white",
        label=f"peak SGR {grid[i, j]:.4f}",
    )

    def ticks(vals: list[float], q: Quantity) -> list[str]:
        return [f"{from_si(q, v, units):.4g}" for v in vals]

    step_a = max(1, len(ax_a) // 12)
    step_b = max(1, len(ax_b) // 12)
    ax.set_xticks(range(0, len(ax_a), step_a), ticks(ax_a, qa)[::step_a], rotation=45)
    ax.set_yticks(range(0, len(ax_b), step_b), ticks(ax_b, qb)[::step_b])
    ua, ub = display_unit(qa, units), display_unit(qb, units)
    ax.set_xlabel(a + (f" [{ua}]" if ua else ""))
    ax.set_ylabel(b + (f" [{ub}]" if ub else ""))
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(f"SGR over {a} x {b}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return path


def _csv(result: SweepResult, path: Path) -> Path:
    names = [a.name for a in result.spec.axes]
    heads = []
    for n in names:
        u = display_unit(quantity(n), "si")
        heads.append(f"{n} [{u}]" if u else n)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with tmp.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(
            [
                "index",
                *heads,
                "sgr",
                "mean_grasp_time_s",
                "enveloping",
                "non_enveloping",
                "failed",
                "interfering",
                "n_starts",
                "grid_step_m",
                "reused",
                "key",
            ]
        )
        for r in result.results:
            c = r.counts
            mgt = r.mean_grasp_time
            w.writerow(
                [
                    r.point.index,
                    *[("" if r.point.value(n) is None else r.point.value(n)) for n in names],
                    repr(r.sgr),
                    "" if math.isnan(mgt) else repr(mgt),
                    c.get("enveloping", 0),
                    c.get("non_enveloping", 0),
                    c.get("failed", 0),
                    c.get("interfering", 0),
                    r.summary.get("n_starts"),
                    repr(r.point.grid_step),
                    int(r.reused),
                    r.point.key,
                ]
            )
    os.replace(tmp, path)
    return path


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]", "_", name)


def write_outputs(
    result: SweepResult, out: str | Path, *, plots: bool = True, units: str = "si"
) -> dict[str, str]:
    """sweep.csv, summary.json and the plots into `out`; returns name -> path.

    sweep_<name>.png per numeric axis: SGR and mean grasp time against it; with several
    axes, the highest SGR over the other axes at each value (the "peak SGR" of Fig. 12)
    and the time of that point. heatmap_<a>_<b>.png per pair of numeric axes.
    """
    from ..viz.maps import plot_sweep

    directory = Path(out)
    files: dict[str, str] = {"csv": str(_csv(result, directory / "sweep.csv"))}
    if plots:
        numeric = [a.name for a in result.spec.axes if a.numeric]
        for n in numeric:
            q = quantity(n)
            vals, sgr, tt = _profile(result, n)
            shown = [float(from_si(q, v, units)) for v in vals]  # type: ignore[arg-type]
            u = display_unit(q, units)
            p = directory / f".sweep_{_safe(n)}.png.tmp-{os.getpid()}.png"
            plot_sweep(n, shown, sgr, tt, p, unit=f" {u}" if u else "")
            final = directory / f"sweep_{_safe(n)}.png"
            os.replace(p, final)
            files[f"sweep_{n}"] = str(final)
        for a, b in itertools.combinations(numeric, 2):
            p = directory / f".heatmap.tmp-{os.getpid()}.png"
            _heat_map(result, a, b, p, units)
            final = directory / f"heatmap_{_safe(a)}_{_safe(b)}.png"
            os.replace(p, final)
            files[f"heatmap_{a}_{b}"] = str(final)
    files["summary"] = str(directory / "summary.json")
    write_json_atomic(directory / "summary.json", {**result.summary(), "files": files})
    return files
