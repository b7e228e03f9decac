"""Sweep points and specs: the cross product of axes applied to a base hand, each point keyed
by inputs, grid step and model source.
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ...errors import InputError
from ...model.params import GraspInputs
from ..sgr import DEFAULT_STEP_OVER_S, grid_starts
from .quantities import DERIVED, MAX_POINTS, Axis, Value, from_si, quantity

__all__ = [
    "model_hash",
    "point_key",
    "apply_values",
    "SweepPoint",
    "make_point",
    "check_axes",
    "SweepSpec",
]


# --------------------------------------------------------------------------- points
@functools.lru_cache(maxsize=1)
def model_hash() -> str:
    """Hash of the model's source (core, engine, grid engine, inputs): part of every key."""
    here = Path(__file__).resolve().parents[2]  # the gripper_sim package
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
