"""Successful grasp range (Eqs. 20-21) and grasping ability (Eq. 22) on the grid engine.

The workspace is the half disc of radius S/2, y >= 0 (Fig. 10). Starts lie on a
cell-centred grid of step Delta (default 0.0125 S), symmetric about x = 0; starts whose
disk overlaps a link or the palm count as zero; the denominator is always the full
0.125 pi S^2. Every start is simulated with the compiled `run_grid`, the same trial loop
`simulate()` runs.
"""

from __future__ import annotations

import csv
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ..core import layout as L
from ..core.trial import run_grid
from ..errors import InputError
from ..model.engine import OUTCOMES, REASONS, contact_bodies, pack_params
from ..model.params import GraspInputs

__all__ = [
    "DEFAULT_STEP_OVER_S",
    "GridSpec",
    "SGRResult",
    "grid_starts",
    "GridPlan",
    "GridInterrupted",
    "CHUNK_TARGET_S",
    "run_grid_chunked",
    "compute_sgr",
    "sgr_from_outcomes",
    "workspace_area",
    "q_grasp",
]

FloatArray = npt.NDArray[np.float64]

DEFAULT_STEP_OVER_S = 0.0125  # Delta / S (section 5)


def workspace_area(inputs: GraspInputs) -> float:
    """A_WS = 0.125 pi S^2, m^2 (the half disc of radius S/2)."""
    return 0.125 * math.pi * inputs.S**2


@dataclass(frozen=True)
class GridSpec:
    """Cell-centred starts inside the workspace: x = (i + 1/2) Delta, y = (j + 1/2) Delta."""

    step: float  # m, Delta
    x: FloatArray  # m
    y: FloatArray  # m

    @property
    def n(self) -> int:
        return int(self.x.shape[0])


def grid_starts(inputs: GraspInputs, step: float | None = None) -> GridSpec:
    """Every cell centre of step `step` (default 0.0125 S) inside the half disc."""
    r = inputs.workspace_radius
    d = DEFAULT_STEP_OVER_S * inputs.S if step is None else float(step)
    if not math.isfinite(d) or d <= 0.0:
        raise InputError("grid_step", step, "must be a positive length in m")
    if d > r:
        raise InputError("grid_step", step, f"must not exceed the workspace radius S/2 = {r:.4g} m")
    n = math.ceil(r / d)
    if (2 * n) * n > 4_000_000:
        raise InputError("grid_step", step, "gives more than 4 million starts; use a larger step")
    i = np.arange(-n, n)
    j = np.arange(0, n)
    xx, yy = np.meshgrid((i + 0.5) * d, (j + 0.5) * d, indexing="ij")
    inside = xx**2 + yy**2 <= r * r
    return GridSpec(step=d, x=np.ascontiguousarray(xx[inside]), y=np.ascontiguousarray(yy[inside]))


@dataclass(frozen=True)
class SGRResult:
    """Outcome of every start of a grid and the metrics of Eqs. 20-21."""

    inputs: GraspInputs
    grid: GridSpec
    outcome: npt.NDArray[np.int64]  # OUTCOME_* codes per start
    reason: npt.NDArray[np.int64]
    time: FloatArray  # s, time at the end of each trial
    final: FloatArray  # (n, 3): x, y (m), theta (rad)
    contact: npt.NDArray[np.int64]  # final CONTACT bits
    wall_time: float  # s, the grid's run (compilation excluded)
    steps: int  # trial-steps simulated
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def sgr(self) -> float:
        """SGR = (cells with an enveloping grasp) Delta^2 / (0.125 pi S^2)."""
        n_env = int(np.count_nonzero(self.outcome == L.OUTCOME_ENVELOPING))
        return n_env * self.grid.step**2 / workspace_area(self.inputs)

    @property
    def counts(self) -> dict[str, int]:
        return {
            name: int(np.count_nonzero(self.outcome == code)) for code, name in OUTCOMES.items()
        }

    @property
    def mean_grasp_time(self) -> float:
        """Mean time of the successful (enveloping) grasps, s; NaN if there is none."""
        ok = self.outcome == L.OUTCOME_ENVELOPING
        return float(self.time[ok].mean()) if np.any(ok) else math.nan

    def summary(self) -> dict[str, Any]:
        """The JSON-ready result of `gripper-sim sgr --json`."""
        mgt = self.mean_grasp_time
        return {
            "sgr": self.sgr,
            "counts": self.counts,
            "mean_grasp_time": None if math.isnan(mgt) else mgt,
            "grid_step": self.grid.step,
            "n_starts": self.grid.n,
            "wall_time": self.wall_time,
            "trial_steps": self.steps,
            "trial_steps_per_s": self.steps / self.wall_time if self.wall_time > 0 else None,
            "S": self.inputs.S,
            "workspace_area": workspace_area(self.inputs),
            **self.extra,
        }

    def write_csv(self, path: str | Path) -> Path:
        """One row per start: x_i, y_i (m), outcome, reason, time (s), final pose, contacts."""
        p = Path(path)
        with p.open("w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(
                [
                    "x_i_m",
                    "y_i_m",
                    "outcome",
                    "reason",
                    "time_s",
                    "x_final_m",
                    "y_final_m",
                    "theta_final_rad",
                    "contacts",
                ]
            )
            for k in range(self.grid.n):
                w.writerow(
                    [
                        f"{self.grid.x[k]:.9g}",
                        f"{self.grid.y[k]:.9g}",
                        OUTCOMES[int(self.outcome[k])],
                        REASONS[int(self.reason[k])],
                        f"{self.time[k]:.6g}",
                        f"{self.final[k, 0]:.9g}",
                        f"{self.final[k, 1]:.9g}",
                        f"{self.final[k, 2]:.9g}",
                        "+".join(contact_bodies(int(self.contact[k]))),
                    ]
                )
        return p


@dataclass(frozen=True)
class GridPlan:
    """What a grid run is about to do: its size and the estimated wall time."""

    n_starts: int
    estimate_s: float  # s, from a timed sample of the grid's own starts

    def line(self) -> str:
        """e.g. `1,571,280 starts, about 3 min 20 s (timed on 64 of them)`."""
        return (
            f"{self.n_starts:,} starts, about {_duration(self.estimate_s)} "
            f"(timed on {min(self.n_starts, _SAMPLE_STARTS)} of them)"
        )


class GridInterrupted(KeyboardInterrupt):
    """Ctrl-C during a grid run; `done` marks the starts finished, `out` their rows."""

    def __init__(self, grid: GridSpec, out: FloatArray, done: npt.NDArray[np.bool_]) -> None:
        super().__init__(f"{int(done.sum())} of {grid.n} starts finished")
        self.grid = grid
        self.out = out
        self.done = done


def _duration(seconds: float) -> str:
    if seconds < 60.0:
        return f"{max(seconds, 1.0):.0f} s"
    minutes, sec = divmod(round(seconds), 60)
    if minutes < 60:
        return f"{minutes} min {sec} s"
    return f"{minutes // 60} h {minutes % 60} min"


CHUNK_TARGET_S = 0.2  # s, wall time of one compiled call: Ctrl-C is seen between calls
_SAMPLE_STARTS = 64  # starts timed for the estimate (a random sample of the grid)


def run_grid_chunked(
    prm: FloatArray,
    grid: GridSpec,
    *,
    on_plan: Callable[[GridPlan], None] | None = None,
    progress: bool | None = None,
) -> tuple[FloatArray, float]:
    """Every start of `grid` in compiled chunks of about CHUNK_TARGET_S; (rows, wall s).

    The starts run in a fixed random order, so every chunk is a fair sample of the grid:
    the first one gives the estimate reported to `on_plan`, and the chunk size follows
    the measured rate. A KeyboardInterrupt (Ctrl-C) is raised between chunks, at most
    about one chunk after the signal, as GridInterrupted with the rows finished so far.
    Each start's trial is independent: the rows equal those of one `run_grid` call.
    `progress`: a tqdm bar on stderr (None: only when stderr is a terminal).
    """
    n = grid.n
    out = np.zeros((n, 9))
    done = np.zeros(n, dtype=np.bool_)
    if n == 0:
        return out, 0.0
    order = np.random.default_rng(0).permutation(n)
    run_grid(prm, grid.x[:1], grid.y[:1], out[:1].copy())  # compile / load outside the clock
    bar = None
    wall = 0.0
    pos = 0
    size = min(n, _SAMPLE_STARTS)
    try:
        while pos < n:
            idx = order[pos : pos + size]
            rows = np.zeros((idx.shape[0], 9))
            t0 = time.perf_counter()
            run_grid(prm, grid.x[idx], grid.y[idx], rows)
            dt = time.perf_counter() - t0
            wall += dt
            out[idx] = rows
            done[idx] = True
            pos += idx.shape[0]
            rate = pos / max(wall, 1e-9)  # starts/s so far
            if pos == idx.shape[0]:  # the timed sample: the estimate, then the bar
                if on_plan is not None:
                    on_plan(GridPlan(n, n / rate))
                bar = _progress_bar(n, progress)
            if bar is not None:
                bar.update(idx.shape[0])
            size = int(min(max(rate * CHUNK_TARGET_S, 16), 1_000_000))
    except KeyboardInterrupt:
        raise GridInterrupted(grid, out, done) from None
    finally:
        if bar is not None:
            bar.close()
    return out, wall


def _progress_bar(total: int, progress: bool | None) -> Any:
    import sys

    if progress is None:
        progress = sys.stderr.isatty()
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="start", file=sys.stderr, dynamic_ncols=True)


def compute_sgr(
    inputs: GraspInputs,
    step: float | None = None,
    *,
    on_plan: Callable[[GridPlan], None] | None = None,
    progress: bool | None = False,
) -> SGRResult:
    """Simulate every start of the grid (all cores) and return the SGR result.

    `on_plan` receives the size and the estimate before the bulk of the work;
    `progress` shows a tqdm bar (None: when stderr is a terminal). Ctrl-C raises
    GridInterrupted within about CHUNK_TARGET_S."""
    grid = grid_starts(inputs, step)
    out, wall = run_grid_chunked(pack_params(inputs), grid, on_plan=on_plan, progress=progress)
    return SGRResult(
        inputs=inputs,
        grid=grid,
        outcome=out[:, 0].astype(np.int64),
        reason=out[:, 1].astype(np.int64),
        time=out[:, 2].copy(),
        final=out[:, 4:7].copy(),
        contact=out[:, 7].astype(np.int64),
        wall_time=wall,
        steps=int(out[:, 3].sum()),
    )


def sgr_from_outcomes(
    inputs: GraspInputs,
    step: float,
    x: Sequence[float],
    y: Sequence[float],
    outcomes: Sequence[str],
    times: Sequence[float] | None = None,
) -> SGRResult:
    """An SGR result from externally obtained outcomes (e.g. recorded bags).

    Starts of the grid that are missing from `x, y` are treated as interfering only if
    the disk overlaps the hand there; otherwise they are an error (the grid is incomplete).
    """
    grid = grid_starts(inputs, step)
    codes = {name: code for code, name in OUTCOMES.items()}
    index = {
        (round(float(a) / grid.step * 2), round(float(b) / grid.step * 2)): k
        for k, (a, b) in enumerate(zip(grid.x, grid.y, strict=True))
    }
    outcome = np.full(grid.n, -1, dtype=np.int64)
    tt = np.zeros(grid.n)
    for k, (a, b, o) in enumerate(zip(x, y, outcomes, strict=True)):
        key = (round(float(a) / grid.step * 2), round(float(b) / grid.step * 2))
        if key not in index:
            raise InputError(
                "start", (a, b), f"is not a cell centre of the grid of step {grid.step:g} m"
            )
        if o not in codes:
            raise InputError("outcome", o, f"must be one of {', '.join(OUTCOMES.values())}")
        outcome[index[key]] = codes[o]
        if times is not None:
            tt[index[key]] = float(times[k])
    missing = np.flatnonzero(outcome < 0)
    if missing.size:
        from ..core.trial import initial_state, start_clearance

        prm = pack_params(inputs)
        for k in missing.tolist():
            p = prm.copy()
            p[L.P_X0] = grid.x[k]
            p[L.P_Y0] = grid.y[k]
            if start_clearance(p, initial_state(p)) < 0.0:
                outcome[k] = L.OUTCOME_INTERFERING
            else:
                raise InputError(
                    "bags",
                    f"{missing.size} starts",
                    "the grid is incomplete: no outcome for "
                    f"the start ({grid.x[k]:.4g}, {grid.y[k]:.4g}) m",
                )
    return SGRResult(
        inputs=inputs,
        grid=grid,
        outcome=outcome,
        reason=np.zeros(grid.n, dtype=np.int64),
        time=tt,
        final=np.full((grid.n, 3), np.nan),
        contact=np.zeros(grid.n, dtype=np.int64),
        wall_time=0.0,
        steps=0,
    )


def q_grasp(
    radii_over_s: Sequence[float], sgr_values: Sequence[float]
) -> tuple[float, float, float]:
    """Grasping ability Q_grasp = pi Delta R / S (Eq. 22) from a radius sweep.

    Delta R is the span of radii with SGR > 0 (R_min to R_max of the sweep's positive
    points). Returns (Q_grasp, R_min/S, R_max/S); zeros if no radius succeeds.
    """
    r = np.asarray(radii_over_s, dtype=np.float64)
    s = np.asarray(sgr_values, dtype=np.float64)
    ok = s > 0.0
    if not np.any(ok):
        return 0.0, 0.0, 0.0
    r_min = float(r[ok].min())
    r_max = float(r[ok].max())
    return math.pi * (r_max - r_min), r_min, r_max
