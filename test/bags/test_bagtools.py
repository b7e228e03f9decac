"""gripper_sim.bags.tools and `gripper-sim bag-recover`, on bags written here with rosbags.

No ROS processes: a killed recorder is simulated by cutting a closed bag's .mcap inside a
chunk and removing metadata.yaml (what SIGKILL leaves: no footer, no summary, no index).
"""

from __future__ import annotations

import errno
import json
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from gripper_sim import cli
from gripper_sim.bags.tools import RecoveryReport, bag_topic_counts, read_bag_messages, recover_bag
from gripper_sim.cli.bag_recover import default_output
from gripper_sim.errors import BagError, BagInputError, InputError

REPO = Path(__file__).resolve().parents[2]
N = 3000
TRIAL_AT = 2500  # /trial_id first appears late: its channel record is in a later chunk


def _write_bag(path: Path, n: int = N, joints: int = 50) -> None:
    """n JointState (position[0] = index, log time 1000 + index), one /trial_id at TRIAL_AT."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    js, hdr = ts.types["sensor_msgs/msg/JointState"], ts.types["std_msgs/msg/Header"]
    stamp, uint32 = ts.types["builtin_interfaces/msg/Time"], ts.types["std_msgs/msg/UInt32"]
    names = [f"joint_{i}" for i in range(joints)]
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        cjs = w.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=ts)
        ctr = None
        for i in range(n):
            if i == TRIAL_AT:
                ctr = w.add_connection("/trial_id", "std_msgs/msg/UInt32", typestore=ts)
                w.write(ctr, 1000 + i, bytes(ts.serialize_cdr(uint32(data=3), uint32.__msgtype__)))
            pos = np.zeros(joints)
            pos[0] = i
            msg = js(
                header=hdr(stamp=stamp(sec=0, nanosec=i), frame_id="palm"),
                name=names,
                position=pos,
                velocity=np.zeros(joints),
                effort=np.zeros(joints),
            )
            w.write(cjs, 1000 + i, bytes(ts.serialize_cdr(msg, js.__msgtype__)))


@pytest.fixture(scope="module")
def good_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    bag = tmp_path_factory.mktemp("bags") / "good"
    _write_bag(bag)
    return bag


def _chunks(mcap_file: Path) -> list[Any]:
    from mcap.reader import make_reader

    with mcap_file.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    return sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)


def _killed_copy(good: Path, dst: Path, complete_chunks: int) -> int:
    """A copy of `good` cut inside chunk `complete_chunks` + 1; returns messages it keeps."""
    src = good / f"{good.name}.mcap"
    chunks = _chunks(src)
    assert len(chunks) > complete_chunks, len(chunks)
    nxt = chunks[complete_chunks]
    cut = nxt.chunk_start_offset + nxt.chunk_length // 2
    dst.mkdir(parents=True)
    (dst / f"{dst.name}.mcap").write_bytes(src.read_bytes()[:cut])
    if complete_chunks == 0:
        return 0
    last_time = chunks[complete_chunks - 1].message_end_time
    return sum(1 for i in range(N) if 1000 + i <= last_time) + (
        1 if last_time >= 1000 + TRIAL_AT else 0
    )


def _mcap_decoded_counts(bag: Path) -> dict[str, int]:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    counts: dict[str, int] = {}
    (mcap_file,) = bag.glob("*.mcap")
    with mcap_file.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        for _, channel, _, decoded in reader.iter_decoded_messages(log_time_order=False):
            assert decoded is not None
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return counts


# ---------------------------------------------------------------------------- reading
def test_read_bag_messages_and_counts(good_bag: Path) -> None:
    msgs = list(read_bag_messages(good_bag))
    assert len(msgs) == N + 1
    joints = [(t, m) for topic, _, t, m in msgs if topic == "/joint_states"]
    assert [int(m.position[0]) for _, m in joints] == list(range(N))
    assert [t for t, _ in joints] == [1000 + i for i in range(N)]
    trial = [(ty, m.data) for topic, ty, _, m in msgs if topic == "/trial_id"]
    assert trial == [("std_msgs/msg/UInt32", 3)]
    assert bag_topic_counts(good_bag) == {"/joint_states": N, "/trial_id": 1}
    assert bag_topic_counts(good_bag / "good.mcap") == {"/joint_states": N, "/trial_id": 1}


def test_read_errors_are_one_line(tmp_path: Path) -> None:
    with pytest.raises(BagError, match="no such bag"):
        bag_topic_counts(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagError, match=r"no \.mcap file"):
        list(read_bag_messages(tmp_path / "empty"))
    text = tmp_path / "notes.mcap"
    text.write_text("hello\n")
    with pytest.raises(BagError, match="not an MCAP file") as err:
        bag_topic_counts(text)
    assert "\n" not in str(err.value)


def test_killed_bag_is_not_readable_without_recovery(good_bag: Path, tmp_path: Path) -> None:
    killed = tmp_path / "killed"
    _killed_copy(good_bag, killed, 2)
    with pytest.raises(BagError, match=r"metadata\.yaml is missing"):
        bag_topic_counts(killed)


def _damaged_copy(good: Path, dst: Path, chunk: int) -> Path:
    """A copy of the closed bag `good` whose chunk `chunk` has its first record's length
    gone huge: metadata.yaml and both ends of the .mcap are intact, so only reading that
    chunk finds the damage."""
    src = good / f"{good.name}.mcap"
    data = bytearray(src.read_bytes())
    # the chunk's opcode and length, its header (28 bytes, the compression name's length,
    # the records' length), then the first record's opcode: its length follows
    at = _chunks(src)[chunk].chunk_start_offset + 1 + 8 + 28 + 4 + 8 + 1
    data[at : at + 8] = b"\xff" * 8
    shutil.copytree(good, dst)
    (dst / src.name).write_bytes(bytes(data))
    return dst


def test_a_damaged_bag_is_bad_input_naming_it(
    good_bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: Any
) -> None:
    """A record rosbags cannot parse (it raises struct.error, OverflowError, its own
    ReaderError, ...) is the package's BagInputError, one line naming the bag; from the
    command line exit status 2, not a traceback."""
    bag = _damaged_copy(good_bag, tmp_path / "damaged", 1)
    with pytest.raises(BagInputError, match="is damaged: a record cannot be read") as err:
        list(read_bag_messages(bag))
    assert str(bag) in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(BagInputError, match="is damaged"):
        bag_topic_counts(bag)
    monkeypatch.chdir(tmp_path)
    assert cli.main(["animate", "--bag", "damaged", "--out", "a.gif"]) == 2
    line = capsys.readouterr().err.strip()
    assert "\n" not in line and "--bag = 'damaged'" in line and "is damaged" in line, line
    assert not (tmp_path / "a.gif").exists()


def test_a_damaged_trial_bag_is_bad_input_for_the_sgr(good_bag: Path, tmp_path: Path) -> None:
    from gripper_sim.bags.sgr import read_bag_records

    chunks = _chunks(good_bag / "good.mcap")
    with_trial = next(k for k, c in enumerate(chunks) if c.message_end_time >= 1000 + TRIAL_AT)
    assert read_bag_records(good_bag).trial_id == 3
    bag = _damaged_copy(good_bag, tmp_path / "damaged", with_trial)
    with pytest.raises(InputError, match="is damaged: a record cannot be read") as err:
        read_bag_records(bag)
    assert str(bag) in str(err.value) and "\n" not in str(err.value)


def test_a_bag_of_no_trial_topics_is_not_a_trial_bag(tmp_path: Path) -> None:
    """No /grasp/outcome, /trial/status or /trial_id: nothing is read (rosbags would read
    every message for an empty filter) and the bag is no trial's."""
    from gripper_sim.bags.sgr import read_bag_records, read_trial_outcomes

    bag = tmp_path / "joints"
    _write_bag(bag, n=20)  # (its /trial_id would come at TRIAL_AT)
    records = read_bag_records(bag)
    assert records.trial_id is None and records.outcomes == records.statuses == ()
    with pytest.raises(InputError, match="not a trial bag"):
        read_trial_outcomes([bag])


def test_a_trial_topic_of_another_type_is_named(tmp_path: Path) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    from gripper_sim.bags.sgr import read_bag_records

    ts = get_typestore(Stores.ROS2_JAZZY)
    text = ts.types["std_msgs/msg/String"]
    bag = tmp_path / "strings"
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/trial_id", "std_msgs/msg/String", typestore=ts)
        w.write(conn, 1, bytes(ts.serialize_cdr(text(data="three"), "std_msgs/msg/String")))
    with pytest.raises(InputError, match="its /trial_id is a std_msgs/msg/String, not a std_"):
        read_bag_records(bag)


# ---------------------------------------------------------------------------- recovery
def test_recover_stops_at_a_damaged_chunk(good_bag: Path, tmp_path: Path) -> None:
    bag = _damaged_copy(good_bag, tmp_path / "damaged", 1)
    report = recover_bag(bag, tmp_path / "recovered")
    first = _chunks(good_bag / "good.mcap")[0]
    kept = sum(1 for i in range(N) if 1000 + i <= first.message_end_time)
    assert report.truncated and report.stop_reason, report
    assert report.counts == {"/joint_states": kept}
    assert bag_topic_counts(tmp_path / "recovered") == report.counts


def test_a_write_failure_while_recovering_is_not_taken_for_the_cut(
    good_bag: Path, tmp_path: Path, monkeypatch: Any
) -> None:
    """A full disk while the new bag is written fails the recovery (BagError, the half
    written bag removed); it is not reported as the end of the source."""
    from rosbags.rosbag2 import Writer

    killed = tmp_path / "killed"
    _killed_copy(good_bag, killed, 2)
    original = Writer.write
    calls: list[int] = []

    def write(self: Any, *args: Any) -> None:
        calls.append(1)
        if len(calls) > 10:
            raise OSError(errno.ENOSPC, "No space left on device")
        original(self, *args)

    monkeypatch.setattr(Writer, "write", write)
    with pytest.raises(BagError, match=r"cannot recover .* No space left on device"):
        recover_bag(killed, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_recover_complete_bag_keeps_everything(good_bag: Path, tmp_path: Path) -> None:
    report = recover_bag(good_bag, tmp_path / "copy")
    assert isinstance(report, RecoveryReport)
    assert report.counts == {"/joint_states": N, "/trial_id": 1}
    assert report.total == N + 1
    assert not report.truncated and report.stop_reason is None
    assert bag_topic_counts(tmp_path / "copy") == report.counts


@pytest.mark.parametrize("complete", [1, 3])
def test_recover_killed_bag_keeps_every_complete_chunk(
    good_bag: Path, tmp_path: Path, complete: int
) -> None:
    killed = tmp_path / "killed"
    expected = _killed_copy(good_bag, killed, complete)
    assert 0 < expected < N
    out = tmp_path / "recovered"
    report = recover_bag(killed, out)
    assert report.truncated and report.stop_reason
    assert report.total == expected
    assert report.output == out and report.source == killed / "killed.mcap"
    topics = {c.topic: c for c in report.channels}
    assert topics["/joint_states"].msgtype == "sensor_msgs/msg/JointState"
    assert {c.schema_encoding for c in report.channels} == {"ros2msg"}
    assert {c.message_encoding for c in report.channels} == {"cdr"}

    assert (out / "metadata.yaml").is_file()
    msgs = [(topic, t, m) for topic, _, t, m in read_bag_messages(out)]
    joints = [m for topic, _, m in msgs if topic == "/joint_states"]
    assert [int(m.position[0]) for m in joints] == list(range(len(joints)))  # a prefix
    assert [t for topic, t, _ in msgs if topic == "/joint_states"] == [
        1000 + i for i in range(len(joints))
    ]
    assert bag_topic_counts(out) == report.counts
    assert _mcap_decoded_counts(out) == report.counts
    assert json.loads(json.dumps(report.as_dict()))["total"] == expected


def test_recover_channel_first_seen_in_a_later_chunk(good_bag: Path, tmp_path: Path) -> None:
    chunks = _chunks(good_bag / "good.mcap")
    later = next(k for k, c in enumerate(chunks) if c.message_end_time >= 1000 + TRIAL_AT) + 1
    if later >= len(chunks):
        pytest.skip("the /trial_id message is in the last chunk")
    killed = tmp_path / "killed"
    _killed_copy(good_bag, killed, later)
    report = recover_bag(killed / "killed.mcap", tmp_path / "recovered")
    assert report.counts["/trial_id"] == 1
    trial = [m.data for t, _, _, m in read_bag_messages(tmp_path / "recovered") if t == "/trial_id"]
    assert trial == [3]


def test_recover_errors(good_bag: Path, tmp_path: Path) -> None:
    with pytest.raises(BagError, match="no such bag"):
        recover_bag(tmp_path / "missing", tmp_path / "out")
    text = tmp_path / "x.mcap"
    text.write_bytes(b"not mcap at all")
    with pytest.raises(BagError, match="not an MCAP file"):
        recover_bag(text, tmp_path / "out")
    (tmp_path / "exists").mkdir()
    with pytest.raises(BagError, match="destination exists"):
        recover_bag(good_bag, tmp_path / "exists")
    killed = tmp_path / "killed"
    _killed_copy(good_bag, killed, 0)  # cut inside the first chunk: nothing complete
    with pytest.raises(BagError, match="nothing recoverable"):
        recover_bag(killed, tmp_path / "out")
    assert not (tmp_path / "out").exists()


# ---------------------------------------------------------------------------- CLI
def test_bag_recover_is_a_subcommand() -> None:
    assert "bag_recover" in cli.SUBCOMMANDS


def test_cli_bag_recover(
    good_bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: Any
) -> None:
    monkeypatch.setattr(cli, "SUBCOMMANDS", ("bag_recover",))  # independent of the others
    killed = tmp_path / "killed"
    expected = _killed_copy(good_bag, killed, 2)
    assert cli.main(["bag-recover", str(killed)]) == 0
    line = capsys.readouterr().out.strip()
    assert "\n" not in line
    dst = tmp_path / "killed_recovered"
    assert line.startswith(f"recovered {expected} messages (/joint_states: ")
    assert line.endswith(f"-> {dst}")
    assert bag_topic_counts(dst)["/joint_states"] > 0

    assert (
        cli.main(["bag-recover", str(killed / "killed.mcap"), "-o", str(tmp_path / "j"), "--json"])
        == 0
    )
    doc = json.loads(capsys.readouterr().out)
    assert doc["total"] == expected and doc["output"] == str(tmp_path / "j")

    # the destination exists now: bad input, one line on stderr, exit status 2
    assert cli.main(["bag-recover", str(killed)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "destination exists" in err and str(dst) in err


def test_default_output() -> None:
    assert default_output("bags/run") == Path("bags/run_recovered")
    assert default_output("bags/run/run.mcap") == Path("bags/run/run_recovered")


def test_bagtools_does_not_import_rclpy() -> None:
    code = "import sys, gripper_sim.bags.tools; print('rclpy' in sys.modules)"
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == "False"


def test_recover_leaves_source_untouched(good_bag: Path, tmp_path: Path) -> None:
    killed = tmp_path / "killed"
    _killed_copy(good_bag, killed, 1)
    before = (killed / "killed.mcap").read_bytes()
    recover_bag(killed, tmp_path / "r")
    assert (killed / "killed.mcap").read_bytes() == before
    assert sorted(p.name for p in killed.iterdir()) == ["killed.mcap"]
    shutil.rmtree(tmp_path / "r")
