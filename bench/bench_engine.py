"""Benchmark of the physics core: one trial, and the reference SGR grid.

Run: .venv/bin/python bench/bench_engine.py [--repeat N]

Prints, after compilation (numba caches on disk; the first call of a fresh checkout
compiles for ~20-40 s):
* one trial at the reference inputs (centred start and the off-centre start), median of
  N runs: wall time per trial, steps, steps/s;
* the reference grid (Delta = 0.0125 S, ~2,500 starts) on the grid engine with all cores
  and with one thread: wall time, trial-steps/s;
* the same grid through `simulate()` start by start (no time series kept by the grid
  engine, all of them by simulate): wall time and the grid engine's speed-up.
Timings are noisy on shared machines: compare the ratios printed in one run.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numba

from gripper_sim.analysis.sgr import compute_sgr, grid_starts
from gripper_sim.core import layout as L
from gripper_sim.core.trial import initial_state, start_clearance
from gripper_sim.model.engine import pack_params, simulate
from gripper_sim.model.params import GraspInputs


def _time_trial(x: float, y: float, repeat: int) -> tuple[float, int]:
    simulate(x_i=x, y_i=y)  # warm
    times = []
    steps = 0
    for _ in range(repeat):
        t0 = time.perf_counter()
        tr = simulate(x_i=x, y_i=y)
        times.append(time.perf_counter() - t0)
        steps = tr.steps
    return statistics.median(times), steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=20)
    args = parser.parse_args()
    inputs = GraspInputs()
    print(f"cores: {os.cpu_count()}, numba threads: {numba.config.NUMBA_NUM_THREADS}")
    print("\n== one trial (simulate(), time series recorded), median of", args.repeat)
    for x, y in ((0.0, 0.12), (0.09, 0.06)):
        wall, steps = _time_trial(x, y, args.repeat)
        print(
            f"start ({x:5.3f}, {y:5.3f}) m: {wall * 1e3:7.2f} ms per trial, {steps:5d} steps, "
            f"{steps / wall / 1e6:5.2f} M steps/s"
        )

    print("\n== reference grid (Delta = 0.0125 S)")
    compute_sgr(inputs, 0.08)  # warm the grid kernel
    res = compute_sgr(inputs)
    n_sim = res.counts["enveloping"] + res.counts["non_enveloping"] + res.counts["failed"]
    print(
        f"starts {res.grid.n}, simulated {n_sim}, interfering {res.counts['interfering']}, "
        f"SGR {res.sgr:.4f}"
    )
    print(
        f"grid engine, {numba.get_num_threads()} threads: {res.wall_time:6.3f} s wall, "
        f"{res.steps / res.wall_time / 1e6:5.2f} M trial-steps/s ({res.steps} trial-steps)"
    )
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    one = compute_sgr(inputs)
    numba.set_num_threads(threads)
    print(
        f"grid engine, 1 thread:  {one.wall_time:6.3f} s wall, "
        f"{one.steps / one.wall_time / 1e6:5.2f} M trial-steps/s "
        f"(parallel speed-up {one.wall_time / res.wall_time:4.2f}x)"
    )
    grid = grid_starts(inputs)
    prm = pack_params(inputs)
    t0 = time.perf_counter()
    for x, y in zip(grid.x, grid.y, strict=True):
        p = prm.copy()
        p[L.P_X0] = x
        p[L.P_Y0] = y
        if start_clearance(p, initial_state(p)) < 0.0:
            continue
        simulate(inputs, x_i=float(x), y_i=float(y))
    t_sim = time.perf_counter() - t0
    print(
        f"simulate() start by start: {t_sim:6.3f} s wall; grid engine speed-up "
        f"{t_sim / res.wall_time:5.1f}x"
    )


if __name__ == "__main__":
    main()
