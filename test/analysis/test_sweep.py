"""Sweeps: value parsing, derived quantities, cross product and keys, validation before
any work, resume after an interruption, the CLI."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest

from gripper_sim.analysis import sweep as sw
from gripper_sim.analysis.sweep import (
    LocalEvaluator,
    SweepSpec,
    apply_values,
    compute_point,
    make_point,
    parse_axis,
    run_sweep,
    write_outputs,
)
from gripper_sim.cli import main
from gripper_sim.errors import InputError
from gripper_sim.model.params import GraspInputs

STEP = 0.04  # m: 40 starts per point, fast


class Counting:
    """compute_point, counting its calls."""

    def __init__(self) -> None:
        self.calls: list[tuple[GraspInputs, float]] = []

    def __call__(self, inputs: GraspInputs, step: float) -> dict[str, Any]:
        self.calls.append((inputs, step))
        return compute_point(inputs, step)


class StopError(Exception):
    pass


# --------------------------------------------------------------------------- parsing
def test_range_includes_stop_and_is_rounded() -> None:
    ax = parse_axis("L_r=0.5:1.0:0.05")
    assert len(ax.values) == 11
    assert ax.values[0] == 0.5 and ax.values[-1] == 1.0
    assert 0.75 in ax.values and 0.7500000000000001 not in ax.values


def test_count_range_list_and_paper_units() -> None:
    assert parse_axis("E_over_S=0:0.06:4j").values == (0.0, 0.02, 0.04, 0.06)
    assert parse_axis("R=30,40", "paper").values == (0.03, 0.04)
    assert parse_axis("S=400", "paper").values == (0.4,)
    ang = parse_axis("alpha_C_i=0,10", "paper").values
    assert ang[1] == pytest.approx(math.radians(10.0))
    assert parse_axis("mu_S=0.31,0.56", "paper").values == (0.31, 0.56)  # ratios unchanged
    assert parse_axis("first_contact=impulse,paper").values == ("impulse", "paper")
    assert parse_axis("mass=none,0.5").values == (None, 0.5)


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("Lr=0.5", "did you mean L_r"),
        ("L_r", "NAME=VALUES"),
        ("L_r=0.5:x", "START:STOP:STEP"),
        ("L_r=0.5:1.0:0", "STEP"),
        ("L_r=1.0:0.5:0.1", "STOP must be >= START"),
        ("L_r=0.5,0.5", "given twice"),
        ("L_r=1.5", "0 < L_r <= 1"),
        ("E_over_S=-0.01", "0 <= E_over_S"),
        ("first_contact=0:1:0.5", "list of words"),
    ],
)
def test_bad_values_refused(text: str, words: str) -> None:
    with pytest.raises(InputError, match=words):
        parse_axis(text)


# --------------------------------------------------------------------------- derived
def test_L_r_keeps_span_and_palm() -> None:
    base = GraspInputs()
    got = apply_values(base, [("L_r", 0.5)])
    assert math.isclose(got.S, base.S) and got.P == base.P
    assert math.isclose(got.L_L, 0.08) and math.isclose(got.L_U, 0.08)
    assert got.L_r == pytest.approx(0.5)


def test_offset_palm_and_radius_quantities() -> None:
    base = GraspInputs()
    e = apply_values(base, [("E_over_S", 0.04)])
    assert e.E_1 == e.E_2 == e.P_O == pytest.approx(0.016)
    p = apply_values(base, [("P_over_S", 0.1)])
    assert math.isclose(p.S, base.S) and math.isclose(p.L_r, base.L_r)
    assert math.isclose(p.P, 0.04) and p.E_1 == base.E_1 and p.R == base.R
    r = apply_values(base, [("R_over_Rcrit", 1.5)])
    assert math.isclose(r.R, 1.5 * 0.5 * (0.08 - 0.016))
    s = apply_values(base, [("S", 0.2)])
    for f in ("P", "L_L", "L_U", "E_1", "P_O", "R"):
        assert getattr(s, f) == pytest.approx(0.5 * getattr(base, f))
    assert s.H == base.H
    # S first, then the others act on the rescaled hand
    both = apply_values(base, [("L_r", 0.6), ("S", 0.2)])
    assert math.isclose(both.S, 0.2) and math.isclose(both.L_r, 0.6)
    assert apply_values(base, [("omega", 0.8)]).omegas == (0.8, 0.8, 0.8, 0.8)


def test_start_position_is_irrelevant() -> None:
    a = make_point(GraspInputs(x_i=0.05, y_i=0.1), [("L_r", 0.7)], STEP)
    b = make_point(GraspInputs(), [("L_r", 0.7)], STEP)
    assert a.key == b.key
    # a smaller span does not fail the (ignored) start check
    make_point(GraspInputs(y_i=0.19), [("S", 0.2)], STEP)


# --------------------------------------------------------------------------- plan, keys
def test_cross_product_order_and_keys() -> None:
    spec = SweepSpec(
        GraspInputs(), (parse_axis("L_r=0.6:0.8:0.1"), parse_axis("mu_S=0.31,0.56")), STEP
    )
    pts = spec.plan()
    assert spec.n_points == len(pts) == 6
    assert [p.values for p in pts[:3]] == [
        (("L_r", 0.6), ("mu_S", 0.31)),
        (("L_r", 0.6), ("mu_S", 0.56)),
        (("L_r", 0.7), ("mu_S", 0.31)),
    ]
    assert [p.index for p in pts] == list(range(6))
    assert len({p.key for p in pts}) == 6
    again = spec.plan()
    assert [p.key for p in again] == [p.key for p in pts]
    # the key is the full input set + step: another base or step gives other keys
    other_base = SweepSpec(GraspInputs(mu_L=0.5), spec.axes, STEP).plan()
    other_step = SweepSpec(GraspInputs(), spec.axes, 0.03).plan()
    assert not {p.key for p in other_base} & {p.key for p in pts}
    assert not {p.key for p in other_step} & {p.key for p in pts}
    # the same inputs reached another way share the key
    direct = make_point(GraspInputs(mu_S=0.56), [("L_r", 0.7)], STEP)
    assert direct.key == pts[3].key


def test_default_grid_step_follows_each_span() -> None:
    pts = SweepSpec(GraspInputs(), (parse_axis("S=0.2,0.4"),)).plan()
    assert [p.grid_step for p in pts] == pytest.approx([0.0025, 0.005])


@pytest.mark.parametrize(
    ("axes", "words"),
    [
        (["L_r=0.7", "L_L=0.1"], "L_r and L_L"),
        (["R_over_S=0.1", "R_over_Rcrit=1.2"], "both set R"),
        (["omega=1", "omega_A=1"], "omega and omega_A"),
        (["E=0.01", "E_over_S=0.02"], "E and E_over_S"),
    ],
)
def test_conflicting_axes_refused(axes: list[str], words: str) -> None:
    spec = SweepSpec(GraspInputs(), tuple(parse_axis(a) for a in axes), STEP)
    with pytest.raises(InputError, match=words):
        spec.plan()


def test_point_validation_names_the_point() -> None:
    with pytest.raises(InputError, match=r"mu_S = -1.0.*at the point mu_S=-1"):
        SweepSpec(GraspInputs(), (parse_axis("mu_S=0.3,-1"),), STEP).plan()
    # the grid step is checked against every point's workspace (S/2 = 0.1 m at S = 0.2)
    with pytest.raises(InputError, match=r"grid_step.*S=0.2"):
        SweepSpec(GraspInputs(), (parse_axis("S=0.4,0.2"),), 0.15).plan()


# --------------------------------------------------------------------------- resume
def _sgr_rows(result: sw.SweepResult) -> list[tuple[Any, ...]]:
    return [
        (r.point.key, r.sgr, r.counts, r.summary["mean_grasp_time"], r.summary["trial_steps"])
        for r in result.results
    ]


def test_resume_after_interruption(tmp_path: Path) -> None:
    spec = SweepSpec(GraspInputs(), (parse_axis("L_r=0.5:1.0:0.1"),), STEP)
    first = Counting()
    seen: list[int] = []

    def stop_after_3(res: sw.PointResult) -> None:
        seen.append(res.point.index)
        if len(seen) == 3:
            raise StopError

    with pytest.raises(StopError):
        run_sweep(spec, tmp_path / "a", evaluator=LocalEvaluator(first), on_point=stop_after_3)
    assert len(first.calls) == 3
    lines = (tmp_path / "a" / sw.POINTS_FILE).read_text().splitlines()
    assert len(lines) == 3

    second = Counting()
    starts: list[sw.SweepStart] = []
    resumed = run_sweep(
        spec, tmp_path / "a", evaluator=LocalEvaluator(second), on_start=starts.append
    )
    assert len(second.calls) == 3  # only the unfinished points
    done = {p.key for p in spec.plan()[:3]}
    assert not {point_key_of(i, s) for i, s in second.calls} & done
    assert (resumed.reused, resumed.computed) == (3, 3)
    assert starts[0].reused == 3 and starts[0].previous == "same"
    assert [r.reused for r in resumed.results] == [True] * 3 + [False] * 3

    whole = run_sweep(spec, tmp_path / "b")
    assert _sgr_rows(resumed) == _sgr_rows(whole)

    third = Counting()
    again = run_sweep(spec, tmp_path / "a", evaluator=LocalEvaluator(third))
    assert third.calls == [] and again.reused == 6


def point_key_of(inputs: GraspInputs, step: float) -> str:
    return sw.point_key(inputs, step)


def test_changed_base_or_step_recomputes(tmp_path: Path) -> None:
    axes = (parse_axis("L_r=0.6,0.7"),)
    run_sweep(SweepSpec(GraspInputs(), axes, STEP), tmp_path)
    c = Counting()
    r = run_sweep(
        SweepSpec(GraspInputs(mu_S=0.5), axes, STEP), tmp_path, evaluator=LocalEvaluator(c)
    )
    assert len(c.calls) == 2 and r.reused == 0 and r.previous == "other"
    c2 = Counting()
    run_sweep(SweepSpec(GraspInputs(), axes, 0.05), tmp_path, evaluator=LocalEvaluator(c2))
    assert len(c2.calls) == 2
    c3 = Counting()  # the first sweep's points are still stored and valid
    r3 = run_sweep(SweepSpec(GraspInputs(), axes, STEP), tmp_path, evaluator=LocalEvaluator(c3))
    assert c3.calls == [] and r3.reused == 2
    c4 = Counting()
    r4 = run_sweep(
        SweepSpec(GraspInputs(), axes, STEP), tmp_path, resume=False, evaluator=LocalEvaluator(c4)
    )
    assert len(c4.calls) == 2 and r4.reused == 0


def test_changed_model_source_recomputes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = [
        "sweep",
        "--param",
        "L_r=0.6,0.7",
        "--grid-step",
        "0.04",
        "--out",
        str(tmp_path),
        "--json",
        "--no-plots",
    ]
    assert main(argv) == 0
    capsys.readouterr()
    for module in (sw.spec, sw.store, sw.evaluators, sw.runner):  # every caller's name
        monkeypatch.setattr(module, "model_hash", lambda: "0123456789abcdef")
    assert main(argv) == 0
    cap = capsys.readouterr()
    assert json.loads(cap.out)["computed"] == 2
    assert "the model source changed" in cap.err and "2 stored points" in cap.err


def test_damaged_last_line_is_skipped(tmp_path: Path) -> None:
    spec = SweepSpec(GraspInputs(), (parse_axis("L_r=0.6,0.7,0.8"),), STEP)
    run_sweep(spec, tmp_path)
    store = tmp_path / sw.POINTS_FILE
    lines = store.read_text().splitlines(keepends=True)
    store.write_text("".join(lines[:2]) + lines[2][: len(lines[2]) // 2])  # cut by a crash
    c = Counting()
    r = run_sweep(spec, tmp_path, evaluator=LocalEvaluator(c))
    assert len(c.calls) == 1 and r.damaged_lines == 1 and r.reused == 2
    found, damaged = sw.PointStore(store).load()
    assert damaged == 1 and len(found) == 3  # the new line starts on a line of its own


def test_second_writer_refused(tmp_path: Path) -> None:
    spec = SweepSpec(GraspInputs(), (parse_axis("L_r=0.7"),), STEP)
    with sw.DirectoryLock(tmp_path), pytest.raises(InputError, match="in use"):
        run_sweep(spec, tmp_path)


def test_outputs(tmp_path: Path) -> None:
    spec = SweepSpec(GraspInputs(), (parse_axis("L_r=0.6,0.8"), parse_axis("mu_S=0.3,0.6")), STEP)
    res = run_sweep(spec, tmp_path)
    files = write_outputs(res, tmp_path)
    for k in ("csv", "summary", "sweep_L_r", "sweep_mu_S", "heatmap_L_r_mu_S"):
        assert Path(files[k]).is_file(), k
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["n_points"] == 4 and summary["best"]["sgr"] == res.best.sgr
    assert len((tmp_path / "sweep.csv").read_text().splitlines()) == 5


# --------------------------------------------------------------------------- CLI
@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--param", "Lr=0.5:1.0:0.1"], "unknown parameter"),
        (["--param", "L_r=1.5"], "L_r = 1.5"),
        (["--param", "mu_S=-1"], "mu_S = -1.0"),
        (["--param", "L_r=0.7", "--grid-step", "0.25"], "S/2 = 0.2 m"),
        (["--param", "L_r=0.7", "--grid-step", "-1"], "--grid-step"),
        (["--param", "L_r=0.7", "--set", "bogus=1"], "bogus"),
        ([], "--param"),
    ],
)
def test_cli_refuses_bad_input_before_any_work(
    argv: list[str],
    words: str,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    def no_work(*_: object) -> None:
        raise AssertionError("computed despite bad input")

    monkeypatch.setattr(sw.evaluators, "compute_point", no_work)
    out = tmp_path / "out"
    rc = main(["sweep", *argv, "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    assert len(err.strip().splitlines()) == 1 and words in err
    assert not out.exists()


def test_cli_sweep_table_json_and_resume(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "s"
    argv = ["sweep", "--param", "L_r=0.6:0.8:0.1", "--grid-step", "0.04", "--out", str(out)]
    assert main(argv) == 0
    cap = capsys.readouterr()
    assert "best: L_r=" in cap.out and "3 of 3 points to compute" in cap.err
    assert len(cap.out.splitlines()) == 1 + 3 + 2  # header, points, best, files
    assert main([*argv, "--json", "--no-plots"]) == 0
    cap = capsys.readouterr()
    doc = json.loads(cap.out)
    assert doc["n_points"] == 3 and doc["reused"] == 3 and doc["computed"] == 0
    assert "resuming the sweep" in cap.err and "3 of 3 points reused" in cap.err
    assert {"csv", "summary"} <= set(doc["files"])
    for name in ("sweep.csv", "summary.json", "sweep.json", "points.jsonl", "sweep_L_r.png"):
        assert (out / name).is_file()


def test_cli_paper_units(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(
        [
            "sweep",
            "--units",
            "paper",
            "--param",
            "R=30,40",
            "--grid-step",
            "40",
            "--out",
            str(tmp_path),
            "--json",
            "--no-plots",
        ]
    )
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert [p["values"]["R"] for p in doc["points"]] == [0.03, 0.04]
    assert {p["grid_step"] for p in doc["points"]} == {0.04}


def test_list_params(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sweep", "--list-params"]) == 0
    out = capsys.readouterr().out
    for name in sw.DERIVED:
        assert name in out
