"""What an optimisation takes and gives: bounds, settings, evaluations, the sign test."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Hashable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any, Literal, TypeVar

from ...errors import InputError
from ...model.params import GraspInputs
from ..sweep import (
    nice,
    quantity,
    to_si,
)

__all__ = [
    "Bound",
    "parse_bound",
    "OptimizeSettings",
    "Evaluation",
    "Guideline",
    "OptimizeResult",
    "sign_test",
    "step_counts",
    "neighbour_steps",
]

_T = TypeVar("_T")


Values = tuple[tuple[str, float], ...]

#: The default exploration step is never coarser than this fraction of S.
COARSE_CAP_OVER_S = 0.05


@dataclass(frozen=True)
class Bound:
    """One varied input and its search range [lo, hi] (SI)."""

    name: str
    lo: float
    hi: float

    @property
    def span(self) -> float:
        return self.hi - self.lo


def parse_bound(text: str, units: str = "si", where: str = "--vary") -> Bound:
    """`NAME=LO:HI` in `units` (si, or paper: mm, deg) as a Bound in SI."""
    name, sep, rest = text.partition("=")
    name = name.strip()
    lo_t, sep2, hi_t = rest.partition(":")
    if not sep or not name or not sep2 or ":" in hi_t:
        raise InputError(where, text, "expected NAME=LO:HI, e.g. L_r=0.5:1.0")
    q = quantity(name, where)
    if not q.numeric:
        raise InputError(where, name, "only numeric inputs can be optimised")
    try:
        lo_v, hi_v = float(lo_t), float(hi_t)
    except ValueError:
        raise InputError(f"{where} {name}", rest, "LO and HI must be numbers") from None
    if not (math.isfinite(lo_v) and math.isfinite(hi_v)) or not lo_v < hi_v:
        raise InputError(f"{where} {name}", rest, "needs finite LO < HI")
    lo, hi = float(to_si(q, nice(lo_v), units)), float(to_si(q, nice(hi_v), units))  # type: ignore[arg-type]
    q.check(lo)
    q.check(hi)
    return Bound(name, lo, hi)


@dataclass(frozen=True)
class OptimizeSettings:
    """Search settings; grid steps in m (None: 0.0125 S of each point)."""

    grid_step: float | None = None
    coarse_step: float | None = None  # exploration; None: coarse_factor x step, <= 0.05 S
    coarse_factor: float = 2.0
    explore: int | None = None  # lattice points per input; None: by dimension
    seeds: int = 2
    xtol: float = 0.01  # final spacing, as a fraction of each range
    alpha: float = 0.05  # significance of the trend statements

    def explore_count(self, dims: int) -> int:
        if self.explore is not None:
            return self.explore
        return {1: 21, 2: 9, 3: 5}.get(dims, 4)

    def check(self) -> None:
        for name, v in (("--grid-step", self.grid_step), ("--coarse-step", self.coarse_step)):
            if v is not None and not (math.isfinite(v) and v > 0.0):
                raise InputError(name, v, "must be a positive length")
        if not self.coarse_factor >= 1.0:
            raise InputError("coarse_factor", self.coarse_factor, "must be >= 1")
        if self.explore is not None and self.explore < 3:
            raise InputError("--explore", self.explore, "must be >= 3 points per input")
        if self.seeds < 1:
            raise InputError("--seeds", self.seeds, "must be >= 1")
        if not 0.0 < self.xtol < 1.0:
            raise InputError("--xtol", self.xtol, "must satisfy 0 < xtol < 1 (of each range)")
        if not 0.0 < self.alpha < 1.0:
            raise InputError("alpha", self.alpha, "must satisfy 0 < alpha < 1")


@dataclass(frozen=True)
class Evaluation:
    """One grid evaluation of the search."""

    values: Values
    stage: Literal["explore", "refine"]
    fine: bool  # at the requested grid step
    grid_step: float  # m
    sgr: float
    mean_grasp_time: float  # s, NaN without a successful grasp
    counts: Mapping[str, int]
    n_starts: int
    key: str
    reused: bool

    def value(self, name: str) -> float:
        return dict(self.values)[name]


@dataclass(frozen=True)
class Guideline:
    """One design statement and the numbers behind it."""

    axis: str  # the input it is about ("" for the joint optimum)
    kind: Literal["optimum", "ratio", "range", "trend", "time"]
    text: str
    data: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class OptimizeResult:
    """The optimum, every evaluation in order, the guidelines, and how the run went."""

    base: GraspInputs
    bounds: tuple[Bound, ...]
    settings: OptimizeSettings
    evaluations: tuple[Evaluation, ...]
    best: Evaluation
    ties: int  # other evaluations at the requested step with the same SGR
    guidelines: tuple[Guideline, ...]
    computed: int
    reused: int
    executor: str
    wall_time: float  # s

    def summary(self) -> dict[str, Any]:
        """JSON-ready: settings, optimum, guidelines and every evaluation (SI)."""

        def ev(e: Evaluation) -> dict[str, Any]:
            return {
                "values": dict(e.values),
                "stage": e.stage,
                "fine": e.fine,
                "grid_step": e.grid_step,
                "sgr": e.sgr,
                "mean_grasp_time": None if math.isnan(e.mean_grasp_time) else e.mean_grasp_time,
                "counts": dict(e.counts),
                "n_starts": e.n_starts,
                "reused": e.reused,
                "key": e.key,
            }

        return {
            "method": "coarse-to-fine lattice search (see gripper_sim.analysis.optimize)",
            "bounds": [{"name": b.name, "lo": b.lo, "hi": b.hi} for b in self.bounds],
            "settings": {
                "grid_step": self.settings.grid_step,
                "coarse_step": self.settings.coarse_step,
                "coarse_factor": self.settings.coarse_factor,
                "explore": self.settings.explore_count(len(self.bounds)),
                "seeds": self.settings.seeds,
                "xtol": self.settings.xtol,
                "alpha": self.settings.alpha,
            },
            "base": self.base.as_dict("si"),
            "units": "si",
            "optimum": ev(self.best),
            "ties": self.ties,
            "n_evaluations": len(self.evaluations),
            "computed": self.computed,
            "reused": self.reused,
            "executor": self.executor,
            "wall_time": self.wall_time,
            "guidelines": [
                {"axis": g.axis, "kind": g.kind, "text": g.text, "data": dict(g.data)}
                for g in self.guidelines
            ],
            "evaluations": [ev(e) for e in self.evaluations],
        }


# --------------------------------------------------------------------------- statistics
def sign_test(n_up: int, n_down: int) -> float:
    """Two-sided exact sign test p-value for n_up vs n_down (ties dropped); 1.0 if none."""
    n = n_up + n_down
    if n == 0:
        return 1.0
    k = min(n_up, n_down)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2.0**n
    return min(1.0, 2.0 * tail)


def step_counts(pairs: Iterable[tuple[float, float]]) -> tuple[int, int, int]:
    """(up, down, equal) over (before, after) pairs of a metric; a pair with a NaN is left
    out. The counts of `sign_test`."""
    up = down = eq = 0
    for a, b in pairs:
        if math.isnan(a) or math.isnan(b):
            continue
        if b > a:
            up += 1
        elif b < a:
            down += 1
        else:
            eq += 1
    return up, down, eq


def neighbour_steps(
    items: Iterable[_T],
    position: Callable[[_T], float],
    rest: Callable[[_T], Hashable],
    metric: Callable[[_T], float],
    keep: Callable[[float, float], bool] | None = None,
) -> tuple[int, int, int]:
    """`step_counts` of `metric` between neighbours along one axis: the items are grouped
    into lines by `rest` (their other coordinates), each line sorted by `position` (the
    coordinate on the axis), and every pair of neighbours compared; `keep(a, b)`, given a
    pair's two positions, may leave pairs out."""
    lines: dict[Hashable, list[_T]] = {}
    for item in items:
        lines.setdefault(rest(item), []).append(item)
    pairs = []
    for line in lines.values():
        line.sort(key=position)
        for a, b in itertools.pairwise(line):
            if keep is None or keep(position(a), position(b)):
                pairs.append((metric(a), metric(b)))
    return step_counts(pairs)
