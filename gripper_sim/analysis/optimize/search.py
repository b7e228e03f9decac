"""The optimiser: a lattice, then pattern search on the plateau of the highest SGR."""

from __future__ import annotations

import itertools
import math
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Literal

from ...errors import InputError
from ...model.params import GraspInputs
from ..sweep import (
    POINTS_FILE,
    Axis,
    DirectoryLock,
    Evaluator,
    LocalEvaluator,
    PointStore,
    SweepPoint,
    check_axes,
    make_point,
    nice,
    stale_count,
)
from .guidelines import design_guidelines
from .settings import COARSE_CAP_OVER_S, Bound, Evaluation, OptimizeResult, OptimizeSettings, Values

__all__ = ["optimize", "OptimizeStart", "refinement_bound"]


@dataclass(frozen=True)
class OptimizeStart:
    """What an optimisation is about to compute (given to `on_start`)."""

    explore: int  # exploration lattice points
    explore_stored: int  # of them, stored already (reused, not computed)
    stored: int  # stored evaluations of this model (those that match are reused)
    stale: int  # stored evaluations of another model version (never reused)
    refine_at_most: int  # refinement evaluations at the requested step, at most
    refine_cost: float  # starts of one, relative to an exploration point's

    @property
    def explore_todo(self) -> int:
        return self.explore - self.explore_stored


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
        on_evaluation: Callable[[Evaluation], None] | None = None,
    ) -> None:
        from tqdm import tqdm

        self.on_evaluation = on_evaluation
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
                if self.on_evaluation is not None:
                    self.on_evaluation(self.done[p.key])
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


def _spacings(bounds: Sequence[Bound], n: int, xtol: float) -> Iterable[list[float]]:
    """The refinement's stencil spacing per input, level by level: from the lattice's,
    halved (those still above xtol x range) until none is (0: that input is done)."""
    h = [b.span / (n - 1) for b in bounds]
    tol = [xtol * b.span for b in bounds]
    while any(hk > tk for hk, tk in zip(h, tol, strict=True)):
        h = [hk / 2.0 if hk > tk else 0.0 for hk, tk in zip(h, tol, strict=True)]
        yield h


def refinement_bound(bounds: Sequence[Bound], settings: OptimizeSettings) -> int:
    """At most how many evaluations the refinement computes at the requested step: the
    seeds, then at every level one stencil per centre (never more centres than seeds;
    stencils that overlap, or clip to the box, or points stored already make it fewer)."""
    dims = len(bounds)
    n = settings.explore_count(dims)
    seeds = min(settings.seeds, n**dims)
    stencil = 3**dims - 1 if dims <= 2 else 2 * dims
    levels = sum(1 for _ in _spacings(bounds, n, settings.xtol))
    return seeds + levels * seeds * stencil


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
    on_start: Callable[[OptimizeStart], None] | None = None,
    on_evaluation: Callable[[Evaluation], None] | None = None,
) -> OptimizeResult:
    """Maximise SGR over the box `bounds` for the hand and object `base`.

    Every exploration point is validated (inputs and both grid steps) before any work.
    With `store_dir`, evaluations are stored in <store_dir>/points.jsonl (the sweep
    format) and reused by later runs (resume=False clears them first, after validation).
    `on_start(OptimizeStart)` is called before the first evaluation (what is to be
    computed: for a time estimate), `on_evaluation(Evaluation)` after each one computed.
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
    runner = _Runner(base, st, ev, None, progress, on_evaluation)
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
            middle = lattice[len(lattice) // 2]
            coarse_at, fine_at = runner.point(middle, False), runner.point(middle, True)
            on_start(
                OptimizeStart(
                    explore=len(lattice),
                    explore_stored=sum(
                        runner.point(v, False).key in runner.stored for v in lattice
                    ),
                    stored=len(runner.stored) - stale,
                    stale=stale,
                    refine_at_most=refinement_bound(bds, st),
                    refine_cost=(coarse_at.grid_step / fine_at.grid_step)
                    ** 2,  # starts go as 1/step^2
                )
            )
        explored = runner.run([(v, False) for v in lattice], "explore")
        ranked = sorted(
            lattice,
            key=lambda v: (-explored[(v, False)].sgr, _dist(v, lattice[len(lattice) // 2], bds)),
        )
        centres = ranked[: st.seeds]
        runner.run([(c, True) for c in centres], "refine")
        for h in _spacings(bds, n, st.xtol):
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
