"""Inputs that maximise the SGR, and design guidelines computed from the evaluated points.

Method: a coarse-to-fine lattice search on the grid engine.

SGR on a finite grid of starts is piecewise constant in every input (it counts grid
cells), so its gradient is zero almost everywhere and it has wide plateaus and small
steps. Gradient methods and Nelder-Mead stall on such plateaus; golden-section search
assumes a unimodal function, which a step function with grid noise is not; an
evolutionary search (differential evolution) copes but needs hundreds of evaluations
for one or two inputs. A lattice is deterministic, reuses every stored evaluation, sends
whole batches to a Dask cluster at once, and its evenly spread exploration points double
as the data of the design guidelines. The search runs in two stages:

1. Explore: an evenly spaced lattice of `explore` points per input (21 for one input, 9
   for two, 5 for three, else 4) over the box, at a coarse grid step (`coarse_step`, or
   `coarse_factor` x the requested step but not coarser than 0.05 S nor finer than the
   requested step) - cheap, and enough to locate the peak region.
2. Refine, at the requested grid step: from each of the best `seeds` exploration points,
   a pattern search that halves its spacing each level: the centre and its neighbours at
   +-h along every input (all 3^D - 1 neighbours for D <= 2 inputs, the 2D compass
   neighbours otherwise, clipped to the box) are evaluated, the best becomes the centre
   (a tie keeps the current centre), until h <= xtol x range on every input.

The optimum is the best evaluation at the requested step; among equal SGRs (a plateau)
the one nearest their centroid. Guidelines: the optimum (for L_r also as the link ratio
L_L:L_U), its position in the range, and trends of SGR (and mean grasp time) with each
input stated only where a two-sided sign test on adjacent exploration points along that
input is significant (p < alpha), with the counts and p-value. A trend over the whole
range is stated only when the optimum lies at an end of it; for an optimum inside the
range the two sides are tested separately; those tests are descriptive (the split point
is the maximum found, which favours a rise below it and a fall above it), and every
statement carries its counts.
"""

from __future__ import annotations

import csv
import itertools
import math
import os
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

from ..errors import InputError
from ..model.params import GraspInputs
from .sweep import (
    POINTS_FILE,
    Axis,
    DirectoryLock,
    Evaluator,
    LocalEvaluator,
    PointStore,
    SweepPoint,
    check_axes,
    display_unit,
    from_si,
    make_point,
    nice,
    quantity,
    stale_count,
    to_si,
    write_json_atomic,
)

__all__ = [
    "Bound",
    "parse_bound",
    "OptimizeSettings",
    "Evaluation",
    "Guideline",
    "OptimizeResult",
    "sign_test",
    "optimize",
    "design_guidelines",
    "plot_evaluations",
    "write_outputs",
]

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


# --------------------------------------------------------------------------- search
class _Runner:
    """Evaluates batches of (values, fine?) requests once each, stored and reused."""

    def __init__(
        self,
        base: GraspInputs,
        settings: OptimizeSettings,
        evaluator: Evaluator,
        store: PointStore | None,
        progress: bool | None,
    ) -> None:
        from tqdm import tqdm

        self.base = base
        self.settings = settings
        self.evaluator = evaluator
        self.store = store
        self.stored: dict[str, dict[str, Any]] = store.load()[0] if store else {}
        self.done: dict[str, Evaluation] = {}
        self.order: list[Evaluation] = []
        self.computed = 0
        self.reused = 0
        self.bar = tqdm(
            total=0,
            file=sys.stderr,
            unit="eval",
            desc="optimize",
            dynamic_ncols=True,
            disable=(not sys.stderr.isatty()) if progress is None else not progress,
        )

    def point(self, values: Values, fine: bool) -> SweepPoint:
        p = make_point(self.base, values, self.settings.grid_step)
        if fine:
            return p
        step = self.settings.coarse_step
        if step is None:  # coarse_factor x the step, but not coarser than 0.05 S
            cap = max(p.grid_step, COARSE_CAP_OVER_S * p.inputs.S)
            step = nice(min(self.settings.coarse_factor * p.grid_step, cap))
        return make_point(self.base, values, step)

    def run(
        self, requests: Iterable[tuple[Values, bool]], stage: Literal["explore", "refine"]
    ) -> dict[tuple[Values, bool], Evaluation]:
        """Evaluate each request (values, at the requested step?) and return them all."""
        fine_step = {}
        pts: dict[tuple[Values, bool], SweepPoint] = {}
        for values, fine in requests:
            p = self.point(values, fine)
            pts[(values, fine)] = p
            fine_step[p.key] = fine or p.grid_step == self.point(values, True).grid_step
        todo: dict[str, SweepPoint] = {}
        for p in pts.values():
            if p.key in self.done or p.key in todo:
                continue
            rec = self.stored.get(p.key)
            if rec is not None:
                self._add(p, rec["summary"], stage, fine_step[p.key], reused=True)
            else:
                todo[p.key] = p
        if todo:
            self.bar.total = (self.bar.total or 0) + len(todo)
            self.bar.refresh()
            for p, summary in self.evaluator.evaluate(list(todo.values())):
                if self.store is not None:
                    self.store.append(p, summary)
                self._add(p, summary, stage, fine_step[p.key], reused=False)
                self.bar.update(1)
        return {req: self.done[p.key] for req, p in pts.items()}

    def _add(
        self,
        p: SweepPoint,
        summary: Mapping[str, Any],
        stage: Literal["explore", "refine"],
        fine: bool,
        reused: bool,
    ) -> None:
        t = summary.get("mean_grasp_time")
        e = Evaluation(
            values=tuple((n, float(v)) for n, v in p.values),  # type: ignore[arg-type]
            stage=stage,
            fine=fine,
            grid_step=p.grid_step,
            sgr=float(summary["sgr"]),
            mean_grasp_time=math.nan if t is None else float(t),
            counts={k: int(v) for k, v in summary["counts"].items()},
            n_starts=int(summary["n_starts"]),
            key=p.key,
            reused=reused,
        )
        self.done[p.key] = e
        self.order.append(e)
        if reused:
            self.reused += 1
        else:
            self.computed += 1

    def close(self) -> None:
        self.bar.close()


def _lattice(bounds: Sequence[Bound], n: int) -> list[Values]:
    axes = [[nice(b.lo + b.span * i / (n - 1)) for i in range(n)] for b in bounds]
    return [
        tuple(zip([b.name for b in bounds], combo, strict=True))
        for combo in itertools.product(*axes)
    ]


def _dist(a: Values, b: Values, bounds: Sequence[Bound]) -> float:
    return math.sqrt(
        sum(((x - y) / bd.span) ** 2 for (_, x), (_, y), bd in zip(a, b, bounds, strict=True))
    )


def _stencil(c: Values, h: Sequence[float], bounds: Sequence[Bound]) -> list[Values]:
    dims = len(bounds)
    if dims <= 2:
        moves = [d for d in itertools.product((-1, 0, 1), repeat=dims) if any(d)]
    else:
        moves = [
            tuple((s if k == j else 0) for k in range(dims)) for j in range(dims) for s in (-1, 1)
        ]
    out: list[Values] = []
    for d in moves:
        v = tuple(
            (bd.name, nice(min(bd.hi, max(bd.lo, x + dk * hk))))
            for (_, x), dk, hk, bd in zip(c, d, h, bounds, strict=True)
        )
        if v != c and v not in out:
            out.append(v)
    return out


def _plateau_pick(evals: Sequence[Evaluation], bounds: Sequence[Bound]) -> Evaluation:
    top = max(e.sgr for e in evals)
    tied = [e for e in evals if e.sgr == top]
    centre = tuple((b.name, sum(e.value(b.name) for e in tied) / len(tied)) for b in bounds)
    return min(tied, key=lambda e: (_dist(e.values, centre, bounds), e.values))


def optimize(
    base: GraspInputs,
    bounds: Sequence[Bound],
    settings: OptimizeSettings | None = None,
    *,
    evaluator: Evaluator | None = None,
    store_dir: str | Path | None = None,
    resume: bool = True,
    progress: bool | None = None,
    on_start: Callable[[int, int, int], None] | None = None,
) -> OptimizeResult:
    """Maximise SGR over the box `bounds` for the hand and object `base`.

    Every exploration point is validated (inputs and both grid steps) before any work.
    With `store_dir`, evaluations are stored in <store_dir>/points.jsonl (the sweep
    format) and reused by later runs (resume=False clears them first, after validation).
    `on_start(n_explore, n_stored, n_stale)` is called before the first evaluation
    (stale: stored evaluations of another model version, never reused).
    """
    st = settings or OptimizeSettings()
    st.check()
    bds = tuple(bounds)
    if not bds:
        raise InputError("--vary", None, "give at least one NAME=LO:HI to optimise over")
    check_axes([Axis(b.name, (b.lo, b.hi)) for b in bds])
    n = st.explore_count(len(bds))
    if n ** len(bds) > 20_000:
        raise InputError("--explore", n, f"{n}^{len(bds)} exploration points is too many")
    lattice = _lattice(bds, n)
    ev = evaluator if evaluator is not None else LocalEvaluator()
    t0 = time.perf_counter()
    directory = None if store_dir is None else Path(store_dir)
    if directory is not None and directory.exists() and not directory.is_dir():
        raise InputError("--out", str(directory), "exists and is not a directory")
    lock: DirectoryLock | None = None
    runner = _Runner(base, st, ev, None, progress)
    try:
        for v in lattice:  # validation before any work: inputs, coarse and fine grid steps
            runner.point(v, False)
            runner.point(v, True)
        if directory is not None:
            directory.mkdir(parents=True, exist_ok=True)
            lock = DirectoryLock(directory).__enter__()
            store = PointStore(directory / POINTS_FILE)
            if not resume:
                store.reset()
            runner.store = store
            runner.stored = store.load()[0]
        if on_start is not None:
            stale = stale_count(runner.stored)
            on_start(len(lattice), len(runner.stored) - stale, stale)
        explored = runner.run([(v, False) for v in lattice], "explore")
        ranked = sorted(
            lattice,
            key=lambda v: (-explored[(v, False)].sgr, _dist(v, lattice[len(lattice) // 2], bds)),
        )
        centres = ranked[: st.seeds]
        runner.run([(c, True) for c in centres], "refine")
        h = [b.span / (n - 1) for b in bds]
        tol = [st.xtol * b.span for b in bds]
        while any(hk > tk for hk, tk in zip(h, tol, strict=True)):
            h = [hk / 2.0 if hk > tk else 0.0 for hk, tk in zip(h, tol, strict=True)]
            stencils = {c: _stencil(c, h, bds) for c in centres}
            got = runner.run([(v, True) for c in centres for v in [c, *stencils[c]]], "refine")
            new: list[Values] = []
            for c in centres:
                here = got[(c, True)].sgr
                cand = [got[(v, True)] for v in stencils[c]]
                top = max([here, *(e.sgr for e in cand)])
                if here == top:
                    nxt = c
                else:
                    nxt = min(
                        (e for e in cand if e.sgr == top),
                        key=lambda e: (_dist(e.values, c, bds), e.values),
                    ).values
                if nxt not in new:
                    new.append(nxt)
            centres = new
    finally:
        runner.close()
        if lock is not None:
            lock.__exit__(None, None, None)
    evals = tuple(runner.order)
    fine = [e for e in evals if e.fine]
    best = _plateau_pick(fine, bds)
    ties = sum(1 for e in fine if e.sgr == best.sgr) - 1
    partial = OptimizeResult(
        base=base,
        bounds=bds,
        settings=st,
        evaluations=evals,
        best=best,
        ties=ties,
        guidelines=(),
        computed=runner.computed,
        reused=runner.reused,
        executor=ev.description,
        wall_time=time.perf_counter() - t0,
    )
    return replace(partial, guidelines=design_guidelines(partial))


# --------------------------------------------------------------------------- guidelines
def _fmt(name: str, v: float, units: str = "si") -> str:
    q = quantity(name)
    shown = from_si(q, v, units)
    u = display_unit(q, units)
    return f"{name} = {shown:.4g}" + (f" {u}" if u else "")


def _num(name: str, v: float, units: str = "si") -> str:
    return _fmt(name, v, units).split(" = ", 1)[1]


def _adjacent(
    evals: Sequence[Evaluation],
    axis: str,
    metric: Callable[[Evaluation], float],
    side: Literal["all", "below", "above"] = "all",
    at: float = 0.0,
) -> tuple[int, int, int]:
    """(up, down, equal) over adjacent exploration points along `axis` (others fixed)."""
    lines: dict[Values, list[Evaluation]] = {}
    for e in evals:
        rest = tuple((n, v) for n, v in e.values if n != axis)
        lines.setdefault(rest, []).append(e)
    up = down = eq = 0
    for line in lines.values():
        line.sort(key=lambda e: e.value(axis))
        for a, b in itertools.pairwise(line):
            if side == "below" and b.value(axis) > at:
                continue
            if side == "above" and a.value(axis) < at:
                continue
            ma, mb = metric(a), metric(b)
            if math.isnan(ma) or math.isnan(mb):
                continue
            if mb > ma:
                up += 1
            elif mb < ma:
                down += 1
            else:
                eq += 1
    return up, down, eq


def _counts(up: int, down: int, eq: int, p: float) -> str:
    return f"{up} up, {down} down, {eq} equal; sign test p = {p:.3g}"


def _span_of(result: OptimizeResult, e: Evaluation) -> float:
    return make_point(result.base, e.values, e.grid_step).inputs.S


def design_guidelines(result: OptimizeResult, units: str = "si") -> tuple[Guideline, ...]:
    """Statements like section 6.2.5, each computed from the evaluated points."""
    st = result.settings
    best = result.best
    bds = result.bounds
    out: list[Guideline] = []
    where = ", ".join(_fmt(b.name, best.value(b.name), units) for b in bds)
    mgt = best.mean_grasp_time
    tt = "no successful grasp" if math.isnan(mgt) else f"mean grasp time {mgt:.3f} s"
    tie = f"; {result.ties} other evaluated point(s) at this grid step tie" if result.ties else ""
    cell = best.grid_step**2 / (0.125 * math.pi * _span_of(result, best) ** 2)
    out.append(
        Guideline(
            "",
            "optimum",
            (
                f"SGR is highest at {where}: SGR = {best.sgr:.4f} ({tt}; grid step "
                f"{best.grid_step * 1e3:.2f} mm, where one grid cell is SGR {cell:.4f}{tie})."
            ),
            {"sgr": best.sgr, "values": dict(best.values), "ties": result.ties, "cell": cell},
        )
    )
    explore = [e for e in result.evaluations if e.stage == "explore"]
    fine = [e for e in result.evaluations if e.fine]
    tied = [e for e in fine if e.sgr == best.sgr]
    step_note = (
        f"exploration lattice at grid step {explore[0].grid_step * 1e3:.2f} mm"
        if explore
        else "exploration lattice"
    )
    for b in bds:
        v = best.value(b.name)
        if b.name == "L_r":
            if v >= 1.0:
                text = "SGR is highest with no upper links (L_r = 1)."
            else:
                text = (
                    f"The lower-to-upper link ratio that maximises SGR is about "
                    f"{v / (1.0 - v):.2g}:1 (L_r = {v:.3g})."
                )
            out.append(Guideline(b.name, "ratio", text, {"L_r": v}))
        tied_v = sorted({e.value(b.name) for e in tied})
        if len(tied_v) > 1:
            lower = [
                e for e in fine if tied_v[0] < e.value(b.name) < tied_v[-1] and e.sgr < best.sgr
            ]
            shown = ", ".join(_num(b.name, t, units) for t in tied_v[:6])
            more = f" and {len(tied_v) - 6} more" if len(tied_v) > 6 else ""
            gap = (
                (
                    f"; {len(lower)} evaluated point(s) between them are lower, so the "
                    "tie is grid noise rather than a plateau"
                )
                if lower
                else ""
            )
            out.append(
                Guideline(
                    b.name,
                    "range",
                    (
                        f"The best SGR ({best.sgr:.4f}) is reached at {len(tied_v)} values of "
                        f"{b.name}: {shown}{more}{gap}."
                    ),
                    {"values": tied_v, "lower_between": len(lower)},
                )
            )
        at_edge = "lower" if v <= b.lo else "upper" if v >= b.hi else ""
        if at_edge:
            out.append(
                Guideline(
                    b.name,
                    "range",
                    (
                        f"The optimum lies at the {at_edge} end of the searched range of {b.name} "
                        f"([{_num(b.name, b.lo, units)}, {_num(b.name, b.hi, units)}]): "
                        "the maximum "
                        "may lie beyond it."
                    ),
                    {"edge": at_edge},
                )
            )
        up, down, eq = _adjacent(explore, b.name, lambda e: e.sgr)
        p = sign_test(up, down)
        data: dict[str, Any] = {"up": up, "down": down, "equal": eq, "p": p}
        if at_edge and p < st.alpha:
            # a trend over the whole range is only stated when the optimum is at an end
            verb = "rises" if up > down else "falls"
            out.append(
                Guideline(
                    b.name,
                    "trend",
                    (
                        f"SGR {verb} as {b.name} grows over the searched range "
                        f"({_counts(up, down, eq, p)}; adjacent points of the {step_note})."
                    ),
                    data,
                )
            )
        else:
            u1, d1, e1 = _adjacent(explore, b.name, lambda e: e.sgr, "below", v)
            u2, d2, e2 = _adjacent(explore, b.name, lambda e: e.sgr, "above", v)
            p1, p2 = sign_test(u1, d1), sign_test(u2, d2)
            parts = []
            if p1 < st.alpha:
                verb = "rises" if u1 > d1 else "falls"
                parts.append(
                    f"{verb} as {b.name} grows up to the optimum ({_counts(u1, d1, e1, p1)})"
                )
            if p2 < st.alpha:
                verb = "falls" if d2 > u2 else "rises"
                parts.append(f"{verb} beyond it ({_counts(u2, d2, e2, p2)})")
            data.update(below=[u1, d1, e1, p1], above=[u2, d2, e2, p2])
            if parts:
                out.append(
                    Guideline(b.name, "trend", (f"SGR {' and '.join(parts)} ({step_note})."), data)
                )
            else:
                out.append(
                    Guideline(
                        b.name,
                        "trend",
                        (
                            f"No significant trend of SGR with {b.name} at alpha = {st.alpha:g} "
                            f"({_counts(up, down, eq, p)}; below the optimum {u1} up / {d1} down, "
                            f"above it {u2} up / {d2} down; {step_note})."
                        ),
                        data,
                    )
                )
        tu, td, te = _adjacent(explore, b.name, lambda e: e.mean_grasp_time)
        tp = sign_test(tu, td)
        if tp < st.alpha:
            verb = "rises" if tu > td else "falls"
            out.append(
                Guideline(
                    b.name,
                    "time",
                    (
                        f"The mean successful grasp time {verb} as {b.name} grows "
                        f"({_counts(tu, td, te, tp)}; {step_note})."
                    ),
                    {"up": tu, "down": td, "equal": te, "p": tp},
                )
            )
        timed = [e for e in explore if not math.isnan(e.mean_grasp_time)]
        if len(bds) == 1 and len(timed) >= 3:
            slow = max(timed, key=lambda e: e.mean_grasp_time)
            out.append(
                Guideline(
                    b.name,
                    "time",
                    (
                        f"The slowest mean successful grasp of the exploration points is at "
                        f"{_fmt(b.name, slow.value(b.name), units)} ({slow.mean_grasp_time:.3f} s)."
                    ),
                    {"at": slow.value(b.name), "time": slow.mean_grasp_time},
                )
            )
    return tuple(out)


# --------------------------------------------------------------------------- outputs
def plot_evaluations(result: OptimizeResult, path: str | Path, units: str = "si") -> Path:
    """Every evaluated point (exploration and refinement) and the optimum."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.5, 4.8))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    bds = result.bounds
    qa = quantity(bds[0].name)

    def x(e: Evaluation, name: str) -> float:
        return float(from_si(quantity(name), e.value(name), units))  # type: ignore[arg-type]

    coarse = [e for e in result.evaluations if not e.fine]
    fine = [e for e in result.evaluations if e.fine]
    best = result.best
    ua = display_unit(qa, units)
    if len(bds) == 1:
        n = bds[0].name
        if coarse:
            ax.plot(
                [x(e, n) for e in coarse],
                [e.sgr for e in coarse],
                "s",
                mfc="none",
                color="#7f7f7f",
                label=f"explore, grid step {coarse[0].grid_step * 1e3:.1f} mm",
            )
        fs = sorted(fine, key=lambda e: e.value(n))
        ax.plot(
            [x(e, n) for e in fs],
            [e.sgr for e in fs],
            "o",
            color="#2b8a3e",
            label=f"grid step {best.grid_step * 1e3:.1f} mm",
        )
        ax.plot(
            [x(best, n)],
            [best.sgr],
            "*",
            ms=16,
            color="#c92a2a",
            zorder=5,
            label=f"optimum SGR {best.sgr:.4f} at {n} = {x(best, n):.4g}",
        )
        ax.set_ylabel("SGR")
    else:
        na, nb = bds[0].name, bds[1].name
        ub = display_unit(quantity(nb), units)
        allv = [e.sgr for e in result.evaluations]
        kw: dict[str, Any] = {"cmap": "viridis", "vmin": min(allv), "vmax": max(allv) or 1.0}
        if coarse:
            ax.scatter(
                [x(e, na) for e in coarse],
                [x(e, nb) for e in coarse],
                c=[e.sgr for e in coarse],
                marker="s",
                s=60,
                alpha=0.5,
                **kw,
                label=f"explore, grid step {coarse[0].grid_step * 1e3:.1f} mm",
            )
        sc = ax.scatter(
            [x(e, na) for e in fine],
            [x(e, nb) for e in fine],
            c=[e.sgr for e in fine],
            marker="o",
            s=22,
            edgecolors="black",
            linewidths=0.4,
            **kw,
            label=f"grid step {best.grid_step * 1e3:.1f} mm",
        )
        fig.colorbar(sc, ax=ax, label="SGR")
        ax.plot(
            [x(best, na)],
            [x(best, nb)],
            "*",
            ms=18,
            color="#c92a2a",
            mec="white",
            label=f"optimum SGR {best.sgr:.4f}",
        )
        ax.set_ylabel(nb + (f" [{ub}]" if ub else ""))
        if len(bds) > 2:
            ax.set_title(f"first two of {len(bds)} inputs shown", fontsize=9)
    ax.set_xlabel(bds[0].name + (f" [{ua}]" if ua else ""))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=120)
    return out


def write_outputs(
    result: OptimizeResult, out: str | Path, *, plots: bool = True, units: str = "si"
) -> dict[str, str]:
    """evaluations.csv, evaluations.png (unless plots=False) and summary.json in `out`."""
    directory = Path(out)
    directory.mkdir(parents=True, exist_ok=True)
    names = [b.name for b in result.bounds]
    heads = []
    for n in names:
        u = display_unit(quantity(n), "si")
        heads.append(f"{n} [{u}]" if u else n)
    csv_path = directory / "evaluations.csv"
    tmp = directory / f".evaluations.csv.tmp-{os.getpid()}"
    with tmp.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(
            [
                "order",
                "stage",
                "fine",
                *heads,
                "grid_step_m",
                "sgr",
                "mean_grasp_time_s",
                "enveloping",
                "n_starts",
                "reused",
                "key",
            ]
        )
        for i, e in enumerate(result.evaluations):
            w.writerow(
                [
                    i,
                    e.stage,
                    int(e.fine),
                    *[repr(e.value(n)) for n in names],
                    repr(e.grid_step),
                    repr(e.sgr),
                    "" if math.isnan(e.mean_grasp_time) else repr(e.mean_grasp_time),
                    e.counts.get("enveloping", 0),
                    e.n_starts,
                    int(e.reused),
                    e.key,
                ]
            )
    os.replace(tmp, csv_path)
    files = {"csv": str(csv_path)}
    if plots:
        png = directory / f".evaluations.png.tmp-{os.getpid()}.png"
        plot_evaluations(result, png, units)
        final = directory / "evaluations.png"
        os.replace(png, final)
        files["plot"] = str(final)
    files["summary"] = str(directory / "summary.json")
    write_json_atomic(directory / "summary.json", {**result.summary(), "files": files})
    return files
