"""Bags the user names that are not (complete) bags: exit status 2 and one line.

A missing path, a directory without a bag, an empty, foreign or truncated .mcap, a bag
whose recorder was killed (no metadata.yaml): each is bad input for `animate --bag`,
`bag-recover` and `sgr-from-bags`, and a truncated one points to `gripper-sim
bag-recover`. One process per class for `animate` and `bag-recover` (exit status, no
traceback); the variants run in-process.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from bad_input_checks import one_line, run_cli

from gripper_sim.cli import main

N = 3000  # JointStates of 50 joints: a few MiB, several 1 MiB chunks


def _write_bag(path: Path) -> None:
    """An MCAP bag of N /joint_states messages (several chunks: a cut keeps some)."""
    import numpy as np
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    js, hdr = ts.types["sensor_msgs/msg/JointState"], ts.types["std_msgs/msg/Header"]
    stamp = ts.types["builtin_interfaces/msg/Time"]
    names = [f"joint_{i}" for i in range(50)]
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/other_states", "sensor_msgs/msg/JointState", typestore=ts)
        for i in range(N):
            msg = js(
                header=hdr(stamp=stamp(sec=0, nanosec=i), frame_id="palm"),
                name=names,
                position=np.zeros(50),
                velocity=np.zeros(50),
                effort=np.zeros(50),
            )
            w.write(conn, 1000 + i, bytes(ts.serialize_cdr(msg, js.__msgtype__)))


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A scratch directory with every kind of bad bag next to one good bag."""
    root = tmp_path_factory.mktemp("bad_bags")
    _write_bag(root / "good")
    mcap = (root / "good" / "good.mcap").read_bytes()
    (root / "no_bag").mkdir()
    (root / "no_bag" / "notes.txt").write_text("no bag here\n")
    (root / "empty.mcap").write_bytes(b"")
    (root / "notes.mcap").write_text("hello\n")
    (root / "truncated.mcap").write_bytes(mcap[: len(mcap) * 2 // 3])
    (root / "killed").mkdir()  # what SIGKILL leaves: a cut .mcap, no metadata.yaml
    (root / "killed" / "killed.mcap").write_bytes(mcap[: len(mcap) * 2 // 3])
    (root / "copied").mkdir()  # metadata.yaml present, its .mcap cut short
    (root / "copied" / "metadata.yaml").write_text(
        (root / "good" / "metadata.yaml").read_text().replace("good.mcap", "copied.mcap")
    )
    (root / "copied" / "copied.mcap").write_bytes(mcap[: len(mcap) // 2])
    return root


#: (argv, needles): each one process
PROCESS_CASES: list[tuple[list[str], tuple[str, ...]]] = [
    (["animate", "--bag", "missing"], ("--bag", "missing", "no such bag")),
    (["animate", "--bag", "no_bag"], ("--bag", "no .mcap file")),
    (["animate", "--bag", "empty.mcap"], ("--bag", "is empty")),
    (["animate", "--bag", "truncated.mcap"], ("is truncated", "gripper-sim bag-recover")),
    (["animate", "--bag", "killed"], ("metadata.yaml is missing", "gripper-sim bag-recover")),
    (["bag-recover", "missing"], ("SRC", "no such bag")),
    (["bag-recover", "no_bag"], ("SRC", "no .mcap file")),
    (["bag-recover", "killed", "-o", "good"], ("--output", "destination exists")),
]


@pytest.mark.parametrize(("args", "needles"), PROCESS_CASES, ids=lambda v: str(v)[:40])
def test_bad_bag_is_exit_2_and_one_line(
    bags: Path, args: list[str], needles: tuple[str, ...]
) -> None:
    one_line(
        run_cli([*args, "--out", "out.gif"] if args[0] == "animate" else args, bags), 2, *needles
    )
    assert not (bags / "out.gif").exists()


@pytest.mark.parametrize(
    ("args", "needles"),
    [
        (["animate", "--bag", "notes.mcap"], ("--bag", "not an MCAP file")),
        (["animate", "--bag", "copied"], ("--bag", "is truncated", "bag-recover copied")),
        (["bag-recover", "empty.mcap"], ("SRC", "is empty")),
        (["bag-recover", "notes.mcap"], ("SRC", "not an MCAP file")),
        (["bag-recover", "killed", "-o", "/proc/foo/bag"], ("--output", "cannot be written")),
        (["sgr-from-bags", "missing", "--out", "o"], ("BAG", "missing")),
        (["sgr-from-bags", "no_bag", "--out", "o"], ("BAG", "no_bag")),
        (["sgr-from-bags", "empty.mcap", "--out", "o"], ("BAG", "empty.mcap")),
    ],
)
def test_bad_bag_variants(
    bags: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    args: list[str],
    needles: tuple[str, ...],
) -> None:
    monkeypatch.chdir(bags)
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    for needle in needles:
        assert needle in err, (needle, err)


def test_the_truncated_bag_recovers_as_the_line_says(
    bags: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(bags)
    assert main(["bag-recover", "truncated.mcap", "-o", "recovered"]) == 0
    assert "recovered" in capsys.readouterr().out
    # a bag, but no trial's: nothing to animate, bad input too
    assert main(["animate", "--bag", "recovered", "--out", "r.gif"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--bag" in err and "/joint_states" in err, err
