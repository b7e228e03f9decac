"""The options study section: every combination measured and rendered from its own grids."""

from __future__ import annotations

from gripper_sim.analysis import options_study as os_
from gripper_sim.analysis.sgr import compute_sgr
from gripper_sim.model.params import GraspInputs

TINY = os_.OptionsSettings(
    fine_over_S=0.1, coarse_over_S=0.125, L_r=(0.75, 0.85), R_over_S=(0.05, 0.1)
)


def test_section_reports_every_combination_from_its_grids() -> None:
    results = os_.run_options(TINY)
    assert [r.label for r in results] == [c[0] for c in os_.COMBINATIONS]
    ref = GraspInputs()
    assert results[0].sgr_ref == compute_sgr(ref, 0.1 * ref.S).sgr
    square_on = GraspInputs(
        end_shape_lower="square", end_shape_upper="square", finger_interference="on"
    )
    assert results[3].sgr_ref == compute_sgr(square_on, 0.1 * ref.S).sgr
    lines = os_.render_options(TINY, results)
    assert lines[0].startswith("## Physics options")
    table = [line for line in lines if line.startswith("| ")]
    assert len(table) == 2 + len(os_.COMBINATIONS)  # header, paper, one row each
    for r in results:
        assert any(line.startswith(f"| {r.label} | {r.sgr_ref:.4f} |") for line in table)
    assert any(line.startswith("Closest to the paper's headline numbers") for line in lines)
