"""gripper_sim.viz.plots: the hand drawn to scale (mm), and the three trial pictures."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.image import imread
from matplotlib.patches import Circle, FancyArrowPatch, Polygon

from gripper_sim.errors import InputError
from gripper_sim.model.engine import Trial, simulate
from gripper_sim.model.params import BODY_NAMES, GraspInputs
from gripper_sim.viz import plots

REF = GraspInputs()
Q_OPEN = np.array(REF.q_initial)


def _axes() -> tuple[Figure, object]:
    fig = Figure()
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot()


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = b - a
    s = np.clip(((p - a) @ d) / (d @ d), 0.0, 1.0)
    return np.hypot(*(p - (a + s[:, None] * d)).T)


@pytest.fixture(scope="module")
def off_centre() -> Trial:
    return simulate(REF, x_i=0.09, y_i=0.06)


def test_draw_hand_open_reference_counts_and_shapes() -> None:
    _, ax = _axes()
    art = plots.draw_hand(ax, REF, Q_OPEN, 0.0, 0.12, 0.0)
    polys = [p for p in ax.patches if isinstance(p, Polygon)]
    circles = [p for p in ax.patches if isinstance(p, Circle)]
    assert len(polys) == 5  # palm + four links
    assert len(circles) == 1  # the disk
    assert sorted(p.get_gid() for p in polys) == sorted(f"body:{b}" for b in BODY_NAMES)
    # lines: workspace outline, four link centre lines, the joints, the disk's radius line
    assert len(ax.lines) == 7
    assert len(art["axes"]) == 4
    assert len(art["joints"].get_xdata()) == 4
    assert art["forces"] == [] and art["contact_points"] is None

    # capsules: every outline point lies E (links) or P_O (palm) off the segment, in mm
    E, PO = REF.E_1 * 1e3, REF.P_O * 1e3
    half_p, ll, lu = REF.P * 500, REF.L_L * 1e3, REF.L_U * 1e3
    segments = {
        "A": ((half_p, 0.0), (half_p + ll, 0.0), E),
        "C": ((half_p + ll, 0.0), (half_p + ll + lu, 0.0), E),
        "B": ((-half_p, 0.0), (-half_p - ll, 0.0), E),
        "D": ((-half_p - ll, 0.0), (-half_p - ll - lu, 0.0), E),
        "palm": ((-half_p, 0.0), (half_p, 0.0), PO),
    }
    for name, (a, b, r) in segments.items():
        xy = art[name].get_xy()
        dist = _segment_distance(xy, np.array(a), np.array(b))
        np.testing.assert_allclose(dist, r, atol=1e-9, err_msg=name)
        width = xy[:, 1].max() - xy[:, 1].min()  # the open hand lies along the x axis
        assert width == pytest.approx(2 * r, abs=1e-9), name
        length = xy[:, 0].max() - xy[:, 0].min()
        assert length == pytest.approx(abs(b[0] - a[0]) + 2 * r, abs=1e-9), name
    # the disk and its radius line (theta = 0: along +x), the workspace half disc
    disk = art["disk"]
    assert disk.center == pytest.approx((0.0, 120.0))
    assert disk.get_radius() == pytest.approx(40.0)
    xs, ys = art["disk_radius"].get_data()
    assert (xs[-1], ys[-1]) == pytest.approx((40.0, 120.0))
    wx, wy = art["workspace"].get_data()
    assert np.hypot(wx, wy).max() == pytest.approx(200.0)
    assert min(wy) == pytest.approx(0.0)
    assert ax.get_aspect() == 1.0


def test_draw_hand_rotation_contacts_and_force_arrows() -> None:
    _, ax = _axes()
    # a closed pose from the engine: the centred reference grasp at its end
    trial = simulate(REF)
    k = len(trial.t) - 1
    forces = np.column_stack([trial.force_normal[k], trial.force_tangential[k]])
    art = plots.draw_hand(
        ax,
        REF,
        trial.q[k],
        trial.x[k],
        trial.y[k],
        math.pi / 2,
        contacts=int(trial.contact[k]),
        forces=forces,
        force_scale=0.1,
    )
    xs, ys = art["disk_radius"].get_data()
    assert (xs[-1], ys[-1]) == pytest.approx((0.0, 160.0))
    assert len(art["contact_points"].get_xdata()) == 4  # A, B, C, D
    arrows = [p for p in ax.patches if isinstance(p, FancyArrowPatch)]
    assert len(arrows) == 4 == len(art["forces"])
    assert art["force_scale"] == 0.1
    for b, name in enumerate(BODY_NAMES[:4]):
        px, py, dx, dy = art["force_vectors"][name]
        # from the engine's contact point, as long as the force times the scale
        assert (px, py) == pytest.approx(tuple(trial.contact_point[k, b] * 1e3), abs=1e-6)
        assert math.hypot(dx, dy) == pytest.approx(0.1 * math.hypot(*forces[b]), rel=1e-9)
        # the normal part points into the object
        n = trial.contact_normal[k, b]
        assert dx * n[0] + dy * n[1] > 0.0
    assert any("mm per N" in t.get_text() for t in ax.texts)


def test_draw_hand_capsule_width_follows_E() -> None:
    _, ax = _axes()
    thin = REF.replace(E_1=0.002, E_2=0.012, P_O=0.004)
    art = plots.draw_hand(ax, thin, Q_OPEN, 0.0, 0.12, 0.0)
    for name, r in (("A", 2.0), ("C", 2.0), ("B", 12.0), ("D", 12.0), ("palm", 4.0)):
        xy = art[name].get_xy()
        assert xy[:, 1].max() - xy[:, 1].min() == pytest.approx(2 * r), name


def test_draw_hand_refuses_bad_shapes() -> None:
    _, ax = _axes()
    with pytest.raises(InputError, match="4 joint"):
        plots.draw_hand(ax, REF, [0.0, 0.0], 0.0, 0.12, 0.0)
    with pytest.raises(InputError, match="forces"):
        plots.draw_hand(ax, REF, Q_OPEN, 0.0, 0.12, 0.0, forces=[1.0, 2.0])


def test_snapshot_rows_are_start_events_end(off_centre: Trial) -> None:
    rows = plots.snapshot_rows(off_centre)
    n = len(off_centre.t)
    assert rows[0] == 0 and rows[-1] == n - 1
    changes = [k for k in range(1, n) if off_centre.contact[k] != off_centre.contact[k - 1]]
    assert rows[1:-1] == [k for k in changes if k < n - 1]
    few = plots.snapshot_rows(off_centre, max_panels=3)
    assert len(few) == 3 and few[0] == 0 and few[-1] == n - 1


@pytest.mark.parametrize("kind", ["trajectory", "snapshots", "time_series"])
def test_pictures_are_written(tmp_path: Path, off_centre: Trial, kind: str) -> None:
    func = getattr(plots, f"plot_{kind}")
    path = tmp_path / f"{kind}.png"
    assert func(off_centre, path) == path
    img = imread(path)
    h, w = img.shape[:2]
    assert w >= 900 and h >= 300  # ~120 dpi
    assert img.std() > 0.05  # not blank


def test_no_pyplot() -> None:
    code = (
        "import sys, gripper_sim.viz.plots, gripper_sim.cli.simulate; "
        "print('matplotlib.pyplot' in sys.modules)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120
    )
    assert out.stdout.strip() == "False"
