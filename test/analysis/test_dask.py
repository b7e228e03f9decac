"""A sweep on a Dask distributed cluster equals the local run, point by point, exactly."""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from gripper_sim.analysis import sweep as sw
from gripper_sim.analysis.sweep import DaskEvaluator, SweepSpec, parse_axis, run_sweep
from gripper_sim.cli import main
from gripper_sim.model.params import GraspInputs

distributed = pytest.importorskip("distributed")

STEP = 0.04


@pytest.fixture(scope="module")
def cluster() -> Iterator[Any]:
    """Two single-threaded workers as threads of this process (no second numba compile)."""
    lc = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None
    )
    try:
        yield lc
    finally:
        lc.close()


def _spec() -> SweepSpec:
    return SweepSpec(
        GraspInputs(), (parse_axis("L_r=0.6:0.9:0.1"), parse_axis("mu_S=0.31,0.56")), STEP
    )


def _rows(result: sw.SweepResult) -> list[tuple[Any, ...]]:
    return [
        (
            r.point.index,
            r.point.key,
            r.sgr,
            r.counts,
            r.summary["mean_grasp_time"],
            r.summary["trial_steps"],
            r.summary["n_starts"],
        )
        for r in result.results
    ]


def test_dask_equals_local(cluster: Any, tmp_path: Path) -> None:
    local = run_sweep(_spec(), tmp_path / "local")
    ev = DaskEvaluator(cluster.scheduler_address)
    try:
        remote = run_sweep(_spec(), tmp_path / "dask", evaluator=ev)
    finally:
        ev.close()
    assert remote.executor.startswith("dask ")
    assert remote.computed == 8
    assert _rows(remote) == _rows(local)
    # both workers share this machine's cores: numba threads per task = cores / 2 threads
    want = max(1, (os.cpu_count() or 1) // 2)
    assert {r.summary["numba_threads"] for r in remote.results} == {want}
    # the client wrote every point as it completed, in the same store format
    stored, damaged = sw.PointStore(tmp_path / "dask" / sw.POINTS_FILE).load()
    assert damaged == 0 and set(stored) == {r.point.key for r in local.results}


def test_interrupted_dask_sweep_resumes(cluster: Any, tmp_path: Path) -> None:
    class StopError(Exception):
        pass

    n = 0

    def stop_after_2(_: sw.PointResult) -> None:
        nonlocal n
        n += 1
        if n == 2:
            raise StopError

    ev = DaskEvaluator(cluster.scheduler_address, task_threads=1)
    try:
        with pytest.raises(StopError):
            run_sweep(_spec(), tmp_path, evaluator=ev, on_point=stop_after_2)
        calls: list[GraspInputs] = []

        def counting(inputs: GraspInputs, step: float) -> dict[str, Any]:
            calls.append(inputs)
            return sw.compute_point(inputs, step)

        resumed = run_sweep(_spec(), tmp_path, evaluator=sw.LocalEvaluator(counting))
    finally:
        ev.close()
    assert resumed.reused == 2 and len(calls) == 6
    assert _rows(resumed) == _rows(run_sweep(_spec(), tmp_path / "whole"))


def test_cli_uses_scheduler_from_environment(
    cluster: Any,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv(sw.SCHEDULER_ENV, cluster.scheduler_address)
    argv = ["sweep", "--param", "L_r=0.7,0.8", "--grid-step", "0.04", "--json", "--no-plots"]
    assert main([*argv, "--out", str(tmp_path / "a")]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["executor"] == f"dask {cluster.scheduler_address}"
    # --scheduler local overrides the environment
    assert main([*argv, "--out", str(tmp_path / "b"), "--scheduler", "local"]) == 0
    local = json.loads(capsys.readouterr().out)
    assert local["executor"] == "local"
    strip = [
        {k: p[k] for k in ("values", "sgr", "counts", "mean_grasp_time", "key")}
        for p in doc["points"]
    ]
    assert strip == [
        {k: p[k] for k in ("values", "sgr", "counts", "mean_grasp_time", "key")}
        for p in local["points"]
    ]


def test_unreachable_scheduler_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rc = main(
        [
            "sweep",
            "--param",
            "L_r=0.7",
            "--grid-step",
            "0.04",
            "--out",
            str(tmp_path / "x"),
            "--scheduler",
            "tcp://127.0.0.1:9",
        ]
    )
    err = capsys.readouterr().err
    assert rc == 1 and len(err.strip().splitlines()) == 1
    assert "cannot connect to the Dask scheduler" in err
    assert not (tmp_path / "x").exists()
