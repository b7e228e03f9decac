"""The command line's error rule, one class of bad input per process.

Exit status 2 and one line naming the input for anything the user gave wrong (flags,
output paths), 1 for a failure of the run itself (a full disk, simulated by writing to
/dev/full, which fails with ENOSPC), 130 on Ctrl-C, never a traceback. Output paths are
refused before any work starts. Many variants of one class run in-process through
`main(argv)`; a process of its own is used for each class, for exit statuses and signals.
Input files and bags have their own modules (test/model/test_input_files.py,
test/bags/test_bad_bags.py).
"""

from __future__ import annotations

import errno
import json
import signal
import subprocess
import time
from pathlib import Path

import pytest
from bad_input_checks import CLI, cli_env, last_line, one_line, run_cli
from signals import default_sigint

from gripper_sim.cli import main

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


@pytest.fixture
def a_file(tmp_path: Path) -> Path:
    path = tmp_path / "plain.txt"
    path.write_text("not a directory\n")
    return path


# ---------------------------------------------------------------------- exit status 2
#: (arguments, needles of the one line); "{file}" is a regular file, "{tmp}" a scratch dir.
PROCESS_CASES: list[tuple[list[str], tuple[str, ...]]] = [
    # unwritable output: refused before the (16 s) grid, not after it
    (["sgr", "--grid-step", "0.04", "--no-plots", "--out", "/proc/foo"], ("--out", "/proc/foo")),
    (["simulate", "--out", "/proc/foo"], ("--out", "/proc/foo", "cannot be written")),
    (["sweep", "--param", "L_r=0.5,0.6", "--grid-step", "0.04", "--out", "{file}/sub"], ("--out",)),
    (["optimize", "--vary", "L_r=0.5:1.0", "--out", "{file}"], ("--out", "not a directory")),
    (["demo", "--out", "/proc/foo"], ("--out",)),
    (["animate", "--out", "/proc/foo/grasp.gif"], ("--out", "cannot be written")),
    (["sgr-from-bags", "--out", "/proc/foo", "{tmp}"], ("--out",)),
    # reproduce: refused before its study (minutes of sweeps), not after it
    (["reproduce", "--quick", "--out", "/proc/foo"], ("--out = '/proc/foo'", "cannot be written")),
    (["reproduce", "--quick", "--out", "{file}"], ("--out", "{file}", "not a directory")),
    # a flag out of its range names that flag
    (["optimize", "--vary", "L_r=0.5:1.0", "--coarse-step", "0"], ("--coarse-step = 0.0",)),
    (["animate", "--dpi", "0"], ("--dpi = 0",)),
    (["sgr", "--grid-step", "0.00001"], ("--grid-step", "4 million")),
    # a flag argparse refuses: one line, no usage dump
    (["sgr", "--grid-step", "abc"], ("--grid-step", "invalid float value")),
    (["simulate", "--no-such-flag"], ("unrecognized arguments",)),
]


@pytest.mark.parametrize(("args", "needles"), PROCESS_CASES, ids=lambda v: str(v)[:40])
def test_bad_input_is_exit_2_and_one_line(
    tmp_path: Path, a_file: Path, args: list[str], needles: tuple[str, ...]
) -> None:
    argv = [a.format(file=a_file, tmp=tmp_path) for a in args]
    t0 = time.monotonic()
    done = run_cli(argv, tmp_path)
    one_line(done, 2, *(n.format(file=a_file) for n in needles))
    assert done.stdout == ""
    assert not (tmp_path / "results").exists()  # nothing written
    assert time.monotonic() - t0 < 300  # (a generous bound: no grid ran first)


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["animate", "--fps", "0"], "--fps"),
        (["animate", "--fps", "nan"], "--fps"),
        (["animate", "--speed", "-1"], "--speed"),
        (["animate", "--dpi", "100000"], "--dpi"),
        (["animate", "--out", "grasp.avi"], "--out"),
        (["animate", "--fps", "10000", "--speed", "0.01"], "--fps"),
        (["optimize", "--vary", "L_r=0.5:1.0", "--grid-step", "-1"], "--grid-step"),
        (["optimize", "--vary", "L_r=0.5:1.0", "--coarse-step", "inf"], "--coarse-step"),
        (["sweep", "--param", "L_r=0.5", "--grid-step", "0"], "--grid-step"),
        (["sgr", "--grid-step", "nan"], "--grid-step"),
        (["sgr", "--grid-step", "1.0"], "--grid-step"),
        (["demo", "--grid-step", "0"], "--grid-step"),
        (["ros-sweep", "--bags", "/proc/foo"], "--bags"),
        (["reproduce", "--doc", "/proc/foo/REPRODUCTION.md"], "--doc"),
        (["reproduce", "--fig-dir", "/proc/foo"], "--fig-dir"),
        (["bag-recover", "missing.mcap"], "SRC"),
        (["sweep", "--param", "L_r=0.5", "--task-threads", "0"], "--task-threads"),
        (["optimize", "--vary", "L_r=0.5:1.0", "--task-threads", "-2"], "--task-threads"),
    ],
)
def test_flag_variants_name_the_flag(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    args: list[str],
    needle: str,
) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(args) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and needle in err, err
    assert not (tmp_path / "results").exists()


# ---------------------------------------------------------------------- exit status 1
def test_an_unchecked_os_error_is_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """The safety net of main(): an OSError a subcommand did not turn into an error of its
    own is one line and exit status 1, not a traceback (every command checks its output
    paths first, so the failure is made here: a write after the work that fails)."""
    import gripper_sim.cli.reproduce as reproduce

    def fails(_args: object) -> int:
        raise PermissionError(errno.EACCES, "Permission denied", "/proc/foo/reproduce.json")

    monkeypatch.setattr(reproduce, "run", fails)
    monkeypatch.chdir(tmp_path)
    assert main(["reproduce"]) == 1
    err = capsys.readouterr().err.strip()
    assert err == "gripper-sim reproduce: error: /proc/foo/reproduce.json: Permission denied", err


#: Patches run in the child before main(): each fills the disk at one write.
FULL_DISK = """
import sys
def full(*args, **kwargs):
    with open("/dev/full", "w") as f:  # ENOSPC, as a full disk gives
        f.write("x" * 65536)
        f.flush()
{patch}
from gripper_sim.cli import main
sys.exit(main(sys.argv[1:]))
"""


def _full_disk(patch: str, args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    code = FULL_DISK.format(patch=patch)
    return subprocess.run(
        [CLI[0], "-c", code, *args],
        cwd=cwd,
        env=cli_env(),
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )


def test_full_disk_while_writing_sgr_keeps_the_earlier_files(tmp_path: Path) -> None:
    out = tmp_path / "sgr"
    out.mkdir()
    (out / "summary.json").write_text('{"earlier": true}\n')
    patch = "import gripper_sim.analysis.sgr as m; m.SGRResult.write_csv = full"
    args = ["sgr", "--grid-step", "0.04", "--no-plots", "--out", str(out)]
    line = last_line(_full_disk(patch, args, tmp_path), 1, "No space left on device", str(out))
    assert "unchanged" in line
    assert json.loads((out / "summary.json").read_text()) == {"earlier": True}
    assert [p.name for p in tmp_path.iterdir()] == ["sgr"]  # no temporary directory left


def test_full_disk_while_writing_a_trial(tmp_path: Path) -> None:
    patch = "import gripper_sim.model.timeseries as m; m.write_trial_csv = full"
    done = _full_disk(patch, ["simulate", "--no-plots", "--out", "trial"], tmp_path)
    one_line(done, 1, "No space left on device", "trial")
    assert list(tmp_path.iterdir()) == []


def test_full_disk_in_a_sweep_keeps_the_stored_points(tmp_path: Path) -> None:
    patch = (
        "import gripper_sim.analysis.sweep as m\n"
        "original = m.PointStore.append\n"
        "calls = []\n"
        "def append(self, *a):\n"
        "    calls.append(1)\n"
        "    return original(self, *a) if len(calls) == 1 else full()\n"
        "m.PointStore.append = append"
    )
    args = ["sweep", "--param", "L_r=0.7,0.8", "--grid-step", "0.04", "--out", "sw", "--no-plots"]
    done = _full_disk(patch, args, tmp_path)
    assert done.returncode == 1, done.stderr
    assert "Traceback" not in done.stderr
    last = done.stderr.strip().splitlines()[-1]  # after the sweep's start line
    assert "No space left on device" in last and "kept" in last, done.stderr
    assert len((tmp_path / "sw" / "points.jsonl").read_text().splitlines()) == 1


# ---------------------------------------------------------------------- Ctrl-C: 130
def _interrupt_after(argv: list[str], cwd: Path, ready: str) -> tuple[int, str, float, list[float]]:
    """Start `gripper-sim argv`, send SIGINT once a stderr line holds `ready`; (exit
    status, stderr, seconds from SIGINT to the end, seconds to each stderr line)."""
    proc = subprocess.Popen(
        [*CLI, *argv],
        cwd=cwd,
        env=cli_env(),
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=default_sigint,  # as a terminal's Ctrl-C finds it, however pytest runs
    )
    assert proc.stderr is not None
    t0 = time.monotonic()
    lines: list[str] = []
    seen: list[float] = []
    try:
        while True:
            line = proc.stderr.readline()
            assert line, f"ended before {ready!r}: {''.join(lines)}"
            lines.append(line)
            seen.append(time.monotonic() - t0)
            if ready in line:
                break
        t_int = time.monotonic()
        proc.send_signal(signal.SIGINT)
        rest = proc.stderr.read()
        status = proc.wait(timeout=60)
        latency = time.monotonic() - t_int
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return status, "".join(lines) + rest, latency, seen


def test_huge_grid_states_its_size_and_stops_within_a_second_of_ctrl_c(tmp_path: Path) -> None:
    """`sgr --grid-step 0.0002`: over 1.5 M starts (about an hour on two cores). Its size
    comes first, then an estimate measured on a sample; SIGINT ends it with status 130
    within 1 s, and the finished starts are in sgr_starts.partial.csv."""
    argv = ["sgr", "--grid-step", "0.0002", "--no-plots", "--out", "big"]
    status, err, latency, seen = _interrupt_after(argv, tmp_path, "about")
    lines = err.strip().splitlines()
    assert lines[0] == "sgr: 1,570,838 starts ...", err
    assert "sgr: 1,570,838 starts, about " in lines[1], err
    assert status == 130, err
    assert latency < 1.0, (latency, err)
    assert "Traceback" not in err
    assert lines[-1] == "gripper-sim sgr: interrupted", err
    assert "finished" in lines[-2] and "sgr_starts.partial.csv" in lines[-2], err
    rows = (tmp_path / "big" / "sgr_starts.partial.csv").read_text().splitlines()
    assert rows[0].startswith("x_i_m,y_i_m,outcome") and len(rows) >= 2
    print(
        f"SIGINT to exit: {latency:.3f} s; size line at {seen[0]:.2f} s, estimate {seen[1]:.2f} s"
    )


def test_sweep_stops_on_ctrl_c_and_keeps_its_store(tmp_path: Path) -> None:
    """A sweep interrupted after its first point: status 130, the point is stored, and
    the same command reuses it."""
    argv = ["sweep", "--param", "L_r=0.6,0.7,0.8,0.9", "--out", "sw", "--no-plots"]
    status, err, latency, _ = _interrupt_after(argv, tmp_path, "the first point took")
    assert status == 130, err
    assert "Traceback" not in err
    assert "finished points are stored in sw" in err and err.strip().endswith("interrupted")
    stored = (tmp_path / "sw" / "points.jsonl").read_text().splitlines()
    assert 1 <= len(stored) < 4, err
    assert latency < 1.0, (latency, err)
