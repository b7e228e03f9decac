"""The time estimate of a long run of evaluations (`sweep`, `optimize`), on stderr.

The run says what it will compute, in stages (a sweep: one; an optimisation: the
exploration lattice, then at most so many refinement evaluations at the finer grid
step); the first evaluation computed is the calibration: its wall time, scaled by each
stage's relative cost, gives one line with the estimate for the rest.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass

__all__ = ["Stage", "Estimate"]


@dataclass(frozen=True)
class Stage:
    """Evaluations of one stage still to compute."""

    count: int
    label: str = ""  # what they are, e.g. "exploration points" ("": a single stage)
    cost: float = 1.0  # the time of one, relative to one of the first stage
    at_most: bool = False  # `count` is an upper bound


class Estimate:
    """`on_point` of a run: after the first computed evaluation, one line on stderr with
    the time it took and the estimate for the others (nothing if there are none)."""

    def __init__(self, what: str, unit: str = "point") -> None:
        self.what = what
        self.unit = unit
        self.t0 = time.perf_counter()
        self.stages: tuple[Stage, ...] = ()
        self.told = False

    def started(self, *stages: Stage | int) -> None:
        """The work starts now: `stages` in order (an int: that many, one stage)."""
        self.stages = tuple(s if isinstance(s, Stage) else Stage(s) for s in stages)
        self.t0 = time.perf_counter()

    def line(self, first: float, stage: int = 0) -> str | None:
        """The estimate after the first evaluation (of `stage`) took `first` s."""
        if not self.stages:
            return None
        per_cost = first / self.stages[stage].cost
        parts = []
        for k, s in enumerate(self.stages):
            n = s.count - int(k == stage)
            if n <= 0:
                continue
            about = "up to" if s.at_most else "about"
            what = f" {s.label}" if s.label else ""
            if k == stage:
                count = f"up to {n} more" if s.at_most else f"the other {n}"
            else:
                count = f"up to {n}" if s.at_most else str(n)
            parts.append(f"{about} {per_cost * s.cost * n:.0f} s for {count}{what}")
        if not parts:
            return None
        return f"{self.what}: the first {self.unit} took {first:.1f} s; " + ", then ".join(parts)

    def point(self, _result: object, stage: int = 0) -> None:
        """One evaluation of `stage` is done (the first one gives the estimate)."""
        if self.told:
            return
        self.told = True
        text = self.line(time.perf_counter() - self.t0, stage)
        if text is not None:
            print(text, file=sys.stderr, flush=True)
