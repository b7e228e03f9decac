"""The paper's design study (sections 5-7, Figs. 11-22): definition, runner, analysis.

`study_families(config)` defines every sweep of the study as resumable `SweepSpec`s (one
store per part under the output directory), `map_cases(config)` the single hands whose
start-by-start maps are drawn (Figs. 15, 21, 22). `run_study` runs them (locally or on a
Dask cluster), `analyse` turns the stored points into the numbers of the paper's
headline results, `write_figures` draws them and `render_document` writes the comparison
(docs/REPRODUCTION.md): every number in it is computed from the run.
Every hand keeps the span S = 400 mm of Table 2; the other lengths are set through the
normalised quantities of `gripper_sim.analysis.sweep` (L_r, E_over_S, P_over_S, R_over_S,
R_over_Rcrit), so each figure varies exactly what the paper varies.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from ..core import layout as L
from ..model.engine import Trial, simulate
from ..model.params import GraspInputs
from .optimize import sign_test
from .options_study import options_section
from .sgr import SGRResult, compute_sgr, grid_starts, q_grasp
from .sweep import (
    SCHEDULER_ENV,
    Axis,
    Evaluator,
    LocalEvaluator,
    PointResult,
    SweepPoint,
    SweepResult,
    SweepSpec,
    SweepStart,
    evaluator_for,
    make_point,
    model_hash,
    nice,
    point_key,
    run_sweep,
    write_json_atomic,
)

__all__ = [
    "StudyConfig",
    "FULL",
    "QUICK",
    "Part",
    "Family",
    "MapCase",
    "conventional_base",
    "new_design_base",
    "t_max_for",
    "study_families",
    "map_cases",
    "MapStore",
    "StudyRun",
    "run_study",
    "Profile",
    "profile",
    "adjacent_pairs",
    "Trend",
    "trend",
    "monotone_steps",
    "critical_omega",
    "Crescent",
    "crescent",
    "RadiusRange",
    "radius_range",
    "OmegaCurve",
    "LrOptimum",
    "Analysis",
    "analyse",
    "summary_json",
    "FIGURES",
    "draw_map",
    "draw_final",
    "write_figures",
    "HEADLINES",
    "Row",
    "headline_rows",
    "render_document",
    "RUNS_FILE",
]

RUNS_FILE = "runs.json"
MAPS_DIR = "maps"


def _seq(a: float, b: float, step: float) -> tuple[float, ...]:
    n = math.floor((b - a) / step + 1e-9) + 1
    return tuple(nice(a + i * step) for i in range(n))


# --------------------------------------------------------------------------- definition
@dataclass(frozen=True)
class StudyConfig:
    """Grid steps (fractions of S) and value lists of every figure of the study."""

    mode: str
    fine_over_S: float  # headline numbers (the paper's Delta = 0.0125 S)
    coarse_over_S: float  # large families
    L_r: tuple[float, ...]  # Figs. 11-13 (0.05 to 1.00)
    E_over_S: tuple[float, ...]  # Fig. 12 (0 to 0.06)
    mu_S: tuple[float, ...]  # Fig. 13 (0 to 1)
    omega: tuple[float, ...]  # Fig. 14, rad/s
    omega_mu_S: tuple[float, ...]  # Fig. 14 curves
    omega_L_r: tuple[float, ...]  # Fig. 14: the peak is taken over these L_r
    R_over_Rcrit: tuple[float, ...]  # Fig. 16, conventional hand
    R_check_over_Rcrit: tuple[float, ...]  # the L_r optimum at other R (section 6.3.1)
    P_over_S: tuple[float, ...]  # Figs. 18-19
    R_over_S: tuple[float, ...]  # Figs. 18-19
    P_check_L_r: tuple[float, ...]  # the L_r optimum at other P (section 6.3.2)
    new_R_over_S: tuple[float, ...]  # the new design's radius range (Figs. 20, 22)
    compare_R_over_S: tuple[float, ...] = (0.15, 0.10, 0.05)  # Fig. 21
    omega_tolerance: float = 0.02  # critical omega: SGR within this fraction of its max
    nylon_mu_S: float = 0.56  # section 6.2.5
    nylon_omega: float = 0.8  # rad/s
    high_mu_above: float = 0.8  # Fig. 13: F_r = high_mu_F_r for mu_S above this
    high_mu_F_r: float = 0.8
    t_max_unit: float = 10.0  # s: the time cap at omega = 1 rad/s (engine default)

    @property
    def grid_steps(self) -> dict[str, float]:
        return {"fine": self.fine_over_S, "coarse": self.coarse_over_S}


FULL = StudyConfig(
    mode="full",
    fine_over_S=0.0125,
    coarse_over_S=0.025,
    L_r=_seq(0.05, 1.0, 0.05),
    E_over_S=(0.0, 0.0025, 0.005, *_seq(0.01, 0.06, 0.01)),
    mu_S=(0.0, 0.1, 0.2, 0.31, 0.4, 0.5, 0.56, 0.6, 0.7, 0.8, 0.9, 1.0),
    omega=(0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.2, 1.5, 2.0, 3.0),
    omega_mu_S=(0.31, 0.56, 0.8),
    omega_L_r=(0.75, 0.8, 0.85),
    R_over_Rcrit=(0.125, 0.5, 0.9, *_seq(1.0, 3.5, 0.1)),
    R_check_over_Rcrit=(1.25, 1.75, 2.25, 2.75),
    P_over_S=(0.04, 0.08, 0.12, 0.16, 0.2),
    R_over_S=_seq(0.01, 0.29, 0.02),
    P_check_L_r=_seq(0.5, 1.0, 0.05),
    new_R_over_S=_seq(0.01, 0.3, 0.01),
)

QUICK = StudyConfig(
    mode="quick",
    fine_over_S=0.025,
    coarse_over_S=0.05,
    L_r=(0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.75, 0.8, 0.85, 0.9, 1.0),
    E_over_S=(0.0, 0.005, 0.02, 0.04, 0.06),
    mu_S=(0.0, 0.2, 0.31, 0.56, 0.8, 0.9, 1.0),
    omega=(0.3, 0.6, 0.8, 1.0, 1.5, 2.0),
    omega_mu_S=(0.31, 0.56, 0.8),
    omega_L_r=(0.75, 0.85),
    R_over_Rcrit=(0.25, 0.75, *_seq(1.0, 3.5, 0.25)),
    R_check_over_Rcrit=(1.5, 2.5),
    P_over_S=(0.04, 0.12, 0.2),
    R_over_S=_seq(0.01, 0.29, 0.04),
    P_check_L_r=(0.6, 0.7, 0.75, 0.8, 0.85, 0.9),
    new_R_over_S=_seq(0.01, 0.29, 0.04),
)


@dataclass(frozen=True)
class Part:
    """One cross-product sweep of a family, stored in its own directory."""

    key: str
    base: GraspInputs
    axes: tuple[Axis, ...]
    grid_over_S: float

    @property
    def grid_step(self) -> float:
        return self.grid_over_S * self.base.S

    def spec(self) -> SweepSpec:
        return SweepSpec(self.base, self.axes, self.grid_step)


@dataclass(frozen=True)
class Family:
    """The sweeps behind one figure (or one check of a statement of the paper)."""

    key: str
    figure: str
    title: str
    parts: tuple[Part, ...]

    @property
    def n_points(self) -> int:
        return sum(p.spec().n_points for p in self.parts)


@dataclass(frozen=True)
class MapCase:
    """One hand whose start-by-start map is kept: `values` applied to `base`."""

    key: str
    title: str
    base: GraspInputs
    values: tuple[tuple[str, float], ...]
    grid_over_S: float

    def point(self) -> SweepPoint:
        return make_point(self.base, self.values, self.grid_over_S * self.base.S)


def conventional_base() -> GraspInputs:
    """Table 2: P = 0.2 S, L_r = 0.75, E = 0.02 S, R = R_char = 0.1 S, S = 400 mm."""
    return GraspInputs()


def new_design_base() -> GraspInputs:
    """The new design of Fig. 20 at the same span: P = 2E, L_r = 0.75 (E = 0.02 S)."""
    ref = GraspInputs()
    e_over_s = ref.E_1 / ref.S
    return GraspInputs.normalised(
        S=ref.S,
        L_r=ref.L_r,
        E_over_S=e_over_s,
        P_over_S=2.0 * e_over_s,
        R_over_S=ref.R / ref.S,
        F_r=0.4,
    )


def t_max_for(omega: float, unit: float = 10.0) -> float:
    """Time cap at joint speed omega: `unit` s at 1 rad/s, scaled by 1/omega below it."""
    return unit * max(1.0, 1.0 / omega)


def _axis(name: str, values: Iterable[float]) -> Axis:
    return Axis(name, tuple(nice(float(v)) for v in values))


def study_families(config: StudyConfig) -> tuple[Family, ...]:
    """Every sweep of the study, in the order they run."""
    c = config
    ref = conventional_base()
    fine, coarse = c.fine_over_S, c.coarse_over_S
    lr = _axis("L_r", c.L_r)
    low = [m for m in c.mu_S if m <= c.high_mu_above]
    high = [m for m in c.mu_S if m > c.high_mu_above]
    fig13 = [Part(f"F_r_{ref.F_r:g}", ref, (_axis("mu_S", low), lr), coarse)] if low else []
    if high:
        fig13.append(
            Part(
                f"F_r_{c.high_mu_F_r:g}",
                ref.replace(F_r=c.high_mu_F_r),
                (_axis("mu_S", high), lr),
                coarse,
            )
        )
    fig14 = tuple(
        Part(
            f"omega_{w:g}",
            ref.replace(t_max=t_max_for(w, c.t_max_unit)),
            (_axis("omega", (w,)), _axis("mu_S", c.omega_mu_S), _axis("L_r", c.omega_L_r)),
            fine,
        )
        for w in c.omega
    )
    new = new_design_base()
    return (
        Family(
            "fig11_L_r",
            "Fig. 11",
            "SGR and mean grasp time vs L_r",
            (
                Part("impulse", ref, (lr,), fine),
                Part("paper", ref.replace(first_contact="paper"), (lr,), fine),
            ),
        ),
        Family(
            "fig12_E",
            "Fig. 12",
            "peak SGR vs the offset E (E_1 = E_2 = P_O)",
            (Part("all", ref, (_axis("E_over_S", c.E_over_S), lr), coarse),),
        ),
        Family("fig13_mu_S", "Fig. 13", "peak SGR and grasp time vs mu_S", tuple(fig13)),
        Family("fig14_omega", "Fig. 14", "SGR vs omega for several mu_S", fig14),
        Family(
            "fig16_R",
            "Fig. 16",
            "SGR vs R / R_crit, conventional hand",
            (Part("L_r_0.75", ref, (_axis("R_over_Rcrit", c.R_over_Rcrit),), fine),),
        ),
        Family(
            "fig16_R_L_r",
            "Sec. 6.3.1",
            "the L_r optimum at other radii",
            (Part("all", ref, (_axis("R_over_Rcrit", c.R_check_over_Rcrit), lr), coarse),),
        ),
        Family(
            "fig18_P_R",
            "Figs. 18-19",
            "SGR vs P and R at L_r = 0.75",
            (
                Part(
                    "all", ref, (_axis("P_over_S", c.P_over_S), _axis("R_over_S", c.R_over_S)), fine
                ),
            ),
        ),
        Family(
            "fig18_P_L_r",
            "Sec. 6.3.2",
            "the L_r optimum at other palm widths",
            (
                Part(
                    "all", ref, (_axis("P_over_S", c.P_over_S), _axis("L_r", c.P_check_L_r)), coarse
                ),
            ),
        ),
        Family(
            "fig20_new_R",
            "Figs. 20, 22",
            "the new design P = 2E: SGR vs R",
            (Part("P_2E", new, (_axis("R_over_S", c.new_R_over_S),), fine),),
        ),
    )


def map_cases(config: StudyConfig) -> tuple[MapCase, ...]:
    """The hands whose maps are drawn: reference (both first-contact readings), nylon,
    and the conventional and new designs at the radii of Fig. 21."""
    c = config
    ref = conventional_base()
    new = new_design_base()
    cases = [
        MapCase(
            "reference_impulse",
            "reference inputs (Table 2), first_contact = impulse",
            ref,
            (),
            c.fine_over_S,
        ),
        MapCase(
            "reference_paper",
            "reference inputs (Table 2), first_contact = paper",
            ref.replace(first_contact="paper"),
            (),
            c.fine_over_S,
        ),
        MapCase(
            "nylon",
            f"nylon: mu_S = {c.nylon_mu_S:g}, omega = {c.nylon_omega:g} rad/s",
            ref.replace(t_max=t_max_for(c.nylon_omega, c.t_max_unit)),
            (("mu_S", c.nylon_mu_S), ("omega", c.nylon_omega)),
            c.fine_over_S,
        ),
    ]
    for r in c.compare_R_over_S:
        cases.append(
            MapCase(
                f"conventional_R{r:g}",
                f"conventional design, R = {r:g} S",
                ref,
                (("R_over_S", r),),
                c.fine_over_S,
            )
        )
        cases.append(
            MapCase(
                f"new_R{r:g}",
                f"new design (P = 2E), R = {r:g} S",
                new,
                (("R_over_S", r),),
                c.fine_over_S,
            )
        )
    return tuple(cases)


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


# --------------------------------------------------------------------------- analysis
def _f(v: Any) -> float:
    return float(v) if isinstance(v, int | float) else math.nan


@dataclass(frozen=True)
class Profile:
    """For each value of one quantity: the peak SGR over L_r, where, and its grasp time."""

    name: str
    values: tuple[float, ...]
    peak: tuple[float, ...]
    argmax: tuple[tuple[float, ...], ...]  # every L_r that reaches the peak
    time: tuple[float, ...]  # s, mean successful grasp time at the peak (NaN: none)

    def at(self, v: float) -> int:
        return min(range(len(self.values)), key=lambda i: abs(self.values[i] - v))


def profile(points: Sequence[PointResult], name: str, over: str = "L_r") -> Profile:
    """Peak of SGR over `over` at each value of `name` (other axes must be fixed)."""
    groups: dict[float, list[PointResult]] = {}
    for r in points:
        groups.setdefault(_f(r.point.value(name)), []).append(r)
    vals, peak, arg, tt = [], [], [], []
    for v in sorted(groups):
        rows = groups[v]
        top = max(r.sgr for r in rows)
        has = any(n == over for n, _ in rows[0].point.values)
        tied = sorted(_f(r.point.value(over)) for r in rows if r.sgr == top) if has else []
        best = min((r for r in rows if r.sgr == top), key=lambda r: r.point.index)
        vals.append(v)
        peak.append(top)
        arg.append(tuple(tied) if top > 0.0 else ())
        tt.append(best.mean_grasp_time)
    return Profile(name, tuple(vals), tuple(peak), tuple(arg), tuple(tt))


def adjacent_pairs(
    points: Sequence[PointResult], axis: str, metric: Callable[[PointResult], float]
) -> tuple[int, int, int]:
    """(up, down, equal) of `metric` between neighbours along `axis`, other axes fixed."""
    lines: dict[tuple[Any, ...], list[PointResult]] = {}
    for r in points:
        rest = tuple((n, v) for n, v in r.point.values if n != axis)
        lines.setdefault(rest, []).append(r)
    up = down = eq = 0
    for line in lines.values():
        line.sort(key=lambda r: _f(r.point.value(axis)))
        for a, b in itertools.pairwise(line):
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


@dataclass(frozen=True)
class Trend:
    """A sign test of a metric along an axis: counts, p-value and the verdict."""

    up: int
    down: int
    equal: int
    p: float
    alpha: float = 0.05

    @property
    def verdict(self) -> str:
        if self.p >= self.alpha:
            return "no significant trend"
        return "rises" if self.up > self.down else "falls"

    @property
    def phrase(self) -> str:
        """'rises', 'falls' or 'shows no significant trend'."""
        v = self.verdict
        return "shows no significant trend" if v == "no significant trend" else v

    def text(self) -> str:
        return (
            f"{self.up} up, {self.down} down, {self.equal} equal between neighbours; "
            f"sign test p = {self.p:.2g}"
        )


def trend(
    points: Sequence[PointResult], axis: str, metric: Callable[[PointResult], float]
) -> Trend:
    """Sign test of `metric` between neighbouring points along `axis`."""
    u, d, e = adjacent_pairs(points, axis, metric)
    return Trend(u, d, e, sign_test(u, d))


def monotone_steps(values: Sequence[float]) -> tuple[int, int, int]:
    """(rises, falls, equal) between consecutive entries (NaN skipped)."""
    up = down = eq = 0
    for a, b in itertools.pairwise(values):
        if math.isnan(a) or math.isnan(b):
            continue
        up += int(b > a)
        down += int(b < a)
        eq += int(b == a)
    return up, down, eq


def critical_omega(
    omegas: Sequence[float], sgr: Sequence[float], tolerance: float
) -> tuple[float | None, float | None, float]:
    """(omega_crit, interpolated crossing, max SGR): omega_crit is the highest omega of the
    list such that SGR stays >= (1 - tolerance) max SGR at it and every lower omega; the
    crossing interpolates linearly to the next omega (None if none falls below)."""
    order = sorted(range(len(omegas)), key=lambda i: omegas[i])
    w = [float(omegas[i]) for i in order]
    s = [float(sgr[i]) for i in order]
    top = max(s) if s else 0.0
    if top <= 0.0:
        return None, None, 0.0
    thr = (1.0 - tolerance) * top
    last = None
    for k in range(len(w)):
        if s[k] < thr:
            break
        last = k
    if last is None:
        return None, None, top
    cross = None
    if last + 1 < len(w):
        a, b = s[last], s[last + 1]
        frac = (a - thr) / (a - b) if a != b else 0.0
        cross = w[last] + frac * (w[last + 1] - w[last])
    return w[last], cross, top


@dataclass(frozen=True)
class Crescent:
    """The shape of a successful region: its edges in y against |x| (Fig. 15)."""

    n: int
    columns: int  # grid columns |x_i| with a successful start
    top_slope: float  # d y_top / d |x_i|: the upper edge (highest successful y per column)
    bottom_slope: float  # the same for the lower edge
    top_centre: float  # m, upper edge in the column nearest the centreline
    top_outer: float  # m, upper edge in the outermost column
    clipped: int  # columns whose lower edge is the lowest start free of the hand
    x_max: float  # m, largest |x_i| of a successful start

    @property
    def shape(self) -> str:
        """'crescent', 'dome' (the lower edge is the interference band) or 'other'."""
        if self.columns < 3 or math.isnan(self.top_slope):
            return "other"
        if self.top_slope >= 0.0:
            return "other"
        if 2 * self.clipped >= self.columns:
            return "dome"
        return "crescent" if self.bottom_slope < 0.0 else "other"


def crescent(res: SGRResult) -> Crescent:
    """The upper and lower edges of the successful region against |x| (Fig. 15)."""
    ok = res.outcome == L.OUTCOME_ENVELOPING
    free = res.outcome != L.OUTCOME_INTERFERING
    ax = np.round(np.abs(res.grid.x) / res.grid.step * 2.0).astype(np.int64)
    cols = sorted(set(ax[ok].tolist()))
    if not cols:
        return Crescent(0, 0, math.nan, math.nan, math.nan, math.nan, 0, math.nan)
    xs, tops, bots, clipped = [], [], [], 0
    for c in cols:
        sel = ok & (ax == c)
        y = res.grid.y[sel]
        lowest_free = float(res.grid.y[free & (ax == c)].min())
        xs.append(c * res.grid.step / 2.0)
        tops.append(float(y.max()))
        bots.append(float(y.min()))
        clipped += int(bots[-1] <= lowest_free + 1e-12)
    if len(cols) >= 2:
        top_slope = float(np.polyfit(xs, tops, 1)[0])
        bottom_slope = float(np.polyfit(xs, bots, 1)[0])
    else:
        top_slope = bottom_slope = math.nan
    return Crescent(
        int(np.count_nonzero(ok)),
        len(cols),
        top_slope,
        bottom_slope,
        tops[0],
        tops[-1],
        clipped,
        xs[-1],
    )


@dataclass(frozen=True)
class RadiusRange:
    """Radii of a sweep with SGR > 0, Q_grasp (Eq. 22) and the brackets of the ends."""

    r_over_s: tuple[float, ...]
    sgr: tuple[float, ...]
    q: float
    r_min: float  # / S, smallest radius tried with SGR > 0 (0 if none)
    r_max: float
    below_min: float | None  # / S, largest radius tried below r_min (SGR = 0), if any
    above_max: float | None  # / S, smallest radius tried above r_max
    gaps: tuple[float, ...]  # radii inside [r_min, r_max] with SGR = 0

    @property
    def any(self) -> bool:
        return self.r_max > 0.0


def radius_range(r_over_s: Sequence[float], sgr: Sequence[float]) -> RadiusRange:
    """Q_grasp and the SGR > 0 range of a radius sweep (sorted by radius)."""
    order = sorted(range(len(r_over_s)), key=lambda i: r_over_s[i])
    r = [float(r_over_s[i]) for i in order]
    s = [float(sgr[i]) for i in order]
    q, lo, hi = q_grasp(r, s)
    below = max((x for x in r if x < lo), default=None) if hi > 0 else None
    above = min((x for x in r if x > hi), default=None) if hi > 0 else None
    gaps = tuple(x for x, v in zip(r, s, strict=True) if lo < x < hi and v <= 0.0)
    return RadiusRange(tuple(r), tuple(s), q, lo, hi, below, above, gaps)


@dataclass(frozen=True)
class OmegaCurve:
    """Fig. 14 for one mu_S: the peak SGR over L_r at each omega and omega_crit."""

    mu_S: float
    profile: Profile
    crit: float | None
    crossing: float | None
    top: float


@dataclass(frozen=True)
class LrOptimum:
    """Where SGR peaks along L_r in one case of a family."""

    family: str
    case: str
    argmax: tuple[float, ...]
    peak: float
    full_range: bool  # L_r swept over the figure's whole list


@dataclass
class Analysis:
    """Every number the document reports, computed from a StudyRun."""

    run: StudyRun
    ref: dict[str, SGRResult]
    fig11: dict[str, Profile]  # first_contact -> SGR(L_r); `values` are L_r
    fig11_slowest: dict[str, float]
    fig12: Profile
    fig12_trend: Trend
    fig12_trend_positive: Trend  # E > 0 only
    fig13: Profile
    fig13_F_r: dict[float, float]
    fig13_trend: Trend
    fig13_time_trend: Trend
    fig14: tuple[OmegaCurve, ...]
    nylon: SGRResult
    nylon_crescent: Crescent
    r_crit_over_s: float
    fig16: RadiusRange
    fig16_zero_below_crit: bool
    fig16_positive_below_crit: tuple[float, ...]  # R / S at or below R_crit with SGR > 0
    fig18: dict[float, RadiusRange]  # P/S -> range
    fig18_trend: Trend  # SGR along P at fixed R
    new_design: RadiusRange
    lr_optima: tuple[LrOptimum, ...]
    compare: dict[str, SGRResult]
    enveloping_contacts: dict[str, dict[str, int]]  # map -> contact set -> count


def _profile_1d(points: Sequence[PointResult], name: str) -> Profile:
    rows = sorted(points, key=lambda r: _f(r.point.value(name)))
    return Profile(
        name,
        tuple(_f(r.point.value(name)) for r in rows),
        tuple(r.sgr for r in rows),
        tuple(() for _ in rows),
        tuple(r.mean_grasp_time for r in rows),
    )


def _contact_sets(res: SGRResult) -> dict[str, int]:
    from ..model.engine import contact_bodies

    out: dict[str, int] = {}
    for m in res.contact[res.outcome == L.OUTCOME_ENVELOPING]:
        k = "+".join(contact_bodies(int(m)))
        out[k] = out.get(k, 0) + 1
    return dict(sorted(out.items(), key=lambda kv: -kv[1]))


def _lr_cases(
    fam: str, points: Sequence[PointResult], by: str, full: bool, fmt: Callable[[float], str]
) -> list[LrOptimum]:
    out = []
    groups: dict[tuple[Any, ...], list[PointResult]] = {}
    for r in points:
        groups.setdefault(tuple((n, v) for n, v in r.point.values if n != "L_r"), []).append(r)
    for key, rows in groups.items():
        top = max(r.sgr for r in rows)
        if top <= 0.0:
            continue
        tied = tuple(sorted(_f(r.point.value("L_r")) for r in rows if r.sgr == top))
        label = ", ".join(
            fmt(_f(v)) if n == by else f"{n} = {v:g}" for n, v in key if isinstance(v, float)
        )
        out.append(LrOptimum(fam, label, tied, top, full))
    return out


def analyse(run: StudyRun) -> Analysis:
    """The numbers of every headline result and figure, from the stored points."""
    c = run.config
    fig11 = {
        k: _profile_1d(run.sweeps["fig11_L_r"][k].results, "L_r") for k in run.sweeps["fig11_L_r"]
    }
    slowest = {}
    for k, p in fig11.items():
        timed = [(t, v) for v, t in zip(p.values, p.time, strict=True) if not math.isnan(t)]
        slowest[k] = max(timed)[1] if timed else math.nan
    p12 = run.points("fig12_E")
    p13 = run.points("fig13_mu_S")
    f_r = {_f(r.point.value("mu_S")): float(r.point.inputs.F_r or math.nan) for r in p13}
    curves = []
    p14 = run.points("fig14_omega")
    for mu in c.omega_mu_S:
        rows = [r for r in p14 if abs(_f(r.point.value("mu_S")) - mu) < 1e-12]
        prof = profile(rows, "omega")
        crit, cross, top = critical_omega(prof.values, prof.peak, c.omega_tolerance)
        curves.append(OmegaCurve(mu, prof, crit, cross, top))
    ref = conventional_base()
    r_crit = 0.5 * (ref.P - ref.E_1 - ref.E_2) / ref.S
    p16 = run.sweeps["fig16_R"]["L_r_0.75"].results
    r16 = [_f(r.point.value("R_over_Rcrit")) * r_crit for r in p16]
    fig16 = radius_range(r16, [r.sgr for r in p16])
    below = [(x, r.sgr) for x, r in zip(r16, p16, strict=True) if x <= r_crit * (1 + 1e-9)]
    p18 = run.points("fig18_P_R")
    fig18: dict[float, RadiusRange] = {}
    for P in sorted({_f(r.point.value("P_over_S")) for r in p18}):
        rows = [r for r in p18 if _f(r.point.value("P_over_S")) == P]
        fig18[P] = radius_range(
            [_f(r.point.value("R_over_S")) for r in rows], [r.sgr for r in rows]
        )
    pn = run.sweeps["fig20_new_R"]["P_2E"].results
    new = radius_range([_f(r.point.value("R_over_S")) for r in pn], [r.sgr for r in pn])
    lr: list[LrOptimum] = []
    for k, prof in fig11.items():
        top = max(prof.peak)
        if top > 0:
            tied = tuple(v for v, s in zip(prof.values, prof.peak, strict=True) if s == top)
            lr.append(LrOptimum("Fig. 11", f"reference, first_contact = {k}", tied, top, True))
    lr += _lr_cases("Fig. 12", p12, "E_over_S", True, lambda v: f"E = {v:g} S")
    lr += _lr_cases("Fig. 13", p13, "mu_S", True, lambda v: f"mu_S = {v:g}")
    lr += _lr_cases("Fig. 14", p14, "omega", False, lambda v: f"omega = {v:g} rad/s")
    lr += _lr_cases(
        "Sec. 6.3.1", run.points("fig16_R_L_r"), "R_over_Rcrit", True, lambda v: f"R = {v:g} R_crit"
    )
    lr += _lr_cases(
        "Sec. 6.3.2", run.points("fig18_P_L_r"), "P_over_S", True, lambda v: f"P = {v:g} S"
    )
    compare = {k: v for k, v in run.maps.items() if k.startswith(("conventional_R", "new_R"))}
    return Analysis(
        run=run,
        ref={"impulse": run.maps["reference_impulse"], "paper": run.maps["reference_paper"]},
        fig11=fig11,
        fig11_slowest=slowest,
        fig12=profile(p12, "E_over_S"),
        fig12_trend=trend(p12, "E_over_S", lambda r: r.sgr),
        fig12_trend_positive=trend(
            [r for r in p12 if _f(r.point.value("E_over_S")) > 0.0], "E_over_S", lambda r: r.sgr
        ),
        fig13=profile(p13, "mu_S"),
        fig13_F_r=f_r,
        fig13_trend=trend(p13, "mu_S", lambda r: r.sgr),
        fig13_time_trend=trend(p13, "mu_S", lambda r: r.mean_grasp_time),
        fig14=tuple(curves),
        nylon=run.maps["nylon"],
        nylon_crescent=crescent(run.maps["nylon"]),
        r_crit_over_s=r_crit,
        fig16=fig16,
        fig16_zero_below_crit=all(s <= 0.0 for _, s in below),
        fig16_positive_below_crit=tuple(x for x, s in below if s > 0.0),
        fig18=fig18,
        fig18_trend=trend(p18, "P_over_S", lambda r: r.sgr),
        new_design=new,
        lr_optima=tuple(lr),
        compare=compare,
        enveloping_contacts={k: _contact_sets(v) for k, v in run.maps.items()},
    )


def summary_json(analysis: Analysis) -> dict[str, Any]:
    """The key numbers as JSON (written next to the stores as reproduce.json)."""
    a = analysis

    def rr(x: RadiusRange) -> dict[str, Any]:
        return {"q_grasp": x.q, "r_min_over_S": x.r_min, "r_max_over_S": x.r_max}

    return {
        "mode": a.run.config.mode,
        "model": model_hash(),
        "sgr_reference": {k: v.sgr for k, v in a.ref.items()},
        "fig11_argmax_L_r": {
            k: [v for v, s in zip(p.values, p.peak, strict=True) if s == max(p.peak)]
            for k, p in a.fig11.items()
        },
        "fig11_slowest_L_r": a.fig11_slowest,
        "fig12_peak": dict(zip(a.fig12.values, a.fig12.peak, strict=True)),
        "fig13_peak": dict(zip(a.fig13.values, a.fig13.peak, strict=True)),
        "fig14_critical_omega": {str(cv.mu_S): cv.crit for cv in a.fig14},
        "nylon_sgr": a.nylon.sgr,
        "fig16": rr(a.fig16),
        "fig18": {str(k): rr(v) for k, v in a.fig18.items()},
        "new_design": rr(a.new_design),
        "compare": {k: v.sgr for k, v in a.compare.items()},
        "wall_time": a.run.wall_time,
    }


def _mapping_str(m: Mapping[str, int]) -> str:
    return ", ".join(f"{k or 'none'} {v}" for k, v in m.items()) or "none"


# --------------------------------------------------------------------------- figures
MM = 1.0e3
_GREEN, _BLUE, _RED, _GREY = "#2b8a3e", "#1f4e79", "#c92a2a", "#7f7f7f"
_MU_COLOURS = ("#1f4e79", "#2b8a3e", "#c05621", "#6a51a3", "#7f7f7f")
FIGURES: dict[str, str] = {
    "fig11": "fig11_L_r.png",
    "fig12": "fig12_E.png",
    "fig13": "fig13_mu_S.png",
    "fig14": "fig14_omega.png",
    "reference": "reference_maps.png",
    "fig15": "fig15_nylon.png",
    "fig16": "fig16_R.png",
    "fig18": "fig18_P_R.png",
    "fig19": "fig19_Q_grasp.png",
    "fig22": "fig22_extremes.png",
}


def _figure(w: float, h: float) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def draw_map(ax: Any, res: SGRResult, title: str) -> None:
    """The outcome of every start (cells of size Delta), the open hand, the workspace."""
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Patch, Rectangle

    from ..viz.maps import OUTCOME_COLOURS, draw_open_hand

    d = res.grid.step * MM
    rects = [
        Rectangle((x * MM - d / 2, y * MM - d / 2), d, d)
        for x, y in zip(res.grid.x, res.grid.y, strict=True)
    ]
    colours = [OUTCOME_COLOURS[int(o)] for o in res.outcome]
    ax.add_collection(PatchCollection(rects, facecolors=colours, edgecolors="none", zorder=1))
    draw_open_hand(ax, res)
    r = res.inputs.workspace_radius * MM
    ax.set_xlim(-1.03 * r, 1.03 * r)
    ax.set_ylim(-0.06 * r, 1.03 * r)
    ax.set_aspect("equal")
    ax.set_title(f"{title}\nSGR = {res.sgr:.3f} (Delta = {d:.1f} mm)", fontsize=9)
    ax.tick_params(labelsize=7)
    c = res.counts
    names = {
        L.OUTCOME_ENVELOPING: "enveloping",
        L.OUTCOME_NON_ENVELOPING: "non-enveloping",
        L.OUTCOME_FAILED: "failed",
        L.OUTCOME_INTERFERING: "interfering",
    }
    keys = {
        L.OUTCOME_ENVELOPING: "enveloping",
        L.OUTCOME_NON_ENVELOPING: "non_enveloping",
        L.OUTCOME_FAILED: "failed",
        L.OUTCOME_INTERFERING: "interfering",
    }
    ax.legend(
        handles=[Patch(fc=OUTCOME_COLOURS[k], label=f"{names[k]} {c[keys[k]]}") for k in names],
        loc="upper left",
        fontsize=6.5,
        framealpha=0.85,
    )


def draw_final(ax: Any, trial: Trial, title: str) -> None:
    """The final configuration of one trial (hand, disk, contact forces), in mm."""
    from ..viz.plots import draw_hand

    forces = np.column_stack([trial.force_normal[-1], trial.force_tangential[-1]])
    draw_hand(
        ax,
        trial.inputs,
        trial.q[-1],
        float(trial.x[-1]),
        float(trial.y[-1]),
        float(trial.theta[-1]),
        contacts=trial.final_contact,
        forces=forces,
    )
    r = trial.inputs.workspace_radius * MM
    top = (float(trial.y[-1]) + trial.inputs.R) * MM
    ax.set_xlim(-0.75 * r, 0.75 * r)
    ax.set_ylim(-0.08 * r, max(1.03 * r, top + 0.04 * r))
    ax.set_aspect("equal", adjustable="box")
    ax.tick_params(labelsize=7)
    if trial.inputs.R < 0.04 * trial.inputs.S:  # a small disk: zoom in on it
        ins = ax.inset_axes((0.62, 0.55, 0.36, 0.36))
        draw_hand(
            ins,
            trial.inputs,
            trial.q[-1],
            float(trial.x[-1]),
            float(trial.y[-1]),
            float(trial.theta[-1]),
            contacts=trial.final_contact,
            forces=forces,
            workspace=False,
            scale_note=False,
        )
        cx, cy, h = float(trial.x[-1]) * MM, float(trial.y[-1]) * MM, 4.0 * trial.inputs.R * MM
        ins.set_xlim(cx - h, cx + h)
        ins.set_ylim(cy - h, cy + h)
        ins.set_aspect("equal", adjustable="box")
        ins.tick_params(labelsize=5)
        ins.set_title("zoom", fontsize=6)
    a = np.degrees(trial.alpha[-1])
    ax.set_title(
        f"{title}\n{trial.outcome.replace('_', '-')} ({'+'.join(trial.contacts) or 'no contact'})"
        f", start ({trial.inputs.x_i * MM:.1f}, {trial.inputs.y_i * MM:.1f}) mm, "
        f"t = {trial.time:.2f} s\nalpha_A..D = {a[0]:.0f}, {a[1]:.0f}, {a[2]:.0f}, "
        f"{a[3]:.0f} deg",
        fontsize=8,
    )


def _fig11(a: Analysis, path: Path) -> None:
    fig = _figure(7.5, 4.3)
    ax = fig.add_subplot(1, 1, 1)
    ax2 = ax.twinx()
    styles = {"impulse": ("o-", _GREEN), "paper": ("^--", "#8fbf6a")}
    for k, p in a.fig11.items():
        st, col = styles.get(k, ("o-", _GREY))
        ax.plot(p.values, p.peak, st, color=col, ms=4, label=f"SGR, first_contact = {k}")
        k_best = int(np.argmax(p.peak))
        ax.plot([p.values[k_best]], [p.peak[k_best]], "*", color=_RED, ms=13, zorder=5)
    p = a.fig11["impulse"]
    ax2.plot(
        p.values, p.time, "s:", color=_BLUE, ms=3.5, label="mean successful grasp time (impulse)"
    )
    slow = a.fig11_slowest["impulse"]
    if not math.isnan(slow):
        ax2.axvline(slow, color=_BLUE, lw=0.8, ls=":", label=f"slowest at L_r = {slow:g}")
    ax.axvline(0.75, color=_GREY, lw=0.8, ls="--", label="paper's optimum L_r = 0.75")
    ax.set_xlabel("link length ratio L_r = L_L / (L_L + L_U)")
    ax.set_ylabel("SGR")
    ax2.set_ylabel("mean successful grasp time [s]")
    ax.grid(alpha=0.3)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=7.5, loc="upper left")
    ax.set_title("Fig. 11: SGR and grasp time vs L_r (reference inputs; star = peak)", fontsize=10)
    fig.savefig(path)


def _fig12(a: Analysis, path: Path) -> None:
    fig = _figure(10.0, 4.0)
    ax = fig.add_subplot(1, 2, 1)
    p = a.fig12
    ax.plot(p.values, p.peak, "o-", color=_GREEN, label="peak SGR")
    axr = ax.twinx()
    xs = [v for v, arg in zip(p.values, p.argmax, strict=True) for _ in arg]
    ys = [x for arg in p.argmax for x in arg]
    axr.plot(xs, ys, "s", color=_GREY, ms=4, mfc="none", label="L_r of the peak (all ties)")
    axr.set_ylim(0.0, 1.05)
    axr.set_ylabel("L_r of the peak", color=_GREY)
    ax.set_xlabel("offset E / S (E_1 = E_2 = P_O = E)")
    ax.set_ylabel("peak SGR over L_r")
    ax.grid(alpha=0.3)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = axr.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=7.5, loc="lower center")
    ax.set_title("Fig. 12: peak SGR vs E", fontsize=9)
    ax = fig.add_subplot(1, 2, 2)
    pts = a.run.points("fig12_E")
    cmap = _cmap("viridis")
    for i, e in enumerate(p.values):
        rows = sorted(
            (r for r in pts if _f(r.point.value("E_over_S")) == e),
            key=lambda r: _f(r.point.value("L_r")),
        )
        ax.plot(
            [_f(r.point.value("L_r")) for r in rows],
            [r.sgr for r in rows],
            "-",
            color=cmap(i / max(1, len(p.values) - 1)),
            lw=1.2,
            label=f"E = {e:g} S",
        )
    ax.set_xlabel("L_r")
    ax.set_ylabel("SGR")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    step = a.run.config.coarse_over_S
    ax.set_title(f"SGR vs L_r for each E (Delta = {step:g} S)", fontsize=9)
    fig.savefig(path)


def _cmap(name: str) -> Any:
    from matplotlib import colormaps

    return colormaps[name]


def _fig13(a: Analysis, path: Path) -> None:
    fig = _figure(10.0, 4.0)
    p = a.fig13
    hi = [a.fig13_F_r.get(v, 0.4) > 0.4 + 1e-12 for v in p.values]
    ax = fig.add_subplot(1, 2, 1)
    ax.plot(p.values, p.peak, "-", color=_GREEN)
    for v, s, h in zip(p.values, p.peak, hi, strict=True):
        ax.plot([v], [s], "s" if h else "o", color=_RED if h else _GREEN, ms=5)
    ax.plot([], [], "o", color=_GREEN, label="F_r = 0.4")
    ax.plot(
        [],
        [],
        "s",
        color=_RED,
        label=f"F_r = {a.run.config.high_mu_F_r:g} (mu_S > {a.run.config.high_mu_above:g})",
    )
    ax.set_xlabel("object-surface friction mu_S")
    ax.set_ylabel("peak SGR over L_r")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7.5)
    ax.set_title("Fig. 13: peak SGR vs mu_S", fontsize=9)
    ax = fig.add_subplot(1, 2, 2)
    ax.plot(p.values, p.time, "s--", color=_BLUE, ms=4)
    ax.set_xlabel("mu_S")
    ax.set_ylabel("mean successful grasp time at the peak [s]")
    ax.grid(alpha=0.3)
    ax.set_title("grasp time at the peak L_r", fontsize=9)
    fig.savefig(path)


def _fig14(a: Analysis, path: Path) -> None:
    fig = _figure(10.5, 4.2)
    ax = fig.add_subplot(1, 2, 1)
    ax2 = fig.add_subplot(1, 2, 2)
    tol = a.run.config.omega_tolerance
    for i, cv in enumerate(a.fig14):
        col = _MU_COLOURS[i % len(_MU_COLOURS)]
        pr = cv.profile
        ax.plot(pr.values, pr.peak, "o-", color=col, ms=4, label=f"mu_S = {cv.mu_S:g}")
        if cv.top > 0:
            ax.axhline((1 - tol) * cv.top, color=col, lw=0.6, ls=":")
        if cv.crit is not None:
            ax.plot(
                [cv.crit], [pr.peak[pr.at(cv.crit)]], "v", color=col, ms=10, mec="black", mew=0.5
            )
        ax2.plot(pr.values, pr.time, "s--", color=col, ms=3.5, label=f"mu_S = {cv.mu_S:g}")
    ax.set_xlabel("joint speed omega [rad/s]")
    ax.set_ylabel("peak SGR over L_r in " + ", ".join(f"{v:g}" for v in a.run.config.omega_L_r))
    ax.grid(alpha=0.3)
    ax.legend(
        fontsize=7.5,
        title=f"triangle: critical omega ({tol:.0%} tolerance, dotted)",
        title_fontsize=7,
    )
    ax.set_title("Fig. 14: SGR vs omega", fontsize=9)
    ax2.set_xlabel("omega [rad/s]")
    ax2.set_ylabel("mean successful grasp time [s]")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=7.5)
    ax2.set_title("grasp time at the peak", fontsize=9)
    fig.savefig(path)


def _fig_maps(
    results: Sequence[tuple[SGRResult, str]],
    path: Path,
    trials: Sequence[tuple[Trial | None, str]] = (),
) -> None:
    n = len(results)
    rows = 2 if trials else 1
    fig = _figure(5.2 * n, 3.6 * rows + (0.6 if trials else 0.0))
    for i, (res, title) in enumerate(results):
        draw_map(fig.add_subplot(rows, n, i + 1), res, title)
    for i, (tr, title) in enumerate(trials):
        ax = fig.add_subplot(rows, n, n + i + 1)
        if tr is None:
            ax.text(0.5, 0.5, "every start interferes", ha="center", transform=ax.transAxes)
            ax.set_axis_off()
        else:
            draw_final(ax, tr, title)
    fig.savefig(path)


def _fig16(a: Analysis, path: Path) -> None:
    fig = _figure(7.5, 4.2)
    ax = fig.add_subplot(1, 1, 1)
    rr = a.fig16
    rc = a.r_crit_over_s
    x = [v / rc for v in rr.r_over_s]
    ax.plot(x, rr.sgr, "o-", color=_GREEN, ms=4, label="SGR (L_r = 0.75)")
    ax.axvline(1.0, color=_RED, lw=1.0, ls="--", label=f"R_crit = (P - 2E)/2 = {rc:g} S")
    if rr.any:
        ax.axvspan(
            rr.r_min / rc,
            rr.r_max / rc,
            color=_GREEN,
            alpha=0.08,
            label=f"SGR > 0: {rr.r_min:.3g} S to {rr.r_max:.3g} S",
        )
    ref = conventional_base()
    ax.axvline(0.5 * ref.P / ref.S / rc, color=_GREY, lw=0.8, ls=":", label="R_char = 0.5 P")
    ax.set_xlabel("R / (0.5 (P - 2E)) = R / R_crit")
    ax.set_ylabel("SGR")
    ax.grid(alpha=0.3)
    sec = ax.secondary_xaxis("top", functions=(lambda v: v * rc, lambda v: v / rc))
    sec.set_xlabel("R / S", fontsize=8)
    ax.legend(fontsize=7.5)
    ax.set_title(
        f"Fig. 16: SGR vs object radius, conventional hand (Q_grasp = {rr.q / math.pi:.3f} pi)",
        fontsize=9,
    )
    fig.savefig(path)


def _fig18(a: Analysis, path: Path) -> None:
    fig = _figure(7.5, 4.3)
    ax = fig.add_subplot(1, 1, 1)
    cmap = _cmap("plasma")
    keys = sorted(a.fig18)
    for i, P in enumerate(keys):
        rr = a.fig18[P]
        ax.plot(
            rr.r_over_s,
            rr.sgr,
            "o-",
            ms=3.5,
            color=cmap(0.85 * i / max(1, len(keys) - 1)),
            label=f"P = {P:g} S" + (" (= 2E, new design)" if abs(P - 0.04) < 1e-9 else ""),
        )
    ax.set_xlabel("object radius R / S")
    ax.set_ylabel("SGR (L_r = 0.75)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7.5)
    step = a.run.config.fine_over_S
    ax.set_title(f"Fig. 18: SGR vs P and R at L_r = 0.75 (Delta = {step:g} S)", fontsize=9)
    fig.savefig(path)


def _fig19(a: Analysis, path: Path) -> None:
    fig = _figure(6.5, 4.0)
    ax = fig.add_subplot(1, 1, 1)
    keys = sorted(a.fig18)
    ax.plot(
        keys,
        [a.fig18[k].q / math.pi for k in keys],
        "o-",
        color=_BLUE,
        label="Q_grasp, all radii with SGR > 0",
    )
    ax.plot(
        keys,
        [_q_from_crit(a.fig18[k], _r_crit_of(k)) / math.pi for k in keys],
        "s--",
        color=_RED,
        label="counted from R_crit = (P - 2E)/2 (the paper's reading)",
    )
    ax.legend(fontsize=7.5, loc="lower left")
    for k in keys:
        rr = a.fig18[k]
        ax.annotate(
            f"{rr.r_min:g}-{rr.r_max:g} S",
            (k, rr.q / math.pi),
            textcoords="offset points",
            xytext=(0, 6),
            ha="center",
            fontsize=7,
        )
    ax.set_xlabel("palm width P / S (span S fixed)")
    ax.set_ylabel("Q_grasp / pi = Delta R / S")
    ax.margins(y=0.15)
    ax.grid(alpha=0.3)
    ax.set_title("Fig. 19: grasping ability vs P (labels: radii with SGR > 0)", fontsize=9)
    fig.savefig(path)


def _fig21_name(r: float) -> str:
    return f"fig21_R{r:g}S.png"


def write_figures(a: Analysis, directory: str | Path) -> dict[str, str]:
    """Every figure of the document into `directory`; returns key -> file name."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    run = a.run
    files = dict(FIGURES)
    _fig11(a, d / files["fig11"])
    _fig12(a, d / files["fig12"])
    _fig13(a, d / files["fig13"])
    _fig14(a, d / files["fig14"])
    _fig_maps(
        [
            (a.ref["impulse"], "reference, first_contact = impulse"),
            (a.ref["paper"], "reference, first_contact = paper"),
        ],
        d / files["reference"],
    )
    c = run.config
    _fig_maps(
        [(a.nylon, f"nylon: mu_S = {c.nylon_mu_S:g}, omega = {c.nylon_omega:g} rad/s")],
        d / files["fig15"],
    )
    _fig16(a, d / files["fig16"])
    _fig18(a, d / files["fig18"])
    _fig19(a, d / files["fig19"])
    for r in c.compare_R_over_S:
        keys = (f"conventional_R{r:g}", f"new_R{r:g}")
        titles = (f"conventional (P = 0.2 S), R = {r:g} S", f"new design (P = 2E), R = {r:g} S")
        name = _fig21_name(r)
        _fig_maps(
            [(run.maps[k], t) for k, t in zip(keys, titles, strict=True)],
            d / name,
            [(run.trials.get(k), "typical final configuration") for k in keys],
        )
        files[f"fig21_{r:g}"] = name
    ext = [
        (k, t)
        for k, t in (
            ("conventional_largest", "conventional: largest graspable"),
            ("new_largest", "new design: largest graspable"),
            ("conventional_smallest", "conventional: smallest graspable"),
            ("new_smallest", "new design: smallest graspable"),
        )
        if k in run.trials
    ]
    if ext:
        fig = _figure(10.0, 9.6)
        for i, (k, t) in enumerate(ext):
            tr = run.trials[k]
            draw_final(
                fig.add_subplot(2, 2, i + 1),
                tr,
                f"{t}: R = {tr.inputs.R / tr.inputs.S:.3g} S (SGR {run.maps[k].sgr:.4f})",
            )
        fig.savefig(d / files["fig22"])
    else:
        files.pop("fig22")
    return files


# --------------------------------------------------------------------------- document
#: The paper's headline results, as MODEL-NOTES lists them ("The paper's headline results").
HEADLINES: tuple[tuple[str, str, str], ...] = (
    ("sgr_ref", "SGR at the reference inputs (Eq. 23)", "0.105"),
    (
        "lr_opt",
        "optimum link length ratio L_r for peak SGR (every E, mu_S, omega, R, P tried)",
        "about 0.75",
    ),
    ("lr_slow", "L_r of the slowest average successful grasp (Fig. 11)", "about 0.65"),
    ("E", "effect of the offset E on peak SGR (Fig. 12)", "SGR falls as E grows (0 to 0.06 S)"),
    (
        "mu_S",
        "effect of mu_S (Fig. 13, F_r = 0.8 for mu_S > 0.8)",
        "SGR rises, grasp time falls slightly",
    ),
    ("omega", "critical link speed at the reference (Fig. 14)", "about 0.6 rad/s; rises with mu_S"),
    (
        "nylon",
        "nylon scenario: mu_S = 0.56, omega = 0.8 rad/s",
        "SGR = 0.112, crescent-shaped region (Fig. 15)",
    ),
    (
        "r_crit",
        "critical radius (Eq. 24)",
        "R_crit = (P - 2E)/2 = 0.08 S; no enveloping grasp below it",
    ),
    ("r_range", "radius range with SGR > 0, conventional hand", "0.08 S < R < about 0.26 S"),
    ("q_grasp", "grasping ability Q_grasp (Eq. 22), conventional hand", "about 0.18 pi"),
    ("palm", "smaller palm for a given span (Figs. 18-19)", "both SGR and Q_grasp rise as P falls"),
    (
        "new",
        "new design P = 2E, L_r = 0.75 (Figs. 20-22)",
        "graspable from R near 0 (0.01 S shown) to about 0.25 S",
    ),
    (
        "experiment",
        "experiment vs simulation (section 4)",
        "R^2 > 0.985 trajectories, > 0.99 angles",
    ),
)

PAPER_SGR_REF = 0.105
PAPER_SGR_NYLON = 0.112


@dataclass(frozen=True)
class Row:
    """One line of the headline table."""

    key: str
    result: str
    paper: str
    ours: str
    inputs: str
    why: str


def _g(x: float | None, nd: int = 3) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "n/a"
    return f"{x:.{nd}g}"


def _p(x: float, nd: int = 3) -> str:
    return "n/a" if math.isnan(x) else f"{x:.{nd}f}"


def _cells(step_over_s: float, S: float) -> str:
    grid = grid_starts(conventional_base(), step_over_s * S)
    return f"Delta = {step_over_s * S * MM:.3g} mm = {step_over_s:g} S ({grid.n} starts)"


def _cell_sgr(step_over_s: float) -> float:
    return step_over_s**2 / (0.125 * math.pi)


def _ref_inputs() -> str:
    r = conventional_base()
    t = r.torque_limits[0]
    return (
        f"Table 2: S = {r.S * MM:.0f} mm, P = {r.P * MM:.0f} mm ({r.P / r.S:g} S), "
        f"L_r = {r.L_r:g} (L_L = {r.L_L * MM:.0f} mm, L_U = {r.L_U * MM:.0f} mm), "
        f"E_1 = E_2 = P_O = {r.E_1 * MM:.0f} mm ({r.E_1 / r.S:g} S), R = {r.R * MM:.0f} mm "
        f"({r.R / r.S:g} S), H = {r.H * MM:.1f} mm, rho = {r.rho:.0f} kg/m^3 "
        f"(m = {r.m:.4f} kg), mu_L = {r.mu_L:g}, mu_S = {r.mu_S:g}, "
        f"omega = {r.omega_A:g} rad/s, F_r = {r.F_r:g} (T = F_r m g S = {t:.3f} N m), "
        f"dt = {r.dt * 1e3:g} ms"
    )


def _list(vals: Sequence[float], unit: str = "") -> str:
    vs = list(vals)
    if len(vs) > 3:
        steps = {round(b - a, 9) for a, b in itertools.pairwise(vs)}
        if len(steps) == 1:
            return f"{vs[0]:g} to {vs[-1]:g}{unit} step {steps.pop():g} ({len(vs)} values)"
    return ", ".join(f"{v:g}" for v in vs) + unit


def _argmax(p: Profile) -> tuple[float, ...]:
    top = max(p.peak) if p.peak else 0.0
    if top <= 0.0:
        return ()
    return tuple(v for v, s in zip(p.values, p.peak, strict=True) if s == top)


def _lr_text(vals: Sequence[float]) -> str:
    return " and ".join(f"{v:g}" for v in vals) if vals else "none (SGR = 0 everywhere)"


def _sgr_at(p: Profile, v: float) -> float:
    if not p.values:
        return math.nan
    i = p.at(v)
    return p.peak[i] if abs(p.values[i] - v) < 1e-9 else math.nan


def _point_near(points: Sequence[PointResult], **values: float) -> PointResult | None:
    for r in points:
        if all(
            abs(_f(r.point.value(k)) - v) < 1e-9
            for k, v in values.items()
            if any(n == k for n, _ in r.point.values)
        ):
            return r
    return None


def _normal_angles(tr: Trial) -> list[tuple[str, float]]:
    out = []
    for b, name in enumerate(("A", "B", "C", "D", "palm")):
        if tr.final_contact & (1 << b):
            n = tr.contact_normal[-1, b]
            out.append((name, math.degrees(math.atan2(float(n[1]), float(n[0])))))
    return out


def _ratio_text(ours: float, paper: float) -> str:
    return f"{ours / paper:.2f} x the paper's" if paper > 0 else "n/a"


def _row_sgr_ref(a: Analysis) -> Row:
    c = a.run.config
    si, sp = a.ref["impulse"], a.ref["paper"]
    n_env = si.counts["enveloping"]
    implied = PAPER_SGR_REF * 0.125 * math.pi / c.fine_over_S**2
    sets = a.enveloping_contacts["reference_impulse"]
    env = si.outcome == L.OUTCOME_ENVELOPING
    off = float(np.abs(si.final[env, 0]).max()) * MM if np.any(env) else math.nan
    p11 = a.fig11["impulse"]
    arg = _argmax(p11)
    peak = max(p11.peak) if p11.peak else math.nan
    coarse = _point_near(a.run.points("fig12_E"), E_over_S=0.02, L_r=0.75)
    parts = [
        f"Ours is {_ratio_text(si.sgr, PAPER_SGR_REF)}: {n_env} enveloping starts of "
        f"{si.grid.n} where 0.105 would be about {implied:.0f}.",
    ]
    if n_env:
        parts.append(
            f"The enveloping grasps end with contacts {_mapping_str(sets)} and on the "
            f"centreline (largest |x_final| {off:.1g} mm), as section 6.2.1 describes, so the "
            "classification agrees and the difference lies in which starts get there."
        )
    parts.append(
        f"The first-contact reading changes SGR by {sp.sgr - si.sgr:+.3f} only "
        "(MODEL-NOTES item 2), so it is not the cause."
    )
    if arg and arg[0] > 0.75 + 1e-9:
        parts.append(
            f"Our SGR(L_r) peaks at L_r = {_lr_text(arg)} (SGR {peak:.3f}; row 2), so at "
            "L_r = 0.75 we are on the rising flank of a curve shifted to longer lower links. "
            "Section 6.2.1 ties the optimum to how far the disk rolls along the lower link "
            "before the second finger arrives, the same process that decides which starts "
            "succeed, so the shift and the higher level are plausibly one effect (not "
            "separated here)."
        )
    parts.append(
        "Unspecified in the paper and acting on exactly that: the link end and joint shapes "
        "(rounded capsules here, docs/MODEL.md sections 2 and 8), the jam rule and the "
        "two-contact equilibrium test (MODEL.md 5.3, 8), and the paper's termination and "
        "classification details (not printed); none can be isolated without changing the "
        "physics core, which this study does not do."
    )
    if coarse is not None:
        parts.append(
            f"Grid: the same hand at Delta = {c.coarse_over_S:g} S gives "
            f"{coarse.sgr:.3f} (one cell there is SGR {_cell_sgr(c.coarse_over_S):.4f})."
        )
    return Row(
        "sgr_ref",
        "",
        "",
        f"{si.sgr:.3f} (first_contact = impulse); {sp.sgr:.3f} (first_contact = paper)",
        f"{_ref_inputs()}; {_cells(c.fine_over_S, 0.4)}",
        " ".join(parts),
    )


def _row_lr_opt(a: Analysis) -> Row:
    c = a.run.config
    full = [o for o in a.lr_optima if o.full_range]
    mids = sorted(float(np.mean(o.argmax)) for o in full)
    near = sum(1 for m in mids if 0.7 - 1e-9 <= m <= 0.8 + 1e-9)
    p = a.fig11["impulse"]
    arg = _argmax(p)
    argp = _argmax(a.fig11.get("paper", p))
    ours = f"L_r = {_lr_text(arg)} (Fig. 11, {_cells(c.fine_over_S, 0.4)})"
    if mids:
        ours += (
            f"; over all {len(mids)} cases with a full L_r sweep: {mids[0]:g} to "
            f"{mids[-1]:g}, median {float(np.median(mids)):g}; {near} of {len(mids)} "
            "within 0.70-0.80"
        )
    s075, top = _sgr_at(p, 0.75), max(p.peak) if p.peak else math.nan
    parts = []
    if top > 0 and not math.isnan(s075):
        parts.append(
            f"SGR at L_r = 0.75 is {s075:.3f}, {1 - s075 / top:.0%} below our peak {top:.3f}."
        )
    if argp == arg:
        verdict = "the same optimum, so the first-contact model does not move it."
    elif set(argp) & set(arg):
        verdict = (
            f"L_r = {_lr_text(argp)}, overlapping ours: the first-contact model does "
            "not explain the shift."
        )
    else:
        verdict = f"L_r = {_lr_text(argp)}: the first-contact model moves the optimum."
    parts.append(
        "The paper's reading of the first contact (the disk rolls up the link at omega "
        f"(R + 2E) instead of omega (R + 2E/3)) gives {verdict}"
    )
    lo, hi = _sgr_at(p, 0.5), _sgr_at(p, 1.0)
    parts.append(
        f"Section 6.2.1's mechanism shows (optimum above 0.5; SGR {_p(lo)} at L_r = 0.5 and "
        f"{_p(hi)} at 1.0), but the balance between rolling onto the upper link too early and "
        "too little upper link lies at a longer lower link here. Unspecified choices that set "
        "that balance: the tip shape where the disk passes from link A to link C (rounded "
        "here), the upper-link travel limits (MODEL.md 2) and the jam rule (MODEL.md 3, 8)."
    )
    restricted = [o for o in a.lr_optima if not o.full_range]
    if restricted:
        rm = sorted({v for o in restricted for v in o.argmax})
        parts.append(
            f"Fig. 14's sweeps (L_r in {', '.join(f'{v:g}' for v in c.omega_L_r)} "
            f"only) peak at {', '.join(f'{v:g}' for v in rm)}."
        )
    if full:
        parts.append("Every case: see the L_r table under Fig. 11.")
    inputs = (
        f"Fig. 11: reference, L_r {_list(c.L_r)}; Fig. 12: each E; Fig. 13: each mu_S; "
        f"Sec. 6.3.1: R = {_list(c.R_check_over_Rcrit)} R_crit; Sec. 6.3.2: P = "
        f"{_list(c.P_over_S)} S at R = 0.1 S, L_r {_list(c.P_check_L_r)}; families at "
        f"Delta = {c.coarse_over_S:g} S"
    )
    return Row("lr_opt", "", "", ours, inputs, " ".join(parts))


def _row_lr_slow(a: Analysis) -> Row:
    c = a.run.config
    p = a.fig11["impulse"]
    slow = a.fig11_slowest["impulse"]
    slow_p = a.fig11_slowest.get("paper", math.nan)
    timed = [(v, t) for v, t in zip(p.values, p.time, strict=True) if not math.isnan(t)]
    if not timed:
        return Row(
            "lr_slow",
            "",
            "",
            "no successful grasp at any L_r",
            f"reference, L_r {_list(c.L_r)}; {_cells(c.fine_over_S, 0.4)}",
            "Without a successful grasp there is no grasp time to compare.",
        )
    tmax = max(t for _, t in timed)
    tmin = min(t for _, t in timed)
    close = [v for v, t in timed if t >= 0.98 * tmax]
    arg = _argmax(p)
    shift_t = slow - 0.65
    shift_s = (float(np.mean(arg)) - 0.75) if arg else math.nan
    ours = (
        f"L_r = {slow:g} ({tmax:.3f} s, first_contact = impulse); L_r = {_g(slow_p)} "
        "with first_contact = paper"
    )
    why = (
        f"Mean successful grasp times range {tmin:.2f}-{tmax:.2f} s over L_r; within 2 % of "
        f"the slowest for L_r {min(close):g} to {max(close):g}, so the maximum is shallow. "
        "Our slowest "
        f"L_r lies {shift_t:+.2f} from the paper's 0.65 and our SGR optimum "
        f"{_p(shift_s, 2)} from 0.75"
    )
    if not math.isnan(shift_s) and shift_s * shift_t > 0:
        why += ": both move the same way, consistent with one shifted curve (row 2)."
    else:
        why += "."
    return Row(
        "lr_slow", "", "", ours, f"reference, L_r {_list(c.L_r)}; {_cells(c.fine_over_S, 0.4)}", why
    )


def _interfering_at_peak(
    points: Sequence[PointResult], name: str, v: float, arg: Sequence[float]
) -> int | None:
    lr = arg[0] if arg else 0.75
    r = _point_near(points, **{name: v, "L_r": lr})
    return None if r is None else r.counts.get("interfering")


def _row_E(a: Analysis) -> Row:
    c = a.run.config
    p = a.fig12
    t = a.fig12_trend
    pts = a.run.points("fig12_E")
    ours = (
        f"peak SGR {_p(p.peak[0])} at E = {p.values[0]:g} S to {_p(p.peak[-1])} at "
        f"E = {p.values[-1]:g} S; along E: {t.verdict} ({t.text()})"
    )
    i0 = _interfering_at_peak(pts, "E_over_S", p.values[0], p.argmax[0])
    i1 = _interfering_at_peak(pts, "E_over_S", p.values[-1], p.argmax[-1])
    tp = a.fig12_trend_positive
    ours += f"; over E > 0 only: {tp.verdict} ({tp.text()})"
    steps = monotone_steps(p.peak)
    parts = []
    if t.verdict == "falls":
        parts.append("Agrees with the paper's trend.")
    elif tp.verdict == "falls":
        parts.append(f"Agrees for E > 0; over the whole range {t.verdict} because of E = 0.")
    else:
        parts.append(f"Differs from the paper's trend ({t.verdict} here).")
    ref = conventional_base()
    if p.values[0] == 0.0 and len(p.peak) > 1 and p.peak[0] < max(p.peak[1:]):
        parts.append(
            f"At E = 0 the reference disk is exactly critical: R_char = 0.5 P = "
            f"{0.5 * ref.P * MM:.0f} mm = R_crit = (P - 2E)/2 (Eq. 24), so the lower links stop "
            "parallel at 90 deg and the four-link grasps leave the disk free to slide towards "
            f"the palm (no form closure): peak SGR {p.peak[0]:.3f} against "
            f"{p.peak[1]:.3f} at E = {p.values[1]:g} S. The paper's Fig. 12 starts at E = 0 "
            "with its highest SGR, so its model must treat this limit differently (its link "
            "shapes at E = 0 are not given)."
        )
    parts.append(
        f"Peak SGR falls in {steps[1]} and rises in {steps[0]} of the "
        f"{sum(steps)} steps between neighbouring E."
    )
    if i0 is not None and i1 is not None:
        parts.append(
            f"The interfering starts at the peak grow from {i0} to {i1} of "
            f"{grid_starts(conventional_base(), c.coarse_over_S * 0.4).n} "
            "(section 6.2.2's second reason); the first (a larger E rolls the disk "
            "up the link faster) is in both first-contact readings."
        )
    peaks = sorted({x for arg in p.argmax for x in arg})
    parts.append(
        f"Peak L_r over E: {', '.join(f'{v:g}' for v in peaks) or 'n/a'} (row 2). "
        "The paper gives no values for Fig. 12 in the text, only the trend; ours are at "
        f"Delta = {c.coarse_over_S:g} S, where one cell is SGR "
        f"{_cell_sgr(c.coarse_over_S):.4f}."
    )
    return Row(
        "E",
        "",
        "",
        ours,
        f"reference with E_1 = E_2 = P_O = E, E {_list(c.E_over_S)} S, each with L_r "
        f"{_list(c.L_r)}; {_cells(c.coarse_over_S, 0.4)}",
        " ".join(parts),
    )


def _row_mu(a: Analysis) -> Row:
    c = a.run.config
    p = a.fig13
    t, tt = a.fig13_trend, a.fig13_time_trend
    high = [v for v in p.values if a.fig13_F_r.get(v, 0.4) > 0.4 + 1e-12]
    ts = monotone_steps(p.time)
    t0, t1 = p.time[0], p.time[-1]
    change = (t1 - t0) / t0 if t0 > 0 else math.nan
    ours = (
        f"peak SGR {_p(p.peak[0])} at mu_S = {p.values[0]:g} to {_p(p.peak[-1])} at "
        f"{p.values[-1]:g}: SGR {t.phrase} ({t.text()}); mean grasp time at the peak "
        f"{_p(t0, 2)} s to {_p(t1, 2)} s ({change:+.1%}; falls in {ts[1]}, rises in "
        f"{ts[0]} of {sum(ts)} steps); at the same L_r over all L_r: time {tt.phrase} "
        f"({tt.text()})"
    )
    steps = monotone_steps(p.peak)
    time_word = (
        ("agrees" if change < 0 else "differs")
        + " for the time at the peak ("
        + (
            "a slight fall from first to last, not step by step"
            if change < 0 and ts[0] > 0
            else "it falls"
            if change < 0
            else "it does not fall"
        )
        + ")"
    )
    parts = [("Agrees" if t.verdict == "rises" else "Differs") + f" for SGR and {time_word}."]
    if tt.verdict != "falls":
        parts.append(
            f"Compared at the same L_r instead of at each mu_S's peak, the mean time "
            f"{tt.phrase} with mu_S (which starts succeed changes with mu_S, and the "
            "mean over them with it)"
            + (
                ", so the paper's 'slightly reducing' holds only at the peak here."
                if change < 0
                else "."
            )
        )
    parts.append(
        f"Peak SGR rises in {steps[0]} and falls in {steps[1]} of {sum(steps)} steps "
        f"between neighbouring mu_S; F_r = {c.high_mu_F_r:g} at mu_S = "
        f"{', '.join(f'{v:g}' for v in high) or 'none'} (above {c.high_mu_above:g}), "
        "as the paper does."
    )
    peaks = sorted({x for arg in p.argmax for x in arg})
    parts.append(
        f"Peak L_r over mu_S: {', '.join(f'{v:g}' for v in peaks) or 'n/a'}. The "
        "paper gives only the trends in the text, no values."
    )
    return Row(
        "mu_S",
        "",
        "",
        ours,
        f"reference with mu_S {_list(c.mu_S)} (F_r = {c.high_mu_F_r:g} above "
        f"{c.high_mu_above:g}), each with L_r {_list(c.L_r)}; "
        f"{_cells(c.coarse_over_S, 0.4)}",
        " ".join(parts),
    )


def _crit_text(cv: OmegaCurve) -> str:
    if cv.crit is None:
        return f"mu_S {cv.mu_S:g}: below the lowest omega tried"
    cross = "" if cv.crossing is None else f", crossing {cv.crossing:.2f}"
    last = " (the highest tried: no fall-off seen)" if cv.crossing is None else ""
    return f"mu_S {cv.mu_S:g}: {cv.crit:g} rad/s{cross}{last}"


def _row_omega(a: Analysis) -> Row:
    c = a.run.config
    curves = a.fig14
    ref = next((cv for cv in curves if abs(cv.mu_S - 0.31) < 1e-9), curves[0])
    crits = [cv.crit for cv in curves]
    known = [x for x in crits if x is not None]
    rises = len(known) == len(crits) and all(y >= x for x, y in itertools.pairwise(known))
    ours = "; ".join(_crit_text(cv) for cv in curves)
    ours += "; rises with mu_S: " + ("yes (never falls)" if rises else "no")
    alt = [critical_omega(cv.profile.values, cv.profile.peak, 0.05)[0] for cv in curves]
    lo = ref.profile.peak[0] if ref.profile.peak else math.nan
    parts = [
        f"The paper does not state how it reads 'sustains maximum SGR'; here: SGR at omega and "
        f"every lower omega within {c.omega_tolerance:.0%} of the maximum over omega (one cell "
        f"is {_cell_sgr(c.fine_over_S) / ref.top:.1%} of it at mu_S = {ref.mu_S:g}). With 5 % "
        "instead: "
        + ", ".join(f"{cv.mu_S:g}: {_g(w)}" for cv, w in zip(curves, alt, strict=True))
        + " rad/s.",
        f"At mu_S = {ref.mu_S:g}, SGR is {_p(lo)} at omega = {ref.profile.values[0]:g} and "
        f"{_p(ref.top)} at its maximum; the paper's Fig. 14 is flat below the critical speed "
        "(no dynamics while the disk rolls without slip, section 6.2.4)"
        + (", ours is too within the tolerance." if ref.crit is not None else "."),
        "The SGR is the peak over the L_r listed in the inputs (the paper sweeps 0.05-1.00); "
        "the time cap scales with 1/omega so that slow closings are not cut short.",
    ]
    return Row(
        "omega",
        "",
        "",
        ours,
        f"reference with omega {_list(c.omega)} rad/s, mu_S "
        f"{_list(c.omega_mu_S)}, peak over L_r {_list(c.omega_L_r)}; t_max = "
        f"{c.t_max_unit:g} s x max(1, 1/omega); {_cells(c.fine_over_S, 0.4)}",
        " ".join(parts),
    )


def _shape_text(cr: Crescent) -> str:
    if cr.columns == 0:
        return "no successful start"
    words = {
        "crescent": "crescent-shaped",
        "dome": "a dome cut off flat at the bottom",
        "other": "neither crescent nor dome",
    }[cr.shape]
    return (
        f"{words}: the upper edge falls from y_i = {cr.top_centre * MM:.1f} mm next to "
        f"the centreline to {cr.top_outer * MM:.1f} mm at |x_i| = {cr.x_max * MM:.1f} mm "
        f"(slope {_p(cr.top_slope, 2)}); the lower edge has slope {_p(cr.bottom_slope, 2)} "
        f"and is the lowest start free of the hand in {cr.clipped} of {cr.columns} columns"
    )


def _row_nylon(a: Analysis) -> Row:
    c = a.run.config
    cr = a.nylon_crescent
    s = a.nylon.sgr
    si = a.ref["impulse"].sgr
    ours = f"SGR = {s:.3f}; region: {_shape_text(cr)}"
    why = (
        f"Ours is {_ratio_text(s, PAPER_SGR_NYLON)}, against {_ratio_text(si, PAPER_SGR_REF)}"
        f" at the reference (row 1): the same systematic offset. Nylon changes SGR by "
        f"{s - si:+.3f} from the reference here, by +0.007 in the paper."
    )
    if cr.top_slope < 0:
        why += (
            " The upper edge falls away from the centreline as section 6.2.5 explains "
            "(starts off the centreline must start lower to arrive in the right y-range "
            "after rolling up the link)."
        )
    if cr.shape == "dome":
        why += (
            " The lower edge here is the band of starts that overlap the open hand "
            "(y_i < R + E), so ours is cut off flat; whether the paper's region reaches lower "
            "at the sides (its crescent) because of other link or palm shapes cannot be "
            "told from the text."
        )
    return Row(
        "nylon",
        "",
        "",
        ours,
        f"reference with mu_S = {c.nylon_mu_S:g}, omega = {c.nylon_omega:g} rad/s, "
        f"L_r = 0.75, t_max = {t_max_for(c.nylon_omega, c.t_max_unit):g} s; "
        f"{_cells(c.fine_over_S, 0.4)}",
        why,
    )


def _off_centre(res: SGRResult, tol: float = 1e-3) -> tuple[int, int, float]:
    """(enveloping grasps ending more than `tol` m off the centreline, all enveloping,
    largest |x_final| in m)."""
    env = res.outcome == L.OUTCOME_ENVELOPING
    if not np.any(env):
        return 0, 0, 0.0
    x = np.abs(res.final[env, 0])
    return int(np.count_nonzero(x > tol)), int(np.count_nonzero(env)), float(x.max())


def _largest_gap(tr: Trial) -> float:
    """Largest angle (deg) between angularly adjacent final contact normals."""
    ang = sorted(a for _, a in _normal_angles(tr))
    if len(ang) < 2:
        return 360.0
    gaps = [b - a for a, b in itertools.pairwise(ang)] + [360.0 - ang[-1] + ang[0]]
    return max(gaps)


def _grasp_text(tr: Trial) -> str:
    """The final state of one trial in words and numbers."""
    al = np.degrees(tr.alpha[-1])
    normals = ", ".join(f"{n} {ang:.0f}" for n, ang in _normal_angles(tr))
    return (
        f"start ({tr.inputs.x_i * MM:.1f}, {tr.inputs.y_i * MM:.1f}) mm, final centre "
        f"({tr.x[-1] * MM:.1f}, {tr.y[-1] * MM:.1f}) mm, alpha_A..D = {al[0]:.0f}, "
        f"{al[1]:.0f}, {al[2]:.0f}, {al[3]:.0f} deg, {tr.outcome.replace('_', '-')} with "
        f"contacts {'+'.join(tr.contacts) or 'none'}, contact normals at {normals or '-'} "
        f"deg (largest gap between adjacent normals {_largest_gap(tr):.0f} deg)"
    )


def _below_crit_text(a: Analysis) -> str:
    """What the enveloping grasps below R_crit look like (typical trials, off-centre counts)."""
    parts = []
    keys = [k for k in ("conventional_smallest", *sorted(a.run.trials)) if k in a.run.trials]
    seen: set[str] = set()
    for k in keys:
        res = a.run.maps[k]
        r = res.inputs.R / res.inputs.S
        if (
            not k.startswith("conventional")
            or k in seen
            or r >= a.r_crit_over_s - 1e-12
            or a.run.trials[k].outcome != "enveloping"
        ):
            continue
        seen.add(k)
        off, n, xm = _off_centre(res)
        parts.append(
            f"R = {r:g} S: {n} enveloping starts, {off} of them end more than 1 mm "
            f"off the centreline (up to {xm * MM:.0f} mm); typical: "
            f"{_grasp_text(a.run.trials[k])}."
        )
        if len(seen) == 2:
            break
    return " ".join(parts)


def _row_r_crit(a: Analysis) -> Row:
    c = a.run.config
    rc = a.r_crit_over_s
    pos = a.fig16_positive_below_crit
    rr = a.fig16
    below = [(x, s) for x, s in zip(rr.r_over_s, rr.sgr, strict=True) if x <= rc + 1e-12]
    if pos:
        ours = (
            f"R_crit = {rc:g} S = {rc * 400:.0f} mm (Eq. 24); but SGR > 0 at radii at or "
            "below it: SGR " + ", ".join(f"{s:.3f} at R = {x:g} S" for x, s in below)
        )
        why = (
            _below_crit_text(a) + " Every pair of adjacent contact normals is less than "
            "pi apart, so the translational form-closure test (section 2.4.1, MODEL.md 5.4) "
            "counts these as enveloping, although Fig. 17's argument says it cannot happen. "
            "The model lets a lower link sweep past the vertical (its only stops are the "
            "palm and q_max = pi, MODEL.md 2), lets the fingers pass through each other "
            "(section 5) and rounds every link end, so small disks can be held by links "
            "of both fingers in configurations the paper's argument does not consider; "
            "which unstated choice of the paper excludes them (a joint stop, square ends, "
            "a different form-closure test) cannot be decided from the text."
        )
    else:
        ours = (
            f"R_crit = {rc:g} S; SGR = 0 at every radius tried at or below it ("
            + ", ".join(f"{x:g} S" for x, _ in below)
            + ")"
        )
        why = "Agrees: no enveloping grasp below R_crit in this model either."
    return Row(
        "r_crit",
        "",
        "",
        ours,
        f"conventional (reference) hand, R = {_list(c.R_over_Rcrit)} R_crit; "
        f"{_cells(c.fine_over_S, 0.4)}",
        why,
    )


def _above_counts(
    a: Analysis, fam: str, part: str, name: str, v: float | None, scale: float
) -> str:
    if v is None:
        return ""
    for r in a.run.sweeps[fam][part].results:
        if abs(_f(r.point.value(name)) * scale - v) < 1e-9:
            cn = r.counts
            return (
                f"at {v:.3g} S every start ends non-enveloping ({cn['non_enveloping']}), "
                f"failed ({cn['failed']}) or interferes ({cn['interfering']})"
            )
    return ""


def _above_text(a: Analysis, design: str) -> str:
    tr = a.run.trials.get(f"{design}_above")
    if tr is None:
        return ""
    text = f"; the typical start there: {_grasp_text(tr)}"
    if tr.outcome != "enveloping" and len(tr.contacts) >= 3 and _largest_gap(tr) >= 180.0:
        text += (
            ": the links touch the disk but leave a gap of at least pi between adjacent "
            "normals, i.e. they do not reach round it"
        )
    return text


def _row_r_range(a: Analysis) -> Row:
    c = a.run.config
    rr = a.fig16
    rc = a.r_crit_over_s
    if not rr.any:
        return Row(
            "r_range",
            "",
            "",
            "SGR = 0 at every radius tried",
            f"conventional hand, R = {_list(c.R_over_Rcrit)} R_crit",
            "No radius gives an enveloping grasp on this grid.",
        )
    lo_b = (
        f"below the smallest tried ({rr.r_min:.3g} S)"
        if rr.below_min is None
        else f"between {rr.below_min:.3g} S and {rr.r_min:.3g} S"
    )
    ours = (
        f"{rr.r_min:.3g} S <= R <= {rr.r_max:.3g} S (radii tried); lower end {lo_b}, upper "
        f"end between {rr.r_max:.3g} S and {_g(rr.above_max)} S"
    )
    if rr.gaps:
        ours += "; SGR = 0 inside at " + ", ".join(f"{g:.3g} S" for g in rr.gaps)
    parts = []
    parts.append("Lower end: see row 8." if rr.r_min < rc else "Lower end agrees with R_crit.")
    up = rr.r_max
    where = (
        "between the paper's two statements (0.2 S in section 7, 0.26 S in 6.3.1; "
        "MODEL-NOTES item 4)"
        if 0.2 <= up <= 0.26
        else "below both of the paper's statements (0.2 S, 0.26 S)"
        if up < 0.2
        else "above both of the paper's statements (0.2 S, 0.26 S)"
    )
    parts.append(f"Upper end {up:.3g} S lies {where}.")
    cnt = _above_counts(a, "fig16_R", "L_r_0.75", "R_over_Rcrit", rr.above_max, rc)
    if cnt:
        parts.append(cnt[0].upper() + cnt[1:] + _above_text(a, "conventional") + ".")
    parts.append(
        "Section 7 names interference with the palm as the conventional hand's limit; "
        "where the limit sets in depends on the link end shapes (rounded here) and "
        "the upper links' travel limit against their own lower link (MODEL.md 2), "
        "neither given by the paper."
    )
    parts.append(
        f"Radii are sampled every {0.1 * rc:.3g} S above R_crit, so each end is known "
        "to one sample."
    )
    return Row(
        "r_range",
        "",
        "",
        ours,
        f"conventional hand (Table 2, L_r = 0.75), R = {_list(c.R_over_Rcrit)} R_crit "
        f"(R_crit = {rc:g} S); {_cells(c.fine_over_S, 0.4)}",
        " ".join(parts),
    )


def _row_q(a: Analysis) -> Row:
    c = a.run.config
    rr = a.fig16
    rc = a.r_crit_over_s
    q_paper_way = math.pi * max(0.0, rr.r_max - max(rr.r_min, rc)) if rr.any else 0.0
    ours = (
        f"Q_grasp = {rr.q / math.pi:.3f} pi = {rr.q:.3f} (Delta R = {rr.r_max - rr.r_min:.3g}"
        f" S); counting from R_crit as the paper does: {q_paper_way / math.pi:.3f} pi"
    )
    why = (
        "The paper's 0.18 pi is 0.26 S - 0.08 S. Ours differs through both ends of the "
        "range (rows 8 and 9): "
        + (
            "the lower end lies below R_crit in this model, which widens Delta R; "
            if rr.any and rr.r_min < rc
            else ""
        )
        + "measured from R_crit the difference is only the upper end. Each end is known to one "
        "radius sample; Q_grasp uses the smallest and largest sampled radius with SGR > 0 "
        "(gripper_sim.analysis.sgr.q_grasp)."
    )
    return Row(
        "q_grasp",
        "",
        "",
        ours,
        f"the radius sweep of row 9 (Fig. 16); {_cells(c.fine_over_S, 0.4)}",
        why,
    )


def _q_from_crit(rr: RadiusRange, r_crit: float) -> float:
    """Q_grasp counted from R_crit as the paper does: pi (R_max - max(R_min, R_crit)) / S."""
    return math.pi * max(0.0, rr.r_max - max(rr.r_min, r_crit)) if rr.any else 0.0


def _r_crit_of(p_over_s: float) -> float:
    ref = conventional_base()
    return max(0.0, 0.5 * (p_over_s - (ref.E_1 + ref.E_2) / ref.S))


def _row_palm(a: Analysis) -> Row:
    c = a.run.config
    keys = sorted(a.fig18)
    peaks = [max(a.fig18[k].sgr) for k in keys]
    qs = [a.fig18[k].q / math.pi for k in keys]
    t = a.fig18_trend
    q_steps = monotone_steps(qs)
    s_steps = monotone_steps(peaks)
    qc = [_q_from_crit(a.fig18[k], _r_crit_of(k)) / math.pi for k in keys]
    qc_steps = monotone_steps(qc)
    tops = [a.fig18[k].r_max for k in keys]
    ours = (
        "peak SGR over R: "
        + ", ".join(f"{s:.3f} (P = {k:g} S)" for k, s in zip(keys, peaks, strict=True))
        + "; Q_grasp/pi: "
        + ", ".join(f"{q:.2f}" for q in qs)
        + " (from R_crit: "
        + ", ".join(f"{q:.2f}" for q in qc)
        + ")"
        + f"; SGR along P at fixed R: {t.phrase} ({t.text()})"
    )
    agree_s = t.verdict == "falls"
    agree_q = q_steps[1] > 0 and q_steps[0] == 0
    parts = [
        ("Agrees" if agree_s else "Differs")
        + " for SGR (it "
        + ("falls" if agree_s else t.verdict.replace("no significant trend", "shows no trend"))
        + f" as P grows at fixed R; the peak over R falls in {s_steps[1]} of {sum(s_steps)} "
        "steps) and " + ("agrees" if agree_q else "differs") + " for Q_grasp (it falls in "
        f"{q_steps[1]}, rises in {q_steps[0]} of {sum(q_steps)} steps as P grows).",
        f"Every palm grasps from R = {min(a.fig18[k].r_min for k in keys):g} S (below its "
        "R_crit, row 8), so Q_grasp here follows the upper end, R_max = "
        + ", ".join(f"{v:g}" for v in tops)
        + " S for P = "
        + ", ".join(f"{k:g}" for k in keys)
        + " S. Counted from each palm's R_crit as the "
        "paper does (Eq. 24): Q_grasp/pi = "
        + ", ".join(f"{v:.2f}" for v in qc)
        + f", falling in {qc_steps[1]} and rising in {qc_steps[0]} of {sum(qc_steps)} steps "
        "as P grows.",
        f"Radius resolution {_list(c.R_over_S)} S at Delta = {c.fine_over_S:g} S: "
        "a radius whose region is smaller than a cell or two can read SGR = 0, which makes "
        "the Q_grasp ends coarse (one radius step). The lower ends are affected by the "
        "below-R_crit grasps of row 8.",
    ]
    return Row(
        "palm",
        "",
        "",
        ours,
        f"reference span and E, L_r = 0.75, P = {_list(c.P_over_S)} S, R = "
        f"{_list(c.R_over_S)} S; {_cells(c.fine_over_S, 0.4)}",
        " ".join(parts),
    )


def _row_new(a: Analysis) -> Row:
    c = a.run.config
    rr = a.new_design
    base = new_design_base()
    s001 = next((s for x, s in zip(rr.r_over_s, rr.sgr, strict=True) if abs(x - 0.01) < 1e-9), None)
    if not rr.any:
        ours = "SGR = 0 at every radius tried"
    else:
        ours = (
            f"SGR > 0 for {rr.r_min:.3g} S <= R <= {rr.r_max:.3g} S (upper end between "
            f"{rr.r_max:.3g} S and {_g(rr.above_max)} S); Q_grasp = {rr.q / math.pi:.3f} pi"
        )
        if s001 is not None:
            ours += f"; SGR = {s001:.3f} at R = 0.01 S"
    parts = []
    if rr.any:
        parts.append(
            "Lower end agrees (R_crit = 0 when P = 2E)."
            if rr.r_min <= 0.01 + 1e-9
            else "Lower end differs."
        )
        up = rr.r_max
        parts.append(
            f"Upper end {up:.3g} S against the paper's about 0.25 S "
            f"({'lower' if up < 0.25 else 'higher'} here)."
        )
        cnt = _above_counts(a, "fig20_new_R", "P_2E", "R_over_S", rr.above_max, 1.0)
        if cnt:
            parts.append(
                cnt[0].upper() + cnt[1:] + _above_text(a, "new") + ". The paper names "
                "the reach of the upper links as the limit; the reach at which the "
                "upper links still enclose the disk depends on their tip shape and "
                "their travel limit against their own lower link (MODEL.md 2), "
                "neither given by the paper."
            )
    return Row(
        "new",
        "",
        "",
        ours,
        f"P = 2E = {base.P * MM:.0f} mm ({base.P / base.S:g} S), L_r = 0.75 (L_L = "
        f"{base.L_L * MM:.0f} mm, L_U = {base.L_U * MM:.0f} mm), otherwise Table 2; R = "
        f"{_list(c.new_R_over_S)} S; {_cells(c.fine_over_S, 0.4)}",
        " ".join(parts),
    )


def _row_experiment(a: Analysis) -> Row:
    return Row(
        "experiment",
        "",
        "",
        "not reproduced: the measured trajectories (Fig. 9) are not in the text",
        "section 4: prototype hand, aluminium disks on Perspex (mu_S = 0.31)",
        "No experimental data are available to this project, so no R^2 can be "
        "computed. The engine is checked instead against closed forms, invariances "
        "and properties of the mechanics (test/core/test_physics_closed_form.py, "
        "test_physics_invariance.py, test_physics_properties.py).",
    )


_ROW_BUILDERS: dict[str, Callable[[Analysis], Row]] = {
    "sgr_ref": _row_sgr_ref,
    "lr_opt": _row_lr_opt,
    "lr_slow": _row_lr_slow,
    "E": _row_E,
    "mu_S": _row_mu,
    "omega": _row_omega,
    "nylon": _row_nylon,
    "r_crit": _row_r_crit,
    "r_range": _row_r_range,
    "q_grasp": _row_q,
    "palm": _row_palm,
    "new": _row_new,
    "experiment": _row_experiment,
}


def headline_rows(a: Analysis) -> list[Row]:
    """One filled row per headline result of MODEL-NOTES, in its order."""
    rows = []
    for key, result, paper in HEADLINES:
        r = _ROW_BUILDERS[key](a)
        rows.append(Row(key, result, paper, r.ours, r.inputs, r.why))
    return rows


def _md(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _guidelines(a: Analysis) -> list[str]:
    """Section 6.2.5-style statements, each from the results (with the evidence)."""
    out = []
    arg = _argmax(a.fig11["impulse"])
    if arg:
        v = float(np.mean(arg))
        ratio = f"{v / (1 - v):.2g}:1" if v < 1 else "no upper link"
        out.append(
            f"(i) Link ratio: SGR is highest at L_r = {_lr_text(arg)}, a lower-to-upper "
            f"link ratio of about {ratio} (Fig. 11; the paper: 3:1)."
        )
    t, tp = a.fig12_trend, a.fig12_trend_positive
    singular = (
        a.fig12.values
        and a.fig12.values[0] == 0.0
        and len(a.fig12.peak) > 1
        and a.fig12.peak[0] < max(a.fig12.peak[1:])
    )
    if t.verdict == "falls":
        out.append(
            f"(ii) Offset: SGR falls as E grows ({t.text()}): make E as small as "
            "possible" + (" but not zero (E = 0 is singular here, row 4)." if singular else ".")
        )
    elif tp.verdict == "falls":
        out.append(
            f"(ii) Offset: for E > 0, SGR falls as E grows ({tp.text()}): make E small; "
            f"but E = 0 itself is singular here (row 4; over all E: {t.phrase})."
        )
    else:
        out.append(f"(ii) Offset: no guideline on E from these results ({t.verdict}; {t.text()}).")
    t = a.fig13_trend
    if t.verdict == "rises":
        out.append(
            f"(iii) Surface friction: SGR rises with mu_S ({t.text()}, with F_r raised "
            f"to {a.run.config.high_mu_F_r:g} above mu_S = "
            f"{a.run.config.high_mu_above:g} so the links can push the disk): choose the "
            "highest mu_S the joint torques can still push."
        )
    else:
        out.append(
            f"(iii) Surface friction: no guideline on mu_S from these results "
            f"({t.verdict}; {t.text()})."
        )
    speeds = []
    for cv in a.fig14:
        if cv.crit is None:
            speeds.append(f"mu_S = {cv.mu_S:g}: below the lowest omega tried")
            continue
        tt = cv.profile.time[cv.profile.at(cv.crit)]
        speeds.append(
            f"mu_S = {cv.mu_S:g}: omega = {cv.crit:g} rad/s (mean grasp time {_p(tt, 2)} s)"
        )
    out.append(
        "(iv) Link speed: the highest omega that keeps SGR within "
        f"{a.run.config.omega_tolerance:.0%} of its maximum is " + "; ".join(speeds) + "."
    )
    nylon = next((cv for cv in a.fig14 if abs(cv.mu_S - a.run.config.nylon_mu_S) < 1e-9), None)
    if nylon is not None and nylon.crit is not None:
        ok = nylon.crit >= a.run.config.nylon_omega - 1e-9
        out.append(
            f"Nylon scenario: omega_crit at mu_S = {nylon.mu_S:g} is {nylon.crit:g} rad/s, "
            f"so the paper's {a.run.config.nylon_omega:g} rad/s "
            + (
                "keeps the maximum SGR here too."
                if ok
                else "is above it in this model (SGR already below the tolerance)."
            )
        )
    t = a.fig18_trend
    out.append(
        f"(v) Palm width (section 6.3.2): at a fixed R, SGR {t.phrase} as P grows "
        f"({t.text()}); Q_grasp/pi over P = "
        + ", ".join(f"{k:g} S: {a.fig18[k].q / math.pi:.2f}" for k in sorted(a.fig18))
        + "."
    )
    return out


def _run_table(run: StudyRun) -> list[str]:
    lines = [
        "| family | figure | points | computed | reused | grid step | wall time |",
        "|---|---|---|---|---|---|---|",
    ]
    for fam in run.families:
        steps = sorted({p.grid_over_S for p in fam.parts})
        lines.append(
            f"| {fam.key} | {fam.figure} | {fam.n_points} | {run.computed[fam.key]} | "
            f"{run.reused[fam.key]} | {', '.join(f'{s:g} S' for s in steps)} | "
            f"{run.timings[fam.key]:.1f} s |"
        )
    lines.append(
        f"| maps (Figs. 15, 21, 22, reference) | - | {len(run.maps)} | "
        f"{run.computed.get('maps', 0)} | {run.reused.get('maps', 0)} | "
        f"{run.config.fine_over_S:g} S | {run.timings.get('maps', 0.0):.1f} s |"
    )
    lines.append(
        f"| typical final configurations | - | {len(run.trials)} trials | - | - | - | "
        f"{run.timings.get('trials', 0.0):.1f} s |"
    )
    return lines


def render_document(
    a: Analysis, figures: Mapping[str, str], fig_prefix: str, figures_time: float | None = None
) -> str:
    """docs/REPRODUCTION.md: settings, run times, the headline table and every figure.

    `figures_time`: seconds spent drawing the figures after the run, if measured.
    """
    run = a.run
    c = run.config

    def img(key: str, alt: str) -> str:
        return f"![{alt}]({fig_prefix}{figures[key]})" if key in figures else ""

    out: list[str] = []
    w = out.append
    w("# Reproduction of the paper's design study (sections 5-7)")
    w("")
    w(
        f"Generated by `{run.command or 'gripper-sim reproduce'}` ({c.mode} run, finished "
        f"{run.started}, model source hash `{model_hash()}`). Every number below is computed "
        "by that run from the stored sweep points; rerun the command to regenerate this file "
        f"and its figures (`{fig_prefix}`). The physics is `gripper_sim.core` unchanged "
        "(docs/MODEL.md); nothing was tuned towards the paper's numbers."
    )
    w("")
    w("## How it was run")
    w("")
    w(
        f"* Command: `{run.command or 'gripper-sim reproduce'}`; wall time of this run "
        f"**{run.wall_time:.0f} s** ({run.wall_time / 60:.1f} min) on {run.cpu_count} cores, "
        f"executor `{run.executor}`; {sum(run.computed.values())} grid evaluations computed, "
        f"{sum(run.reused.values())} reused from the stores"
        + (
            ""
            if figures_time is None
            else f"; the figures and this document took {figures_time:.0f} s more (command total "
            f"{run.wall_time + figures_time:.0f} s)"
        )
        + ". The machine is shared: 1-minute "
        f"load average {run.load_average[0]:.1f} at the start and {run.load_average[1]:.1f} at "
        "the end of the run."
    )
    others = [r for r in run.previous_runs if r.get("mode") != c.mode]
    if others:
        prev = others[-1]
        la = prev.get("load_average") or [math.nan, math.nan]
        w(
            f"* Last `{prev.get('mode')}` run recorded in the same store: "
            f"{float(prev.get('wall_time', 0.0)):.0f} s ({prev.get('computed')} computed, "
            f"{prev.get('reused')} reused, finished {prev.get('finished')}, load average "
            f"{float(la[0]):.1f} to {float(la[1]):.1f})."
        )
    w(
        "* Sweeps are stored point by point (`<out>/<family>/<part>/points.jsonl`, keyed by the "
        "full inputs, grid step and model source), so an interrupted run resumes where it "
        "stopped; start-by-start maps are kept as `<out>/maps/<key>.npz`."
    )
    w("")
    w("\n".join(_run_table(run)))
    w("")
    w("## Settings")
    w("")
    w(
        "* Every hand has the span S = 400 mm of Table 2; lengths are set through the "
        "normalised quantities of section 5 (`L_r`, `E_over_S` with E_1 = E_2 = P_O = E, "
        "`P_over_S`, `R_over_S`, `R_over_Rcrit`), which keep S fixed."
    )
    w(f"* Reference inputs: {_ref_inputs()}. First contact `impulse` unless stated.")
    w(
        f"* Grid steps: headline numbers and the families that need a fine SGR resolution (Figs. "
        f"11, 14, 15, 16, 18-19, 20-22): {_cells(c.fine_over_S, 0.4)}, one cell = SGR "
        f"{_cell_sgr(c.fine_over_S):.5f}; large families (Figs. 12, 13 and the L_r "
        f"checks): {_cells(c.coarse_over_S, 0.4)}, one cell = SGR "
        f"{_cell_sgr(c.coarse_over_S):.4f}. The paper's converged step is 0.0125 S."
    )
    w(
        f"* Time cap: t_max = {c.t_max_unit:g} s x max(1, 1 rad/s / omega) (the engine's default "
        "10 s at 1 rad/s, scaled so that slow closings are not cut short)."
    )
    w(
        f"* Critical omega: the highest omega of the list at which SGR, and SGR at every lower "
        f"omega, stays within {c.omega_tolerance:.0%} of its maximum over omega."
    )
    w("")
    w("| figure | value lists |")
    w("|---|---|")
    w(f"| Fig. 11 | L_r {_list(c.L_r)}, both first-contact readings |")
    w(f"| Fig. 12 | E {_list(c.E_over_S)} S x L_r as Fig. 11 |")
    w(
        f"| Fig. 13 | mu_S {_list(c.mu_S)} x L_r as Fig. 11; F_r = {c.high_mu_F_r:g} for mu_S > "
        f"{c.high_mu_above:g} |"
    )
    w(
        f"| Fig. 14 | omega {_list(c.omega)} rad/s x mu_S {_list(c.omega_mu_S)} x L_r "
        f"{_list(c.omega_L_r)} |"
    )
    w(f"| Fig. 15 | mu_S = {c.nylon_mu_S:g}, omega = {c.nylon_omega:g} rad/s |")
    w(
        f"| Fig. 16 | R {_list(c.R_over_Rcrit)} R_crit; "
        f"L_r check at R {_list(c.R_check_over_Rcrit)}"
        " R_crit x L_r as Fig. 11 |"
    )
    w(
        f"| Figs. 18-19 | P {_list(c.P_over_S)} S x R {_list(c.R_over_S)} S at L_r = 0.75; L_r "
        f"check: P as before x L_r {_list(c.P_check_L_r)} at R = 0.1 S |"
    )
    w(
        f"| Figs. 20-22 | new design P = 2E: R {_list(c.new_R_over_S)} S; Fig. 21 at R = "
        f"{_list(c.compare_R_over_S)} S |"
    )
    w("")
    w("## Headline results: the paper against this model")
    w("")
    w('Paper values as listed in MODEL-NOTES ("The paper\'s headline results").')
    w("")
    w("| # | result | paper | ours | inputs | why they differ |")
    w("|---|---|---|---|---|---|")
    for i, row in enumerate(headline_rows(a), 1):
        w(
            f"| {i} | {_md(row.result)} | {_md(row.paper)} | {_md(row.ours)} | "
            f"{_md(row.inputs)} | {_md(row.why)} |"
        )
    w("")
    w("## SGR at the reference for both first-contact readings")
    w("")
    w(
        "MODEL-NOTES item 2 / docs/MODEL.md 5.2: `impulse` (derived velocity jump, the default) "
        "and `paper` (Eqs. 9-10 as printed)."
    )
    w("")
    w(
        "| first_contact | SGR | enveloping | non-enveloping | failed | interfering | "
        "mean grasp time | wall time |"
    )
    w("|---|---|---|---|---|---|---|---|")
    for k, res in a.ref.items():
        cn = res.counts
        w(
            f"| {k} | {res.sgr:.4f} | {cn['enveloping']} | {cn['non_enveloping']} | "
            f"{cn['failed']} | {cn['interfering']} | {_p(res.mean_grasp_time, 3)} s | "
            f"{res.wall_time:.2f} s |"
        )
    w("")
    w(img("reference", "reference maps"))
    w("")
    w("## Figures")
    w("")
    w("### Fig. 11: link length ratio")
    w("")
    w(img("fig11", "Fig. 11"))
    w("")
    for k, p in a.fig11.items():
        w(
            f"* first_contact = {k}: peak SGR {max(p.peak):.4f} at L_r = {_lr_text(_argmax(p))}; "
            f"slowest mean grasp at L_r = {_g(a.fig11_slowest[k])}."
        )
    w("")
    w("Where SGR peaks along L_r, case by case (all tied L_r listed):")
    w("")
    w("| family | case | L_r of the peak | peak SGR | full L_r list |")
    w("|---|---|---|---|---|")
    for o in a.lr_optima:
        w(
            f"| {o.family} | {o.case} | {', '.join(f'{v:g}' for v in o.argmax)} | {o.peak:.4f} | "
            f"{'yes' if o.full_range else 'no'} |"
        )
    w("")
    w("### Fig. 12: offset E")
    w("")
    w(img("fig12", "Fig. 12"))
    w("")
    w("| E / S | peak SGR | L_r of the peak | grasp time at the peak |")
    w("|---|---|---|---|")
    p = a.fig12
    for v, s, arg, t in zip(p.values, p.peak, p.argmax, p.time, strict=True):
        w(f"| {v:g} | {s:.4f} | {', '.join(f'{x:g}' for x in arg) or '-'} | {_p(t, 2)} s |")
    w("")
    w("### Fig. 13: surface friction mu_S")
    w("")
    w(img("fig13", "Fig. 13"))
    w("")
    w("| mu_S | F_r | peak SGR | L_r of the peak | grasp time at the peak |")
    w("|---|---|---|---|---|")
    p = a.fig13
    for v, s, arg, t in zip(p.values, p.peak, p.argmax, p.time, strict=True):
        w(
            f"| {v:g} | {a.fig13_F_r.get(v, math.nan):g} | {s:.4f} | "
            f"{', '.join(f'{x:g}' for x in arg) or '-'} | {_p(t, 2)} s |"
        )
    w("")
    w("### Fig. 14: link speed omega")
    w("")
    w(img("fig14", "Fig. 14"))
    w("")
    w("| omega [rad/s] | " + " | ".join(f"SGR, mu_S = {cv.mu_S:g}" for cv in a.fig14) + " |")
    w("|---|" + "---|" * len(a.fig14))
    for i, om in enumerate(a.fig14[0].profile.values):
        w(f"| {om:g} | " + " | ".join(f"{cv.profile.peak[i]:.4f}" for cv in a.fig14) + " |")
    w(
        "| critical omega | "
        + " | ".join(
            (f"{cv.crit:g}" if cv.crit is not None else "n/a")
            + ("" if cv.crossing is None else f" (crossing {cv.crossing:.2f})")
            for cv in a.fig14
        )
        + " |"
    )
    w("")
    w("### Fig. 15: the nylon scenario")
    w("")
    w(img("fig15", "Fig. 15"))
    w("")
    w(
        f"SGR = {a.nylon.sgr:.4f} ({a.nylon.counts['enveloping']} enveloping starts); region: "
        f"{_shape_text(a.nylon_crescent)}. The reference map (above): "
        f"{_shape_text(crescent(a.ref['impulse']))}."
    )
    w("")
    w("### Fig. 16: object radius, conventional hand")
    w("")
    w(img("fig16", "Fig. 16"))
    w("")
    rr = a.fig16
    w(
        f"R_crit = {a.r_crit_over_s:g} S. SGR > 0 from {rr.r_min:.3g} S to {rr.r_max:.3g} S; "
        f"Q_grasp = {rr.q / math.pi:.3f} pi."
    )
    rc = a.r_crit_over_s
    above = [(x, v) for x, v in zip(rr.r_over_s, rr.sgr, strict=True) if x > rc + 1e-12]
    if above and max(v for _, v in above) > 0:
        k_best = max(range(len(above)), key=lambda i: (above[i][1], -i))
        xb, vb = above[k_best]
        w(
            f"Above R_crit, SGR is highest at R = {xb:.3g} S = {xb / rc:.3g} R_crit "
            f"(SGR {vb:.4f}), "
            + (
                "the first radius tried above R_crit"
                if k_best == 0
                else f"the radius number {k_best + 1} above R_crit"
            )
            + "; the paper: 'a maximum for an object radius that is just above a critical "
            "radius'."
        )
    w("")
    w("| R / R_crit | R / S | SGR |")
    w("|---|---|---|")
    for x, s in zip(rr.r_over_s, rr.sgr, strict=True):
        w(f"| {x / a.r_crit_over_s:.3g} | {x:.3g} | {s:.4f} |")
    w("")
    w("### Figs. 18-19: palm width and object radius at a given span")
    w("")
    w(img("fig18", "Fig. 18"))
    w("")
    w(img("fig19", "Fig. 19"))
    w("")
    w("| P / S | R_crit / S | peak SGR over R | R with SGR > 0 | Q_grasp / pi |")
    w("|---|---|---|---|---|")
    E = conventional_base().E_1 / 0.4
    for pk in sorted(a.fig18):
        rng = a.fig18[pk]
        w(
            f"| {pk:g} | {max(0.0, (pk - 2 * E) / 2):.3g} | {max(rng.sgr):.4f} | "
            f"{rng.r_min:.3g}-{rng.r_max:.3g} S | {rng.q / math.pi:.3f} |"
        )
    w("")
    w("### Figs. 21-22: the conventional hand against the new design (P = 2E)")
    w("")
    w(
        "| R / S | conventional SGR | typical final (conventional) | new design SGR | "
        "typical final (new) |"
    )
    w("|---|---|---|---|---|")
    for rad in c.compare_R_over_S:
        cells = []
        for k in (f"conventional_R{rad:g}", f"new_R{rad:g}"):
            tr = run.trials.get(k)
            desc = "every start interferes"
            if tr is not None:
                desc = (
                    f"{tr.outcome.replace('_', '-')}, {'+'.join(tr.contacts) or 'no contact'}"
                    f", final centre ({tr.x[-1] * MM:.0f}, {tr.y[-1] * MM:.0f}) mm"
                )
            cells += [f"{run.maps[k].sgr:.4f}", desc]
        w(f"| {rad:g} | " + " | ".join(cells) + " |")
    w("")
    ratios = []
    for rad in c.compare_R_over_S:
        sc, sn = run.maps[f"conventional_R{rad:g}"].sgr, run.maps[f"new_R{rad:g}"].sgr
        ratios.append(
            f"R = {rad:g} S: new {sn:.3f} vs conventional {sc:.3f} ("
            + (f"{sn / sc:.2f} x" if sc > 0 else "conventional has none")
            + ")"
        )
    w(
        "The paper (section 7): the new design's SGR is significantly larger for the larger "
        "objects, and only the new design grasps R = 0.05 S in an enveloping way. Here: "
        + "; ".join(ratios)
        + "."
    )
    w("")
    for rad in c.compare_R_over_S:
        w(img(f"fig21_{rad:g}", f"Fig. 21, R = {rad:g} S"))
        w("")
    w("| design | smallest R with SGR > 0 | largest R with SGR > 0 | Q_grasp / pi |")
    w("|---|---|---|---|")
    for name, rng in (
        ("conventional (P = 0.2 S)", a.fig16),
        ("new (P = 2E = 0.04 S)", a.new_design),
    ):
        w(f"| {name} | {rng.r_min:.3g} S | {rng.r_max:.3g} S | {rng.q / math.pi:.3f} |")
    w("")
    w(img("fig22", "Fig. 22"))
    w("")
    w("## Design guidelines computed from these results (sections 6.2.5, 6.3.2)")
    w("")
    for g in _guidelines(a):
        w(f"* {g}")
    w("")
    out.extend(options_section(c))  # link end shapes and finger interference
    w("## What the model does that the paper does not say")
    w("")
    for note in _observations(a):
        w(f"* {note}")
    w("")
    return "\n".join(out)


def _observations(a: Analysis) -> list[str]:
    """Behaviour of the model worth the physics owner's attention, from the results."""
    out = []
    if a.fig16_positive_below_crit:
        pinch = _below_crit_text(a)
        out.append(
            "Enveloping grasps at or below R_crit (Eq. 24): SGR > 0 at R = "
            + ", ".join(f"{x:g} S" for x in a.fig16_positive_below_crit)
            + f" for the conventional hand. {pinch}"
        )
    off = [(k, *_off_centre(v)) for k, v in a.run.maps.items()]
    off = [o for o in off if o[1] > 0]
    if off:
        out.append(
            "Enveloping grasps off the centreline (section 5 says every successful grasp "
            "ends on it when the fingers move symmetrically and can push the disk), "
            "maps with more than 1 mm: "
            + "; ".join(f"{k}: {n} of {m} (up to {xm * MM:.0f} mm)" for k, n, m, xm in off)
            + "."
        )
    p12 = a.fig12
    if p12.values and p12.values[0] == 0.0 and len(p12.peak) > 1:
        out.append(
            f"E = 0 is a singular limit: peak SGR {p12.peak[0]:.4f} at E = 0 against "
            f"{p12.peak[1]:.4f} at E = {p12.values[1]:g} S (the reference disk is then "
            "exactly R_crit; see row 4)."
        )
    ref = a.ref["impulse"]
    four = int(
        np.count_nonzero(
            (ref.outcome == L.OUTCOME_NON_ENVELOPING) & ((ref.contact & 0b1111) == 0b1111)
        )
    )
    if four:
        out.append(
            f"At the reference, {four} starts end with all four links touching but no "
            "translational form closure (classified non-enveloping, as MODEL.md 5.4 "
            "says); the paper's text never mentions four-contact grasps that are not "
            "enveloping."
        )
    cell = _cell_sgr(a.run.config.fine_over_S)
    flat = []
    for cv in a.fig14:
        if cv.crit is None:
            continue
        low = [
            s
            for w, s in zip(cv.profile.values, cv.profile.peak, strict=True)
            if w <= cv.crit + 1e-12
        ]
        spread = (max(low) - min(low)) / cell
        if spread > 0.5:
            flat.append(
                f"mu_S = {cv.mu_S:g}: {spread:.0f} grid cells ({min(low):.4f} to "
                f"{max(low):.4f}) up to omega_crit = {cv.crit:g} rad/s"
            )
    if flat:
        out.append(
            "Below the critical omega SGR still changes a little with omega ("
            + "; ".join(flat)
            + "), within the tolerance; section 6.2.4 expects no "
            "dependence there (the disk rolls without slip, purely geometrically)."
        )
    p = a.fig11["impulse"]
    if p.values and p.values[-1] >= 1.0 - 1e-9:
        out.append(f"At L_r = 1 (no upper links) SGR = {p.peak[-1]:.4f}.")
    return out
