"""Running the study: resumable sweeps, start-by-start maps and typical trials."""

from __future__ import annotations

import json
import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from ...core import layout as L
from ...model.engine import Trial, simulate
from ...model.params import GraspInputs
from ..sgr import SGRResult, compute_sgr, grid_starts
from ..sweep import (
    SCHEDULER_ENV,
    Evaluator,
    LocalEvaluator,
    PointResult,
    SweepPoint,
    SweepResult,
    SweepStart,
    evaluator_for,
    model_hash,
    point_key,
    run_sweep,
    write_json_atomic,
)
from .study import MAPS_DIR, RUNS_FILE, Family, StudyConfig, _f, map_cases, study_families

__all__ = [
    "MapStore",
    "StudyRun",
    "Log",
    "run_study",
]


# --------------------------------------------------------------------------- map store
class MapStore:
    """Start-by-start grid results, one compressed .npz per point key, under `directory`."""

    def __init__(self, directory: Path) -> None:
        self.directory = directory

    def path(self, inputs: GraspInputs, step: float) -> Path:
        return self.directory / f"{point_key(inputs, step)}.npz"

    def load(self, inputs: GraspInputs, step: float) -> SGRResult | None:
        """The stored result of (inputs, step), or None (also for a damaged file)."""
        p = self.path(inputs, step)
        if not p.exists():
            return None
        grid = grid_starts(inputs, step)
        try:
            with np.load(p) as z:
                if int(z["n"]) != grid.n:
                    return None
                return SGRResult(
                    inputs=inputs,
                    grid=grid,
                    outcome=z["outcome"].astype(np.int64),
                    reason=z["reason"].astype(np.int64),
                    time=z["time"].astype(np.float64),
                    final=z["final"].astype(np.float64),
                    contact=z["contact"].astype(np.int64),
                    wall_time=float(z["wall_time"]),
                    steps=int(z["steps"]),
                )
        except (OSError, ValueError, KeyError):
            return None

    def save(self, result: SGRResult) -> None:
        self.directory.mkdir(parents=True, exist_ok=True)
        p = self.path(result.inputs, result.grid.step)
        tmp = p.with_name(f".{p.name}.tmp-{os.getpid()}")
        with tmp.open("wb") as fh:
            np.savez_compressed(
                fh,
                n=result.grid.n,
                outcome=result.outcome.astype(np.int8),
                reason=result.reason.astype(np.int8),
                time=result.time,
                final=result.final,
                contact=result.contact.astype(np.int8),
                wall_time=result.wall_time,
                steps=result.steps,
            )
        os.replace(tmp, p)

    def get(self, inputs: GraspInputs, step: float) -> tuple[SGRResult, bool]:
        """(result, reused): loaded if stored, else computed here and stored."""
        got = self.load(inputs, step)
        if got is not None:
            return got, True
        res = compute_sgr(inputs, step)
        self.save(res)
        return res, False

    def compute(self, inputs: GraspInputs, step: float) -> dict[str, Any]:
        """A `sweep.ComputeFn` that keeps the map: compute_point's summary."""
        res, _ = self.get(inputs, step)
        summary = res.summary()
        summary["model"] = model_hash()
        return summary

    def clear(self) -> None:
        if self.directory.is_dir():
            for p in self.directory.glob("*.npz"):
                p.unlink()


# --------------------------------------------------------------------------- running
@dataclass
class StudyRun:
    """Everything one run produced: sweeps, maps, drawn trials and how long each took."""

    config: StudyConfig
    families: tuple[Family, ...]
    sweeps: dict[str, dict[str, SweepResult]]
    maps: dict[str, SGRResult]
    map_points: dict[str, SweepPoint]
    trials: dict[str, Trial]
    timings: dict[str, float]  # s per family (and "maps", "trials")
    computed: dict[str, int]
    reused: dict[str, int]
    wall_time: float  # s
    executor: str
    started: str
    cpu_count: int
    command: str = ""
    previous_runs: list[dict[str, Any]] = field(default_factory=list)
    load_average: tuple[float, float] = (math.nan, math.nan)  # 1-min load, start and end

    def points(self, family: str) -> list[PointResult]:
        """Every point of a family, all parts, in plan order."""
        return [r for res in self.sweeps[family].values() for r in res.results]


Log = Callable[[str], None]


def _stderr_log(t0: float) -> Log:
    def log(msg: str) -> None:
        sys.stderr.write(f"[{time.perf_counter() - t0:7.1f} s] {msg}\n")
        sys.stderr.flush()

    return log


def _make_evaluator(scheduler: str | None, maps: MapStore) -> Evaluator:
    address = scheduler if scheduler is not None else os.environ.get(SCHEDULER_ENV) or None
    if address is None or address.strip().lower() == "local":
        return LocalEvaluator(maps.compute)
    return evaluator_for(address)


def _typical_start(res: SGRResult) -> int | None:
    """The enveloping start nearest the centroid of the enveloping region; else the
    non-enveloping one nearest its centroid; else the failed one; None if all interfere."""
    for code in (L.OUTCOME_ENVELOPING, L.OUTCOME_NON_ENVELOPING, L.OUTCOME_FAILED):
        idx = np.flatnonzero(res.outcome == code)
        if idx.size:
            cx, cy = float(res.grid.x[idx].mean()), float(res.grid.y[idx].mean())
            d = (res.grid.x[idx] - cx) ** 2 + (res.grid.y[idx] - cy) ** 2
            return int(idx[int(np.argmin(d))])
    return None


def _trial_at(res: SGRResult, k: int) -> Trial:
    return simulate(res.inputs, x_i=float(res.grid.x[k]), y_i=float(res.grid.y[k]))


def _record_run(out: Path, entry: dict[str, Any]) -> list[dict[str, Any]]:
    path = out / RUNS_FILE
    try:
        runs = json.loads(path.read_text(encoding="utf-8"))
        if not isinstance(runs, list):
            runs = []
    except (OSError, ValueError):
        runs = []
    runs.append(entry)
    write_json_atomic(path, runs)
    return runs


def run_study(
    config: StudyConfig,
    out: str | Path,
    *,
    scheduler: str | None = None,
    evaluator: Evaluator | None = None,
    resume: bool = True,
    log: Log | None = None,
    command: str = "",
) -> StudyRun:
    """Run (or resume) every sweep and map of the study into `out`; progress to `log`."""
    t0 = time.perf_counter()
    load0 = os.getloadavg()[0]
    say = log if log is not None else _stderr_log(t0)
    directory = Path(out)
    directory.mkdir(parents=True, exist_ok=True)
    maps = MapStore(directory / MAPS_DIR)
    if not resume:
        maps.clear()
    families = study_families(config)
    for fam in families:  # validation of every point before any work
        for part in fam.parts:
            part.spec().plan()
    cases = map_cases(config)
    for case in cases:
        case.point()
    ev = evaluator if evaluator is not None else _make_evaluator(scheduler, maps)
    own = evaluator is None
    total = sum(f.n_points for f in families)
    say(
        f"reproduce ({config.mode}): {len(families)} families, {total} sweep points, "
        f"{len(cases)} maps, grid steps {config.fine_over_S:g} S / {config.coarse_over_S:g} S, "
        f"executor {ev.description}, store {directory}"
    )
    sweeps: dict[str, dict[str, SweepResult]] = {}
    timings: dict[str, float] = {}
    computed: dict[str, int] = {}
    reused: dict[str, int] = {}
    try:
        for fam in families:
            tf = time.perf_counter()
            sweeps[fam.key] = {}
            for part in fam.parts:
                name = f"{fam.key}/{part.key}"
                state = {"done": 0, "total": 0, "last": time.perf_counter()}

                def started(s: SweepStart, name: str = name, state: dict[str, Any] = state) -> None:
                    state["total"] = s.total - s.reused
                    say(
                        f"{name}: {s.total} points, {s.reused} stored, "
                        f"{s.total - s.reused} to compute"
                    )

                def finished(
                    r: PointResult, name: str = name, state: dict[str, Any] = state
                ) -> None:
                    state["done"] += 1
                    now = time.perf_counter()
                    if state["done"] == state["total"] or now - state["last"] > 15.0:
                        state["last"] = now
                        say(
                            f"{name}: {state['done']}/{state['total']} computed, last "
                            f"{r.point.label()}: SGR {r.sgr:.4f}"
                        )

                res = run_sweep(
                    part.spec(),
                    directory / fam.key / part.key,
                    resume=resume,
                    evaluator=ev,
                    progress=False,
                    on_point=finished,
                    on_start=started,
                )
                sweeps[fam.key][part.key] = res
                computed[fam.key] = computed.get(fam.key, 0) + res.computed
                reused[fam.key] = reused.get(fam.key, 0) + res.reused
            timings[fam.key] = time.perf_counter() - tf
            say(f"{fam.key} done in {timings[fam.key]:.1f} s")
    finally:
        if own:
            ev.close()
    tm = time.perf_counter()
    got: dict[str, SGRResult] = {}
    points: dict[str, SweepPoint] = {}
    n_new = n_old = 0

    def add_map(key: str, p: SweepPoint) -> None:
        nonlocal n_new, n_old
        res, was = maps.get(p.inputs, p.grid_step)
        got[key], points[key] = res, p
        n_old += int(was)
        n_new += int(not was)
        say(f"map {key}: SGR {res.sgr:.4f} ({'stored' if was else f'{res.wall_time:.1f} s'})")

    for case in cases:
        add_map(case.key, case.point())
    # the smallest and largest graspable radius of each design (Fig. 22)
    for design, fam_key, part_key in (
        ("conventional", "fig16_R", "L_r_0.75"),
        ("new", "fig20_new_R", "P_2E"),
    ):
        results = sweeps[fam_key][part_key].results
        ok = [r for r in results if r.sgr > 0.0]
        if not ok:
            continue
        name = results[0].point.values[0][0]
        big = max(ok, key=lambda r: _f(r.point.value(name)))
        for which, r in (
            ("smallest", min(ok, key=lambda r: _f(r.point.value(name)))),
            ("largest", big),
        ):
            add_map(f"{design}_{which}", r.point)
        above = [r for r in results if _f(r.point.value(name)) > _f(big.point.value(name))]
        if above:  # the first radius that fails: what happens there
            add_map(f"{design}_above", min(above, key=lambda r: _f(r.point.value(name))).point)
    timings["maps"] = time.perf_counter() - tm
    computed["maps"], reused["maps"] = n_new, n_old
    tt = time.perf_counter()
    trials: dict[str, Trial] = {}
    for key, mres in got.items():
        k = _typical_start(mres)
        if k is not None:
            trials[key] = _trial_at(mres, k)
    timings["trials"] = time.perf_counter() - tt
    wall = time.perf_counter() - t0
    say(
        f"reproduce ({config.mode}): done in {wall:.1f} s "
        f"({sum(computed.values())} computed, {sum(reused.values())} reused)"
    )
    started_at = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    load = (load0, os.getloadavg()[0])
    entry = {
        "mode": config.mode,
        "finished": started_at,
        "wall_time": wall,
        "computed": sum(computed.values()),
        "reused": sum(reused.values()),
        "executor": ev.description,
        "cpu_count": os.cpu_count() or 1,
        "command": command,
        "timings": timings,
        "load_average": list(load),
    }
    runs = _record_run(directory, entry)
    return StudyRun(
        config=config,
        families=families,
        sweeps=sweeps,
        maps=got,
        map_points=points,
        trials=trials,
        timings=timings,
        computed=computed,
        reused=reused,
        wall_time=wall,
        executor=ev.description,
        started=started_at,
        cpu_count=os.cpu_count() or 1,
        command=command,
        previous_runs=runs[:-1],
        load_average=load,
    )
