"""The reproduction study: parameter sets of every figure, the headline table, resume."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest

from gripper_sim.analysis import reproduce as rp
from gripper_sim.analysis.sweep import POINTS_FILE, PointResult, SweepPoint
from gripper_sim.cli import build_parser
from gripper_sim.model.params import GraspInputs

#: A tiny study: a few values on a coarse grid (about 40 starts per point).
TINY = rp.StudyConfig(
    mode="tiny",
    fine_over_S=0.1,
    coarse_over_S=0.125,
    L_r=(0.5, 0.75, 0.85),
    E_over_S=(0.0, 0.02, 0.04),
    mu_S=(0.31, 0.9),
    omega=(0.8, 1.0),
    omega_mu_S=(0.31,),
    omega_L_r=(0.75,),
    R_over_Rcrit=(0.5, 1.25, 2.0),
    R_check_over_Rcrit=(1.25,),
    P_over_S=(0.04, 0.2),
    R_over_S=(0.05, 0.1),
    P_check_L_r=(0.75,),
    new_R_over_S=(0.05, 0.1),
    compare_R_over_S=(0.1,),
)


def _points(config: rp.StudyConfig, family: str) -> list[SweepPoint]:
    fam = next(f for f in rp.study_families(config) if f.key == family)
    return [p for part in fam.parts for p in part.spec().plan()]


def _v(p: SweepPoint, name: str) -> float:
    v = p.value(name)
    assert isinstance(v, float)
    return v


def _close(a: float, b: float, rel: float = 1e-9) -> bool:
    return math.isclose(a, b, rel_tol=rel, abs_tol=1e-15)


def _offset(inputs: GraspInputs) -> float:
    assert inputs.E_1 == inputs.E_2 == inputs.P_O
    return inputs.E_1


# --------------------------------------------------------------------------- definitions
def test_every_hand_keeps_the_span_of_table_2() -> None:
    for fam in rp.study_families(rp.FULL):
        for part in fam.parts:
            for p in part.spec().plan():
                assert _close(p.inputs.S, 0.4, rel=1e-12), (fam.key, p.values)
    for case in rp.map_cases(rp.FULL):
        assert _close(case.point().inputs.S, 0.4, rel=1e-12)


def test_fig11_sweeps_L_r_from_0_05_to_1_for_both_first_contact_readings() -> None:
    pts = _points(rp.FULL, "fig11_L_r")
    for reading in ("impulse", "paper"):
        lr = sorted(p.inputs.L_r for p in pts if p.inputs.first_contact == reading)
        assert len(lr) == 20
        assert lr[0] == pytest.approx(0.05) and lr[-1] == pytest.approx(1.0)
        assert 0.75 in [round(v, 12) for v in lr]
    ref = GraspInputs()
    for p in pts:  # only L_L, L_U change
        assert _close(p.inputs.P, ref.P) and _close(p.inputs.R, ref.R)
        assert p.inputs.mu_S == ref.mu_S and p.inputs.omega_A == ref.omega_A


def test_fig12_E_sets_E1_E2_and_the_palm_offset() -> None:
    pts = _points(rp.FULL, "fig12_E")
    seen = set()
    for p in pts:
        e = _v(p, "E_over_S")
        assert _offset(p.inputs) == pytest.approx(e * 0.4, abs=1e-15)
        assert p.inputs.L_r == pytest.approx(_v(p, "L_r"))
        assert _close(p.inputs.P, 0.08)
        seen.add(e)
    assert min(seen) == 0.0 and max(seen) == pytest.approx(0.06)
    assert len(pts) == len(rp.FULL.E_over_S) * len(rp.FULL.L_r)


def test_fig13_raises_F_r_to_0_8_above_mu_S_0_8_only() -> None:
    pts = _points(rp.FULL, "fig13_mu_S")
    assert len(pts) == len(rp.FULL.mu_S) * len(rp.FULL.L_r)
    mus = set()
    for p in pts:
        mu = p.inputs.mu_S
        mus.add(mu)
        assert p.inputs.F_r == (0.8 if mu > 0.8 else 0.4), mu
    assert mus == set(rp.FULL.mu_S)
    assert 0.8 in mus and any(m > 0.8 for m in mus)  # the boundary is on the F_r = 0.4 side


def test_fig14_sets_all_joint_speeds_and_scales_the_time_cap() -> None:
    pts = _points(rp.FULL, "fig14_omega")
    assert len(pts) == len(rp.FULL.omega) * len(rp.FULL.omega_mu_S) * len(rp.FULL.omega_L_r)
    for p in pts:
        w = _v(p, "omega")
        assert p.inputs.omegas == (w, w, w, w)
        assert p.inputs.t_max == pytest.approx(10.0 * max(1.0, 1.0 / w))
        assert p.inputs.F_r == 0.4


def test_new_design_has_P_equal_2E_at_the_same_span() -> None:
    new = rp.new_design_base()
    assert _close(new.P, 2.0 * _offset(new), rel=1e-12)
    assert _close(new.S, 0.4) and new.L_r == pytest.approx(0.75)
    assert _offset(new) == pytest.approx(0.02 * 0.4)
    for p in _points(rp.FULL, "fig20_new_R"):
        assert _close(p.inputs.P, 2.0 * _offset(p.inputs), rel=1e-12)
        assert _close(p.inputs.R, _v(p, "R_over_S") * 0.4)
    for case in rp.map_cases(rp.FULL):
        inp = case.point().inputs
        if case.key.startswith("new_"):
            assert _close(inp.P, 2.0 * _offset(inp), rel=1e-12)
        elif case.key.startswith("conventional_"):
            assert _close(inp.P, 0.2 * 0.4)
    # Fig. 18's smallest palm is the new design's P = 2E as well
    assert min(rp.FULL.P_over_S) == pytest.approx(2.0 * 0.02)


def test_fig16_radii_are_relative_to_R_crit_and_fig18_to_S() -> None:
    r_crit = 0.5 * (0.08 - 2 * 0.008)
    for p in _points(rp.FULL, "fig16_R"):
        v = _v(p, "R_over_Rcrit")
        assert _close(p.inputs.R, v * r_crit)
    for p in _points(rp.FULL, "fig18_P_R"):
        assert _close(p.inputs.P, _v(p, "P_over_S") * 0.4)
        assert p.inputs.L_r == pytest.approx(0.75)


def test_nylon_case() -> None:
    case = next(c for c in rp.map_cases(rp.FULL) if c.key == "nylon")
    inp = case.point().inputs
    assert inp.mu_S == 0.56 and inp.omegas == (0.8,) * 4
    assert case.point().grid_step == pytest.approx(0.0125 * 0.4)


def test_quick_is_coarser_than_full() -> None:
    q = sum(f.n_points for f in rp.study_families(rp.QUICK))
    f = sum(f.n_points for f in rp.study_families(rp.FULL))
    assert q < f / 2
    assert rp.QUICK.fine_over_S > rp.FULL.fine_over_S
    assert rp.FULL.fine_over_S == 0.0125


# --------------------------------------------------------------------------- analysis
def test_critical_omega() -> None:
    w = [0.2, 0.4, 0.6, 0.8, 1.0]
    crit, cross, top = rp.critical_omega(w, [0.15, 0.15, 0.149, 0.14, 0.12], 0.02)
    assert top == 0.15 and crit == 0.6
    assert cross is not None and 0.6 < cross < 0.8
    assert rp.critical_omega(w, [0.1] * 5, 0.02)[:2] == (1.0, None)  # never falls
    assert rp.critical_omega(w, [0.0] * 5, 0.02) == (None, None, 0.0)
    assert rp.critical_omega(w, [0.1, 0.2, 0.2, 0.2, 0.2], 0.02)[0] is None  # low end below


def test_monotone_steps() -> None:
    assert rp.monotone_steps([1.0, 2.0, 2.0, math.nan, 0.0, -1.0]) == (1, 1, 1)
    assert rp.monotone_steps([]) == (0, 0, 0)


def test_trends_count_each_pair_of_neighbours(tiny_run: tuple[rp.StudyRun, Path]) -> None:
    """adjacent_pairs against a brute-force count: each point with the next one along the
    axis among the points with the same other values."""
    run, _ = tiny_run
    pts = run.points("fig12_E")
    for axis in ("E_over_S", "L_r"):

        def others(r: PointResult, axis: str = axis) -> tuple[object, ...]:
            return tuple((n, v) for n, v in r.point.values if n != axis)

        up = down = eq = 0
        for a in pts:
            at = float(a.point.value(axis))
            later = [b for b in pts if others(b) == others(a) and float(b.point.value(axis)) > at]
            if later:
                b = min(later, key=lambda r: float(r.point.value(axis)))
                up, down, eq = up + (b.sgr > a.sgr), down + (b.sgr < a.sgr), eq + (b.sgr == a.sgr)
        assert up + down + eq > 0
        assert rp.adjacent_pairs(pts, axis, lambda r: r.sgr) == (up, down, eq), axis
        t = rp.trend(pts, axis, lambda r: r.sgr)
        assert (t.up, t.down, t.equal) == (up, down, eq)


def test_radius_range_and_brackets() -> None:
    rr = rp.radius_range([0.05, 0.1, 0.15, 0.2, 0.25], [0.0, 0.1, 0.0, 0.05, 0.0])
    assert (rr.r_min, rr.r_max) == (0.1, 0.2)
    assert rr.q == pytest.approx(math.pi * 0.1)
    assert rr.below_min == 0.05 and rr.above_max == 0.25 and rr.gaps == (0.15,)
    none = rp.radius_range([0.1, 0.2], [0.0, 0.0])
    assert not none.any and none.q == 0.0


# --------------------------------------------------------------------------- run, document
@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[rp.StudyRun, Path]:
    out = tmp_path_factory.mktemp("reproduce")
    return rp.run_study(TINY, out, log=lambda msg: None, command="test"), out


def test_document_fills_every_row_of_the_headline_table(
    tiny_run: tuple[rp.StudyRun, Path], tmp_path: Path
) -> None:
    run, _ = tiny_run
    analysis = rp.analyse(run)
    rows = rp.headline_rows(analysis)
    assert [r.key for r in rows] == [k for k, _, _ in rp.HEADLINES]
    for r in rows:
        for cell in (r.result, r.paper, r.ours, r.inputs, r.why):
            assert cell.strip() and "None" not in cell, (r.key, cell)
    files = rp.write_figures(analysis, tmp_path / "figs")
    for name in files.values():
        assert (tmp_path / "figs" / name).stat().st_size > 1000
    doc = rp.render_document(analysis, files, "figs/")
    table = doc.split("## Headline results", 1)[1].split("\n## ", 1)[0]
    lines = [ln for ln in table.splitlines() if re.match(r"^\| \d+ \|", ln)]
    assert len(lines) == len(rp.HEADLINES)
    for ln in lines:
        cells = re.split(r"(?<!\\)\|", ln)[1:-1]
        assert len(cells) == 6, ln
        assert all(c.strip() for c in cells), ln
    for key in files:
        assert f"figs/{files[key]}" in doc
    # the paper column is paper_numbers.json's table, row by row
    paper = [re.split(r"(?<!\\)\|", ln)[2:4] for ln in lines]
    assert [(a.strip(), b.strip()) for a, b in paper] == [
        (h.result, h.paper) for h in rp.paper_numbers().headlines
    ]


def test_paper_numbers_file_cites_the_paper_and_holds_every_headline() -> None:
    numbers = rp.paper_numbers()
    assert numbers.title.startswith("Quasi-dynamic Analysis, Design Optimization")
    assert [h.key for h in numbers.headlines] == [k for k, _, _ in rp.HEADLINES]
    assert numbers.value("sgr_reference") == 0.105 and numbers.value("sgr_nylon") == 0.112
    for h in numbers.headlines:
        assert h.result.strip() and h.paper.strip(), h


def test_resume_reuses_stored_points(tiny_run: tuple[rp.StudyRun, Path]) -> None:
    first, out = tiny_run
    assert sum(first.computed.values()) > 0
    again = rp.run_study(TINY, out, log=lambda msg: None)
    assert sum(again.computed.values()) == 0
    assert sum(again.reused.values()) == sum(first.computed.values()) + sum(first.reused.values())
    assert {k: v.sgr for k, v in again.maps.items()} == {k: v.sgr for k, v in first.maps.items()}
    # an interrupted run: the last point of one store is lost and recomputed, nothing else
    store = out / "fig12_E" / "all" / POINTS_FILE
    lines = store.read_text(encoding="utf-8").splitlines(keepends=True)
    store.write_text("".join(lines[:-1]) + lines[-1][: len(lines[-1]) // 2], encoding="utf-8")
    third = rp.run_study(TINY, out, log=lambda msg: None)
    assert third.computed["fig12_E"] == 1
    assert sum(third.computed.values()) == 1
    before = {r.point.key: r.sgr for r in first.points("fig12_E")}
    assert {r.point.key: r.sgr for r in third.points("fig12_E")} == before
    assert len(json.loads((out / rp.RUNS_FILE).read_text())) == 3


def test_cli_has_the_reproduce_subcommand() -> None:
    args = build_parser().parse_args(["reproduce", "--quick", "--out", "x", "--doc", "d.md"])
    assert args.quick and args.out == "x" and args.doc == "d.md"
    assert args.scheduler is None and not args.fresh
