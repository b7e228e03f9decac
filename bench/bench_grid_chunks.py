"""Cost of running the SGR grid in interruptible chunks (analysis/sgr.py) against one call.

Run: .venv/bin/python bench/bench_grid_chunks.py [--rounds N] [--step DELTA]

Interleaves N rounds of the reference grid (or `--step` in m) run as one compiled call
(`core.trial.run_grid`) and in chunks of about CHUNK_TARGET_S (`run_grid_chunked`),
checks that both give the same rows, and prints the CPU and wall time of each round and
the ratio of the minima. Each chunk ends with the parallel region's threads joining; on
a machine whose cores are busy with other processes, every join waits for a thread to
be scheduled again, so the ratio grows with the machine's load: compare ratios of one
run, on an otherwise idle machine.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from gripper_sim.analysis import sgr
from gripper_sim.core.trial import run_grid
from gripper_sim.model.engine import pack_params
from gripper_sim.model.params import GraspInputs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--step", type=float, default=None, help="grid step, m")
    args = parser.parse_args()
    inputs = GraspInputs()
    grid = sgr.grid_starts(inputs, args.step)
    prm = pack_params(inputs)
    whole = np.zeros((grid.n, 9))
    run_grid(prm, grid.x[:1], grid.y[:1], whole[:1])  # compile / load outside the clock
    one: list[tuple[float, float]] = []
    chunked: list[tuple[float, float]] = []
    for _ in range(args.rounds):
        c, w = time.process_time(), time.perf_counter()
        run_grid(prm, grid.x, grid.y, whole)
        one.append((time.process_time() - c, time.perf_counter() - w))
        c, w = time.process_time(), time.perf_counter()
        rows, _ = sgr.run_grid_chunked(prm, grid)
        chunked.append((time.process_time() - c, time.perf_counter() - w))
        assert np.array_equal(rows, whole), "chunked rows differ from one call"
    for name, runs in (("one call", one), ("chunked", chunked)):
        shown = ", ".join(f"{c:.2f}/{w:.2f}" for c, w in runs)
        print(f"{name:9s} CPU/wall s: {shown}")
    cpu = min(c for c, _ in chunked) / min(c for c, _ in one)
    wall = min(w for _, w in chunked) / min(w for _, w in one)
    print(f"{grid.n} starts; chunked / one call, minima: CPU {cpu:.2f}, wall {wall:.2f}")


if __name__ == "__main__":
    main()
