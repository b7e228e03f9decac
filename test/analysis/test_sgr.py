"""Successful grasp range: grid and area arithmetic, symmetry, equality with simulate()."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from gripper_sim.analysis.sgr import (
    compute_sgr,
    grid_starts,
    q_grasp,
    sgr_from_outcomes,
    workspace_area,
)
from gripper_sim.cli import main
from gripper_sim.core import layout as L
from gripper_sim.errors import InputError
from gripper_sim.model.engine import OUTCOMES, check_start, simulate
from gripper_sim.model.params import GraspInputs


def test_reference_grid_arithmetic() -> None:
    inputs = GraspInputs()
    grid = grid_starts(inputs)
    assert grid.step == pytest.approx(0.0125 * inputs.S)
    # cell centres (i + 1/2) Delta inside the half disc: about A_WS / Delta^2 = 2513 cells
    assert grid.n == 2512
    assert workspace_area(inputs) == pytest.approx(0.125 * math.pi * 0.4**2)
    assert np.all(grid.y > 0) and np.all(np.hypot(grid.x, grid.y) <= inputs.S / 2)
    assert np.allclose(np.sort(grid.x), np.sort(-grid.x))  # symmetric about x = 0
    frac = grid.x / grid.step - 0.5
    np.testing.assert_allclose(frac, np.round(frac), atol=1e-9)  # cell centres


def test_grid_step_validation() -> None:
    inputs = GraspInputs()
    for bad in (0.0, -0.01, math.nan, 0.3):
        with pytest.raises(InputError) as exc:
            grid_starts(inputs, bad)
        assert "grid_step" in str(exc.value)


def test_sgr_denominator_is_the_full_half_disc() -> None:
    res = compute_sgr(GraspInputs(), 0.02)
    n_env = res.counts["enveloping"]
    assert res.sgr == pytest.approx(n_env * 0.02**2 / (0.125 * math.pi * 0.4**2))
    assert sum(res.counts.values()) == res.grid.n
    # interference: exactly the starts where the disk overlaps the open hand
    for k in range(res.grid.n):
        inputs = GraspInputs(x_i=float(res.grid.x[k]), y_i=float(res.grid.y[k]))
        try:
            check_start(inputs)
            overlaps = False
        except InputError:
            overlaps = True
        assert overlaps == (res.outcome[k] == L.OUTCOME_INTERFERING)


def test_map_is_mirror_symmetric() -> None:
    res = compute_sgr(GraspInputs(), 0.01)
    key = {
        (round(x / 0.005), round(y / 0.005)): o
        for x, y, o in zip(res.grid.x, res.grid.y, res.outcome, strict=True)
    }
    for (i, j), o in key.items():
        assert key[(-i, j)] == o


def test_grid_engine_equals_simulate_start_by_start() -> None:
    inputs = GraspInputs()
    res = compute_sgr(inputs, 0.025)
    for k in range(res.grid.n):
        if res.outcome[k] == L.OUTCOME_INTERFERING:
            continue
        tr = simulate(inputs, x_i=float(res.grid.x[k]), y_i=float(res.grid.y[k]))
        assert tr.outcome == OUTCOMES[int(res.outcome[k])]
        assert tr.time == pytest.approx(res.time[k], abs=1e-12)
        assert tr.final["x"] == res.final[k, 0] and tr.final["y"] == res.final[k, 1]


def test_sgr_from_outcomes_round_trip() -> None:
    inputs = GraspInputs()
    res = compute_sgr(inputs, 0.025)
    ok = res.outcome != L.OUTCOME_INTERFERING
    again = sgr_from_outcomes(
        inputs,
        0.025,
        res.grid.x[ok],
        res.grid.y[ok],
        [OUTCOMES[int(o)] for o in res.outcome[ok]],
        res.time[ok],
    )
    assert again.sgr == res.sgr and again.counts == res.counts
    with pytest.raises(InputError):  # an incomplete grid is refused
        sgr_from_outcomes(
            inputs,
            0.025,
            res.grid.x[ok][1:],
            res.grid.y[ok][1:],
            [OUTCOMES[int(o)] for o in res.outcome[ok][1:]],
        )


def test_q_grasp() -> None:
    q, lo, hi = q_grasp([0.05, 0.08, 0.1, 0.2, 0.26, 0.3], [0.0, 0.0, 0.1, 0.05, 0.01, 0.0])
    assert (lo, hi) == (0.1, 0.26)
    assert q == pytest.approx(math.pi * 0.16)
    assert q_grasp([0.1], [0.0]) == (0.0, 0.0, 0.0)


def test_cli_sgr_json(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    status = main(["sgr", "--grid-step", "0.02", "--json", "--out", str(tmp_path / "o")])
    assert status == 0
    doc = json.loads(capsys.readouterr().out)
    for key in ("sgr", "counts", "mean_grasp_time", "grid_step", "n_starts", "wall_time"):
        assert key in doc
    assert doc["grid_step"] == 0.02
    assert (tmp_path / "o" / "sgr_map.png").stat().st_size > 10_000
    lines = (tmp_path / "o" / "sgr_starts.csv").read_text().splitlines()
    assert len(lines) == doc["n_starts"] + 1


def test_cli_sgr_bad_step(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    status = main(["sgr", "--grid-step", "0.5", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert status == 2 and "grid" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()
