"""Animations: frame count, both formats, bad input."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from gripper_sim.cli import main
from gripper_sim.errors import InputError
from gripper_sim.model.engine import simulate
from gripper_sim.viz.animate import animate, frame_times, frames_from_trial


def test_frame_times() -> None:
    t = frame_times(2.356, 20.0, 1.0)
    assert len(t) == math.floor(2.356 * 20) + 2  # every 50 ms, and the end
    assert t[0] == 0.0 and t[-1] == pytest.approx(2.356)
    assert len(frame_times(1.0, 10.0, 1.0)) == 11  # the end is a frame time already
    with pytest.raises(InputError):
        frame_times(1.0, 0.0, 1.0)


def test_gif_has_the_expected_frames(tmp_path: Path) -> None:
    tr = simulate(x_i=0.0, y_i=0.12)
    path, n = animate(frames_from_trial(tr), tmp_path / "g.gif", fps=10.0, speed=2.0, dpi=50)
    expected = len(frame_times(tr.time, 10.0, 2.0))
    assert n == expected
    with Image.open(path) as im:
        assert im.n_frames == expected
        first = np.asarray(im.convert("RGB"))
        im.seek(im.n_frames - 1)
        last = np.asarray(im.convert("RGB"))
    assert not np.array_equal(first, last)  # the hand moved


def test_cli_mp4_and_bad_suffix(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "a.mp4"
    assert (
        main(["animate", "--x", "0", "--y", "0.12", "--fps", "5", "--dpi", "40", "--out", str(out)])
        == 0
    )
    assert out.stat().st_size > 1000
    assert out.read_bytes()[4:8] == b"ftyp"  # an MP4 container
    assert main(["animate", "--out", str(tmp_path / "a.avi")]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and len(err.strip().splitlines()) == 1
