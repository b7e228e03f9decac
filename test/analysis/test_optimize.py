"""The SGR optimiser: sign test, search on synthetic objectives, agreement with a
brute-force sweep on the grid engine, guidelines computed from data, the CLI."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import pytest

from gripper_sim.analysis import optimize as op
from gripper_sim.analysis import sweep as sw
from gripper_sim.analysis.sgr import compute_sgr
from gripper_sim.analysis.sweep import LocalEvaluator, SweepSpec, parse_axis, run_sweep
from gripper_sim.cli import main
from gripper_sim.errors import InputError
from gripper_sim.model.params import GraspInputs

STEP = 0.04


def fake(objective: Any) -> LocalEvaluator:
    """An evaluator whose 'SGR' is objective(inputs), quantised like a grid count."""

    def compute(inputs: GraspInputs, step: float) -> dict[str, Any]:
        s = round(float(objective(inputs)), 3)
        return {
            "sgr": s,
            "counts": {"enveloping": round(s * 1000)},
            "n_starts": 1000,
            "mean_grasp_time": 2.0 + inputs.E_1,
            "grid_step": step,
        }

    return LocalEvaluator(compute)


def test_sign_test() -> None:
    assert op.sign_test(0, 0) == 1.0
    assert op.sign_test(5, 0) == pytest.approx(0.0625)
    assert op.sign_test(0, 10) == pytest.approx(2 / 1024)
    assert op.sign_test(3, 3) == 1.0


def test_step_counts_between_neighbours() -> None:
    """The counts behind the sign test (the optimiser's guidelines and the study's trends
    both use them): along one axis, each line of the other coordinates on its own, a pair
    with a NaN left out, `keep` choosing pairs by their positions."""
    nan = math.nan
    assert op.step_counts([(1.0, 2.0), (2.0, 2.0), (3.0, 1.0), (nan, 1.0), (1.0, nan)]) == (1, 1, 1)
    # (a, b) -> metric; neighbours along a at fixed b, given out of order
    grid = {(3, 0): 1.0, (0, 0): 1.0, (2, 0): 2.0, (1, 0): 2.0}
    grid |= {(0, 1): nan, (2, 1): 5.0, (1, 1): 0.0, (3, 1): 5.0}
    items = list(grid.items())

    def steps(**kw: Any) -> tuple[int, int, int]:
        return op.neighbour_steps(items, lambda i: i[0][0], lambda i: i[0][1], lambda i: i[1], **kw)

    assert steps() == (2, 1, 2)  # b = 0: up, equal, down; b = 1: NaN, up, equal
    assert steps(keep=lambda a, b: b <= 1.5) == (1, 0, 0)
    assert steps(keep=lambda a, b: a >= 1.5) == (0, 1, 1)


def test_parse_bound() -> None:
    assert op.parse_bound("L_r=0.5:1.0") == op.Bound("L_r", 0.5, 1.0)
    assert op.parse_bound("R=30:60", "paper") == op.Bound("R", 0.03, 0.06)
    for text, words in [
        ("L_r=0.5", "LO:HI"),
        ("L_r=0.9:0.5", "LO < HI"),
        ("L_r=0.5:1.5", "L_r <= 1"),
        ("Lr=0.5:1", "did you mean"),
        ("first_contact=0:1", "numeric"),
    ]:
        with pytest.raises(InputError, match=words):
            op.parse_bound(text)


def test_finds_a_peak_and_states_the_link_ratio() -> None:
    res = op.optimize(
        GraspInputs(),
        [op.Bound("L_r", 0.5, 1.0)],
        op.OptimizeSettings(grid_step=STEP),
        evaluator=fake(lambda i: 0.2 - (i.L_r - 0.73) ** 2),
    )
    assert res.best.value("L_r") == pytest.approx(0.73, abs=0.01 * 0.5)
    texts = [g.text for g in res.guidelines]
    assert any("about 2.7:1" in t for t in texts), texts
    trend = next(g for g in res.guidelines if g.kind == "trend")
    assert "rises as L_r grows up to the optimum" in trend.text
    assert "falls beyond it" in trend.text
    assert len(res.evaluations) == res.computed + res.reused


def test_trend_statements_follow_the_data() -> None:
    falling = op.optimize(
        GraspInputs(),
        [op.Bound("E_over_S", 0.0, 0.06)],
        op.OptimizeSettings(grid_step=STEP),
        evaluator=fake(lambda i: 0.3 - 10.0 * i.E_1),
    )
    g = next(g for g in falling.guidelines if g.kind == "trend")
    assert g.text.startswith("SGR falls as E_over_S grows") and g.data["p"] < 0.05
    assert g.data["down"] == 20 and g.data["up"] == 0
    assert falling.best.value("E_over_S") == 0.0
    assert any("lower end" in x.text for x in falling.guidelines)
    timed = next(g for g in falling.guidelines if g.kind == "time")
    assert "rises as E_over_S grows" in timed.text
    flat = op.optimize(
        GraspInputs(),
        [op.Bound("mu_S", 0.2, 0.8)],
        op.OptimizeSettings(grid_step=STEP),
        evaluator=fake(lambda i: 0.1),
    )
    g = next(g for g in flat.guidelines if g.kind == "trend")
    assert g.text.startswith("No significant trend")
    assert not any(
        x.kind == "trend" and ("rises" in x.text or "falls" in x.text) for x in flat.guidelines
    )


@pytest.mark.parametrize(
    ("bounds", "settings", "expected"),
    [
        # 1 input, 5 points: spacing 1/4 halved twice to 1/16 <= 0.1; 2 neighbours each
        ([op.Bound("L_r", 0.5, 1.0)], {"explore": 5, "seeds": 1, "xtol": 0.1}, 1 + 2 * 1 * 2),
        # 2 inputs, 9 points: 1/8 halved three times to 1/64 <= 0.02; 8 neighbours each
        (
            [op.Bound("L_r", 0.5, 1.0), op.Bound("E_over_S", 0.0, 0.06)],
            {"xtol": 0.02},
            2 + 3 * 2 * 8,
        ),
        # 3 inputs, 5 points: 1/4 halved three times to 1/32 <= 0.05; 6 compass neighbours
        (
            [
                op.Bound("L_r", 0.5, 1.0),
                op.Bound("E_over_S", 0.0, 0.06),
                op.Bound("mu_S", 0.3, 0.6),
            ],
            {"xtol": 0.05},
            2 + 3 * 2 * 6,
        ),
    ],
)
def test_the_refinement_stays_within_its_announced_bound(
    bounds: list[op.Bound], settings: dict[str, Any], expected: int
) -> None:
    """on_start announces the lattice and a bound on the refinement evaluations (what the
    time estimate is made of), on_evaluation sees each computed one; the search keeps
    within the bound, and with one seed inside the box meets it."""
    st = op.OptimizeSettings(grid_step=STEP, coarse_step=2 * STEP, **settings)
    assert op.refinement_bound(bounds, st) == expected
    starts: list[op.OptimizeStart] = []
    seen: list[op.Evaluation] = []
    res = op.optimize(
        GraspInputs(),
        bounds,
        st,
        evaluator=fake(lambda i: 0.2 - (i.L_r - 0.74) ** 2),
        on_start=starts.append,
        on_evaluation=seen.append,
    )
    (start,) = starts
    n = st.explore_count(len(bounds))
    assert start.explore == start.explore_todo == n ** len(bounds)
    assert start.refine_at_most == expected and start.refine_cost == pytest.approx(4.0)
    assert seen == [e for e in res.evaluations if not e.reused] and len(seen) == res.computed
    refined = sum(1 for e in res.evaluations if e.stage == "refine")
    assert 0 < refined <= expected
    if len(bounds) == 1:
        assert refined == expected


def test_two_inputs(tmp_path: Path) -> None:
    res = op.optimize(
        GraspInputs(),
        [op.Bound("L_r", 0.5, 1.0), op.Bound("E_over_S", 0.0, 0.06)],
        op.OptimizeSettings(grid_step=STEP, xtol=0.05),
        evaluator=fake(lambda i: 0.2 - (i.L_r - 0.8) ** 2 - i.E_1),
    )
    assert res.best.value("L_r") == pytest.approx(0.8, abs=0.05 * 0.5)
    assert res.best.value("E_over_S") == 0.0
    assert len([e for e in res.evaluations if e.stage == "explore"]) == 81
    files = op.write_outputs(res, tmp_path)
    assert Path(files["plot"]).is_file() and Path(files["csv"]).is_file()


def test_agrees_with_brute_force_sweep(tmp_path: Path) -> None:
    """At the same grid step, the optimum is at least the best point of a brute-force
    sweep over the exploration lattice, and is what compute_sgr gives there."""
    base = GraspInputs()
    brute = run_sweep(SweepSpec(base, (parse_axis("L_r=0.5:1.0:0.025"),), STEP), tmp_path / "sweep")
    res = op.optimize(base, [op.Bound("L_r", 0.5, 1.0)], op.OptimizeSettings(grid_step=STEP))
    explore = {e.value("L_r"): e.sgr for e in res.evaluations if e.stage == "explore"}
    assert explore == {r.point.value("L_r"): r.sgr for r in brute.results}
    assert all(e.fine for e in res.evaluations)  # coarse step = requested step here
    assert res.best.sgr >= brute.best.sgr
    at = sw.apply_values(base, res.best.values)
    assert compute_sgr(at, STEP).sgr == res.best.sgr
    # the optimiser's evaluations are sweep points: run in the sweep's directory, it
    # reuses all 21 of them
    again = op.optimize(
        base,
        [op.Bound("L_r", 0.5, 1.0)],
        op.OptimizeSettings(grid_step=STEP),
        store_dir=tmp_path / "sweep",
    )
    assert again.reused >= 21
    assert dataclasses.replace(again.best, reused=False) == res.best


def test_cli_optimize(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "o"
    argv = [
        "optimize",
        "--vary",
        "L_r=0.6:0.9",
        "--grid-step",
        "0.04",
        "--explore",
        "7",
        "--xtol",
        "0.05",
        "--out",
        str(out),
    ]
    assert main([*argv, "--json"]) == 0
    done = capsys.readouterr()
    doc = json.loads(done.out)
    # before the work: the counts; after the first evaluation: the estimate. 7 points, then
    # 2 seeds, each with 2 neighbours at 2 levels (1/6 of the range halved to 1/24 <= 0.05)
    count, estimate = done.err.splitlines()[:2]
    assert count.startswith("optimize: exploring 7 points (7 to compute), then refining: up to 10 ")
    assert estimate.startswith("optimize: the first evaluation took "), done.err
    assert " s for the other 6 exploration points, then up to " in estimate, estimate
    assert estimate.endswith(" s for up to 10 refinement evaluations"), estimate
    assert sum(e["stage"] == "refine" for e in doc["evaluations"]) <= 10
    assert doc["n_evaluations"] == len(doc["evaluations"]) == doc["computed"]
    assert doc["optimum"]["sgr"] == max(e["sgr"] for e in doc["evaluations"] if e["fine"])
    assert doc["guidelines"][0]["kind"] == "optimum"
    for name in ("evaluations.csv", "evaluations.png", "summary.json", "points.jsonl"):
        assert (out / name).is_file()
    assert main(argv) == 0
    text = capsys.readouterr()
    assert "optimum: L_r = " in text.out and "design guidelines" in text.out
    assert f"{doc['n_evaluations']} reused" in text.out
    assert "those that match are reused" in text.err and "(0 to compute)" in text.err
    assert "the first evaluation took" not in text.err  # nothing computed: no estimate


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--vary", "L_r=0.5:1.5"], "L_r = 1.5"),
        (["--vary", "mu_S=-1:0.5"], "mu_S = -1.0"),
        (["--vary", "L_r=0.5:1.0", "--grid-step", "0.25"], "S/2 = 0.2 m"),
        (["--vary", "L_r=0.5:1.0", "--xtol", "2"], "--xtol"),
        ([], "--vary"),
    ],
)
def test_cli_optimize_refuses_bad_input(
    argv: list[str],
    words: str,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    def no_work(*_: object) -> None:
        raise AssertionError("computed despite bad input")

    monkeypatch.setattr(sw.evaluators, "compute_point", no_work)
    rc = main(["optimize", *argv, "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and words in err
    assert not (tmp_path / "o").exists()


def test_nan_time_is_handled() -> None:
    res = op.optimize(
        GraspInputs(),
        [op.Bound("L_r", 0.5, 1.0)],
        op.OptimizeSettings(grid_step=STEP, explore=5, xtol=0.1),
        evaluator=LocalEvaluator(
            lambda i, s: {"sgr": 0.0, "counts": {}, "n_starts": 10, "mean_grasp_time": None}
        ),
    )
    assert math.isnan(res.best.mean_grasp_time)
    assert "no successful grasp" in res.guidelines[0].text
