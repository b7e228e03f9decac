"""A sweep locally (points one after another, each on every core) versus on a Dask
LocalCluster of worker processes (one point per task, NUMBA_NUM_THREADS=1 per worker).

Each configuration writes into a fresh temporary directory (nothing reused) after one
warm-up point, so the numba compile of every process is outside the timing. Reported:
wall time, points per second, and whether the Dask results equal the local ones exactly
(SGR and outcome counts of every point).

Usage: .venv/bin/python bench/bench_sweep.py [--param L_r=0.5:1.0:0.05] [--grid-step 0.01]
       [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from gripper_sim.analysis.sweep import (  # noqa: E402
    DaskEvaluator,
    SweepResult,
    SweepSpec,
    make_point,
    parse_axis,
    run_sweep,
)
from gripper_sim.model.params import GraspInputs  # noqa: E402


def _rows(r: SweepResult) -> list[tuple[str, float, dict[str, int]]]:
    return [(x.point.key, x.sgr, x.counts) for x in r.results]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--param", action="append", default=None)
    ap.add_argument("--grid-step", type=float, default=0.01)
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()
    params = a.param or ["L_r=0.5:1.0:0.05"]
    spec = SweepSpec(GraspInputs(), tuple(parse_axis(p) for p in params), a.grid_step)
    n = spec.n_points
    from distributed import LocalCluster

    from gripper_sim.analysis.sweep import compute_point

    first = make_point(GraspInputs(), [], a.grid_step)
    compute_point(first.inputs, first.grid_step)  # warm-up: compile in this process
    out: dict[str, object] = {"points": n, "grid_step": a.grid_step, "params": params}
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        local = run_sweep(spec, Path(tmp) / "local", progress=False)
        out["local_s"] = time.perf_counter() - t0
        with LocalCluster(
            n_workers=a.workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            env={"NUMBA_NUM_THREADS": "1"},
        ) as cluster:
            ev = DaskEvaluator(cluster.scheduler_address)
            try:
                warm = SweepSpec(
                    GraspInputs(), (parse_axis("mu_L=0.4,0.41,0.42,0.43"),), a.grid_step
                )
                run_sweep(warm, Path(tmp) / "warm", evaluator=ev, progress=False)
                t0 = time.perf_counter()
                remote = run_sweep(spec, Path(tmp) / "dask", evaluator=ev, progress=False)
                out["dask_s"] = time.perf_counter() - t0
                out["dask_numba_threads"] = sorted(
                    {int(r.summary["numba_threads"]) for r in remote.results}
                )
            finally:
                ev.close()
        out["identical"] = _rows(local) == _rows(remote)
    out["local_points_per_s"] = n / float(out["local_s"])  # type: ignore[arg-type]
    out["dask_points_per_s"] = n / float(out["dask_s"])  # type: ignore[arg-type]
    print(json.dumps(out, indent=2))
    return 0 if out["identical"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
