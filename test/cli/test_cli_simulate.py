"""`gripper-sim simulate`: outcome, written files, CSV contents and refusals of bad input.

The engine compiles once per session (numba, disk cache); each trial then takes a few ms.
The centred reference run is shared by the tests that only read its files.
"""

from __future__ import annotations

import contextlib
import csv
import io
import itertools
import json
import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pytest

from gripper_sim.cli import build_parser, main
from gripper_sim.cli import simulate as sim_cli
from gripper_sim.model.engine import simulate
from gripper_sim.model.params import GraspInputs
from gripper_sim.model.timeseries import CSV_COLUMNS

PNGS = ("trajectory", "snapshots", "time_series")


def _run(argv: Sequence[str]) -> tuple[int, str, str]:
    """main(argv) with stdout/stderr captured; argparse exits count as return codes."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(list(argv))
        except SystemExit as exc:
            rc = int(exc.code) if isinstance(exc.code, int) else 1
    return rc, out.getvalue(), err.getvalue()


def _close(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-15)


def _read_csv(path: str | Path) -> list[dict[str, str]]:
    with open(path, encoding="utf-8", newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def centred(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    out = tmp_path_factory.mktemp("centred") / "run"
    rc, stdout, stderr = _run(["simulate", "--x", "0", "--y", "0.12", "--json", "--out", str(out)])
    assert rc == 0, stderr
    assert stderr == ""
    return {"out": out, "stdout": stdout, "doc": json.loads(stdout)}


def test_centred_start_is_enveloping(centred: dict[str, Any]) -> None:
    doc = centred["doc"]
    assert centred["stdout"].count("\n") == 1  # exactly one JSON object on one line
    assert doc["outcome"] == "enveloping"
    assert doc["reason"] == "translational form closure"
    assert abs(doc["final"]["x"]) < 1e-6
    assert doc["final"]["y"] == pytest.approx(0.12, abs=1e-3)
    assert doc["contacts"] == ["A", "B", "C", "D"]
    assert doc["start"] == {"x": 0.0, "y": 0.12}


def test_centred_files_written(centred: dict[str, Any]) -> None:
    files = centred["doc"]["files"]
    assert set(files) == {"csv", "summary", *PNGS}
    for key in PNGS:
        data = Path(files[key]).read_bytes()
        assert data.startswith(b"\x89PNG\r\n\x1a\n"), key
        assert len(data) > 10_000, key
    for path in files.values():
        assert Path(path).parent == centred["out"]
        assert Path(path).stat().st_size > 0
    summary = json.loads(Path(files["summary"]).read_text(encoding="utf-8"))
    assert summary["outcome"] == "enveloping"
    assert summary["inputs"]["x_i"] == 0.0
    # nothing else left next to the output (the temporary directory is gone)
    assert sorted(p.name for p in centred["out"].parent.iterdir()) == ["run"]


def test_csv_header_and_rows(centred: dict[str, Any]) -> None:
    path = Path(centred["doc"]["files"]["csv"])
    with path.open(encoding="utf-8", newline="") as fh:
        header = next(csv.reader(fh))
    assert tuple(header) == CSV_COLUMNS
    for name in (
        "t_s",
        "alpha_A_deg",
        "alpha_D_deg",
        "q_B_rad",
        "qd_C_radps",
        "effort_D_Nm",
        "x_m",
        "y_m",
        "theta_rad",
        "vx_mps",
        "vy_mps",
        "omega_radps",
        "contact",
        "contact_bodies",
        "routine",
        "phase_1",
        "phase_2",
        "fn_A_N",
        "fn_palm_N",
        "ft_palm_N",
    ):
        assert name in header
    rows = _read_csv(path)
    trial = simulate(GraspInputs(x_i=0.0, y_i=0.12))
    assert len(rows) == len(trial.t)
    # the CSV round-trips the engine's numbers exactly
    last = rows[-1]
    assert float(last["t_s"]) == trial.t[-1]
    assert float(last["q_C_rad"]) == trial.q[-1, 2]
    assert float(last["alpha_B_deg"]) == pytest.approx(math.degrees(trial.alpha[-1, 1]), abs=0)
    assert float(last["fn_C_N"]) == trial.force_normal[-1, 2]
    assert int(last["contact"]) == trial.contact[-1]
    assert last["contact_bodies"] == "A+B+C+D"
    assert rows[0]["contact_bodies"] == "none"
    assert rows[0]["phase_1"] == "lower"
    assert last["phase_1"] in ("upper", "off")
    assert float(rows[0]["alpha_B_deg"]) == pytest.approx(180.0)


def test_outcome_line(tmp_path: Path) -> None:
    rc, stdout, stderr = _run(["simulate", "--no-plots", "--out", str(tmp_path / "o")])
    assert rc == 0, stderr
    first, second = stdout.splitlines()
    assert re.fullmatch(
        r"enveloping \(translational form closure\) at t = \d+\.\d{3} s, "
        r"final \(x, y, theta\) = \(0\.0 mm, 120\.0 mm, 0\.0 deg\), contacts A\+B\+C\+D",
        first,
    ), first
    assert second == f"wrote trial.csv, summary.json to {tmp_path / 'o'}"
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["summary.json", "trial.csv"]


def test_off_centre_start_rolls_on_link_A_towards_the_centre(tmp_path: Path) -> None:
    out = tmp_path / "off"
    rc, stdout, stderr = _run(
        ["simulate", "--x", "0.09", "--y", "0.06", "--no-plots", "--json", "--out", str(out)]
    )
    assert rc == 0, stderr
    rows = _read_csv(json.loads(stdout)["files"]["csv"])
    contact = [int(r["contact"]) for r in rows]
    first = next(k for k, c in enumerate(contact) if c != 0)
    assert contact[first] == 1  # link A only
    assert rows[first]["contact_bodies"] == "A"
    assert rows[first]["routine"].startswith("one_contact")
    # while A alone pushes it, the object rises and moves towards the centre line
    end_a = next(k for k in range(first, len(rows)) if contact[k] != 1)
    x0, y0 = float(rows[0]["x_m"]), float(rows[0]["y_m"])
    xa, ya = float(rows[end_a - 1]["x_m"]), float(rows[end_a - 1]["y_m"])
    assert (x0, y0) == (0.09, 0.06)
    assert ya > y0 + 0.02
    assert 0.0 <= xa < x0 - 0.02
    ys = [float(r["y_m"]) for r in rows[first:end_a]]
    assert all(b >= a - 1e-12 for a, b in itertools.pairwise(ys))  # y never falls
    assert abs(float(rows[-1]["x_m"])) < abs(x0)


def test_paper_units_give_the_same_inputs() -> None:
    parser = build_parser()
    si = sim_cli.build_inputs(
        parser.parse_args(["simulate", "--x", "0.05", "--y", "0.1", "--set", "L_U=0.03"])
    )
    paper = sim_cli.build_inputs(
        parser.parse_args(
            ["simulate", "--units", "paper", "--x", "50", "--y", "100", "--set", "L_U=30"]
        )
    )
    assert _close(paper.x_i, si.x_i)
    assert _close(paper.y_i, si.y_i)
    assert _close(paper.L_U, si.L_U)


def test_flags_and_normalised_options(tmp_path: Path) -> None:
    cfg = tmp_path / "hand.yaml"  # no units: key -> read in --units paper
    cfg.write_text("hand:\n  L_L: 100.0\nobject:\n  R: 35.0\n", encoding="utf-8")
    parser = build_parser()
    args = parser.parse_args(
        [
            "simulate",
            "--config",
            str(cfg),
            "--units",
            "paper",
            "--omega",
            "0.8",
            "--mu-S",
            "0.56",
            "--F-r",
            "0.8",
            "--first-contact",
            "paper",
            "--set",
            "dt=0.002",
        ]
    )
    inputs = sim_cli.build_inputs(args)
    assert _close(inputs.L_L, 0.100)
    assert _close(inputs.R, 0.035)
    assert inputs.omegas == (0.8, 0.8, 0.8, 0.8)
    assert (inputs.mu_S, inputs.F_r, inputs.first_contact, inputs.dt) == (0.56, 0.8, "paper", 0.002)
    norm = sim_cli.build_inputs(parser.parse_args(["simulate", "--L-r", "0.6", "--E-over-S", "0"]))
    assert _close(norm.S, 0.4)
    assert _close(norm.L_r, 0.6)
    assert _close(norm.P, 0.08)
    assert (norm.E_1, norm.E_2, norm.P_O) == (0.0, 0.0, 0.0)
    big = sim_cli.build_inputs(parser.parse_args(["simulate", "--S", "0.8"]))
    assert _close(big.R, 0.08)
    assert _close(big.L_L, 0.24)
    assert _close(big.E_1, 0.016)
    none_fr = sim_cli.build_inputs(parser.parse_args(["simulate", "--set", "F_r=none"]))
    assert none_fr.F_r is None


def _typo_yaml(tmp: Path) -> str:
    p = tmp / "typo.yaml"
    p.write_text("units: paper\nfriction:\n  mu_s: 0.5\n", encoding="utf-8")
    return str(p)


def _not_yaml(tmp: Path) -> str:
    p = tmp / "broken.yaml"
    p.write_text("hand: [\n", encoding="utf-8")
    return str(p)


@pytest.mark.parametrize(
    ("argv", "field"),
    [
        (["--x", "5"], "x_i"),
        (["--set", "L_L=-1"], "L_L"),
        (["--set", "bogus=1"], "bogus"),
        (["--set", "mu_l=0.3"], "mu_l"),
        (["--set", "L_L"], "--set"),
        (["--set", "R=abc"], "R"),
        (["--x", "0.03", "--y", "0.045"], "x_i"),  # the disk overlaps link A
        (["--units", "paper", "--y", "5000"], "y_i"),
        (["--x", "0.1", "--set", "x_i=0.1"], "x_i"),  # named twice
        (["--L-r", "1.5"], "L_r"),
        (["--L-r", "0.6", "--set", "L_U=0.01"], "L_U"),
        (["--omega", "-1"], "omega_A"),
        (["--first-contact", "sideways"], "--first-contact"),
        (["--x", "zero"], "--x"),
        ("typo", "mu_s"),
        ("missing", "--config"),
        ("broken", "--config"),
    ],
)
def test_bad_input_exits_2_with_one_line(tmp_path: Path, argv: list[str] | str, field: str) -> None:
    out = tmp_path / "out"
    if argv == "typo":
        argv = ["--config", _typo_yaml(tmp_path)]
    elif argv == "missing":
        argv = ["--config", str(tmp_path / "no-such.yaml")]
    elif argv == "broken":
        argv = ["--config", _not_yaml(tmp_path)]
    assert isinstance(argv, list)
    rc, stdout, stderr = _run(["simulate", *argv, "--out", str(out)])
    assert rc == 2
    assert stdout == ""
    assert stderr.endswith("\n") and stderr.count("\n") == 1, stderr
    assert field in stderr
    assert "Traceback" not in stderr
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []


def test_unknown_names_suggest_close_matches(tmp_path: Path) -> None:
    rc, _, stderr = _run(["simulate", "--set", "mu_s=0.3", "--out", str(tmp_path / "o")])
    assert rc == 2
    assert "mu_S" in stderr and "did you mean" in stderr
    rc, _, stderr = _run(["simulate", "--config", _typo_yaml(tmp_path), "--out", str(tmp_path)])
    assert rc == 2
    assert "mu_S" in stderr and "typo.yaml" in stderr


def test_existing_out_dir_keeps_other_files(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine\n", encoding="utf-8")
    (out / "trial.csv").write_text("old\n", encoding="utf-8")
    rc, _, stderr = _run(["simulate", "--no-plots", "--out", str(out)])
    assert rc == 0, stderr
    assert (out / "notes.txt").read_text(encoding="utf-8") == "mine\n"
    assert (out / "trial.csv").read_text(encoding="utf-8").startswith("t_s,")
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt", "summary.json", "trial.csv"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_failure_while_writing_leaves_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import gripper_sim.viz.plots as plots

    def broken(*_: object, **__: object) -> Path:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(plots, "plot_snapshots", broken)
    out = tmp_path / "out"
    rc, stdout, stderr = _run(["simulate", "--out", str(out)])
    assert rc == 1
    assert stdout == ""
    assert stderr.count("\n") == 1 and "No space left" in stderr
    assert "Traceback" not in stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_out_is_a_file(tmp_path: Path) -> None:
    out = tmp_path / "file"
    out.write_text("x", encoding="utf-8")
    rc, _, stderr = _run(["simulate", "--no-plots", "--out", str(out)])
    assert rc == 2
    assert "--out" in stderr and "not a directory" in stderr
    assert out.read_text(encoding="utf-8") == "x"
