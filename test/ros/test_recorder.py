"""The recorder node, end to end: real processes, a private ROS domain on loopback.

Every test starts the recorder (`python -m gripper_sim.ros.recorder`) and, where it needs
traffic, test/ros_helpers/fake_sim.py in another process; conftest.py has set
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a ROS_DOMAIN_ID private to this test run, which
the children inherit. Checks are on counts, never on speed; timeouts are generous.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from ros_helpers.bag_clock import stamp_mismatches
from ros_helpers.load import StandardLoad
from signals import default_sigint

from gripper_sim import cli
from gripper_sim.bags.tools import bag_topic_counts, read_bag_messages

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[2]
HELPERS = Path(__file__).resolve().parents[1] / "ros_helpers"
FAKE_SIM = HELPERS / "fake_sim.py"
SET_PARAM = HELPERS / "set_param.py"
#: s, for anything that waits on discovery or on a process: a bound on failure, never a
#: wait (at 3 x the standard load fake_sim's 10 s at 1 kHz took over 120 s; graph.TIMEOUT)
TIMEOUT = 600.0
STATUS = "/recorder/status"  # the recorder's loss report, one at least in every bag


def _env() -> dict[str, str]:
    env = dict(os.environ)
    assert env.get("ROS_AUTOMATIC_DISCOVERY_RANGE") == "LOCALHOST"
    assert env.get("ROS_DOMAIN_ID"), "conftest.py sets a private ROS_DOMAIN_ID"
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env["PYTHONUNBUFFERED"] = "1"
    env["RCUTILS_COLORIZED_OUTPUT"] = "0"
    return env


class Procs:
    """Child processes of one test; whatever is still running at teardown is killed."""

    def __init__(self, tmp: Path) -> None:
        self.tmp = tmp
        self.procs: list[subprocess.Popen[bytes]] = []
        self.logs: dict[int, tuple[Path, Path]] = {}

    def start(self, name: str, argv: list[str]) -> subprocess.Popen[bytes]:
        out, err = self.tmp / f"{name}.out", self.tmp / f"{name}.err"
        with out.open("wb") as fo, err.open("wb") as fe:
            proc = subprocess.Popen(
                argv, cwd=REPO, env=_env(), stdout=fo, stderr=fe, preexec_fn=default_sigint
            )
        self.procs.append(proc)
        self.logs[proc.pid] = (out, err)
        return proc

    def recorder(self, *params: str, name: str = "recorder") -> subprocess.Popen[bytes]:
        argv = [sys.executable, "-m", "gripper_sim.ros.recorder", "--ros-args"]
        for p in params:
            argv += ["-p", p]
        return self.start(name, argv)

    def stderr(self, proc: subprocess.Popen[bytes]) -> str:
        return self.logs[proc.pid][1].read_text(errors="replace")

    def stdout(self, proc: subprocess.Popen[bytes]) -> str:
        return self.logs[proc.pid][0].read_text(errors="replace")

    def wait(self, proc: subprocess.Popen[bytes], timeout: float = TIMEOUT) -> int:
        try:
            return proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)
            pytest.fail(f"process {proc.args!r} did not exit in {timeout} s:\n{self.stderr(proc)}")

    def stop(self, proc: subprocess.Popen[bytes], sig: int = signal.SIGINT) -> int:
        proc.send_signal(sig)
        return self.wait(proc)

    def close(self) -> None:
        for proc in self.procs:
            if proc.poll() is None:
                proc.terminate()
                try:
                    proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait(timeout=10)


@pytest.fixture
def procs(tmp_path: Path) -> Iterator[Procs]:
    p = Procs(tmp_path)
    try:
        yield p
    finally:
        p.close()


def run_fake_sim(procs: Procs, *args: str, name: str = "fake_sim") -> dict[str, Any]:
    """Run the publisher to completion; returns its report (published counts)."""
    proc = procs.start(name, [sys.executable, str(FAKE_SIM), *args])
    rc = procs.wait(proc)
    lines = [ln for ln in procs.stdout(proc).splitlines() if ln.startswith("{")]
    assert rc == 0 and lines, f"fake_sim failed ({rc}):\n{procs.stderr(proc)}"
    report: dict[str, Any] = json.loads(lines[-1])
    return report


def error_lines(text: str) -> list[str]:
    return [ln for ln in text.splitlines() if ln.strip()]


def joint_seq(bag: Path) -> list[int]:
    """position[0] of every /joint_states message: fake_sim's sequence number."""
    return [
        int(msg.position[0])
        for topic, _, _, msg in read_bag_messages(bag)
        if topic == "/joint_states"
    ]


def check_mcap_readable(bag: Path) -> dict[str, int]:
    """Decode every message with mcap + mcap_ros2 (Foxglove's Python stack); per-topic counts."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    (mcap_file,) = sorted(bag.glob("*.mcap"))
    counts: dict[str, int] = {}
    with mcap_file.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None
        assert summary.schemas, "no schemas"
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        for _, channel, _, decoded in reader.iter_decoded_messages(log_time_order=False):
            assert decoded is not None
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return counts


def recorder_status(bag: Path) -> dict[str, str]:
    """The key-values of the last /recorder/status in `bag` (its final loss report)."""
    statuses = [m for t, _, _, m in read_bag_messages(bag) if t == STATUS]
    assert statuses, f"no {STATUS} in {bag}"
    return {kv.key: kv.value for kv in statuses[-1].values}


def tree_digest(path: Path) -> dict[str, str]:
    return {
        str(p.relative_to(path)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(path.rglob("*"))
        if p.is_file()
    }


def make_bag(path: Path) -> None:
    """A small valid bag written with rosbags (no ROS needed)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    uint32 = ts.types["std_msgs/msg/UInt32"]
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/trial_id", "std_msgs/msg/UInt32", typestore=ts)
        w.write(conn, 1, bytes(ts.serialize_cdr(uint32(data=5), "std_msgs/msg/UInt32")))


# ---------------------------------------------------------------------------- tests
def test_records_every_message_at_1khz(
    procs: Procs, tmp_path: Path, standard_load: StandardLoad
) -> None:
    """1 kHz JointState + pose + markers + /trial_id, all topics discovered, under the
    standard load: nothing lost; one clock (log time = header stamp, read with mcap)."""
    n = 3000
    out = tmp_path / "bags"
    rec = procs.recorder(f"output:={out}", "bag_name:=run")
    report = run_fake_sim(procs, "--count", str(n), "--rate", "1000", "--extra", "--trial-ids", "7")
    assert procs.stop(rec, signal.SIGINT) == 0, procs.stderr(rec)

    published = report["published"]
    assert published["/joint_states"] == n
    bag = out / "run"
    assert (bag / "metadata.yaml").is_file()
    counts = bag_topic_counts(bag)
    for topic, count in published.items():
        assert counts.get(topic) == count, (topic, counts, published)
    assert joint_seq(bag) == list(range(n))  # every message, in publish order
    trial = [m.data for t, _, _, m in read_bag_messages(bag) if t == "/trial_id"]
    assert trial == [7]
    assert check_mcap_readable(bag) == counts
    checked, wrong = stamp_mismatches(bag)
    assert checked >= 2 * n and not wrong, wrong[:5]
    assert "Traceback" not in procs.stderr(rec)


def test_real_time_loss_under_standard_load_is_reported_exactly(
    procs: Procs, tmp_path: Path, standard_load: StandardLoad
) -> None:
    """1 kHz for 10 s with the simulator's published:<topic> counts (fake_sim --status):
    whatever the bag lacks is what its final /recorder/status and metadata say it lost."""
    n = 10_000
    out = tmp_path / "bags"
    rec = procs.recorder(f"output:={out}", "bag_name:=run")
    report = run_fake_sim(procs, "--count", str(n), "--rate", "1000", "--extra", "--status")
    assert procs.stop(rec, signal.SIGINT) == 0, procs.stderr(rec)

    bag = out / "run"
    counts = bag_topic_counts(bag)
    status = recorder_status(bag)
    meta = (bag / "metadata.yaml").read_text()
    missing = {t: p - counts.get(t, 0) for t, p in report["published"].items()}
    print(f"published {report['published']}, recorded {counts}, status {status}")
    for topic, lost in missing.items():
        assert int(status[f"lost:{topic}"]) == lost, (topic, status)
    complete = all(v == 0 for v in missing.values())
    assert status["complete"] == ("true" if complete else "false")
    assert f"gripper_sim.complete: '{str(complete).lower()}'" in meta
    if not complete:
        assert "messages lost" in procs.stderr(rec) or "LOST" in procs.stderr(rec)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_closes_bag_cleanly(procs: Procs, tmp_path: Path, sig: int) -> None:
    n = 500
    out = tmp_path / "bags"
    rec = procs.recorder(f"output:={out}", "bag_name:=run", "topics:=[/joint_states]")
    report = run_fake_sim(procs, "--count", str(n), "--rate", "1000")
    assert report["published"] == {"/joint_states": n}
    assert procs.stop(rec, sig) == 0, procs.stderr(rec)

    bag = out / "run"
    assert (bag / "metadata.yaml").is_file()
    meta = (bag / "metadata.yaml").read_text()
    assert f"message_count: {n + 1}" in meta  # and the recorder's status
    assert bag_topic_counts(bag) == {"/joint_states": n, STATUS: 1}
    assert joint_seq(bag) == list(range(n))
    assert check_mcap_readable(bag) == {"/joint_states": n, STATUS: 1}
    status = recorder_status(bag)
    assert (status["complete"], status["lost:/joint_states"]) == ("true", "0"), status
    assert "gripper_sim.complete: 'true'" in meta, meta
    assert "Traceback" not in procs.stderr(rec)


def test_refuses_to_overwrite_existing_bag(procs: Procs, tmp_path: Path) -> None:
    out = tmp_path / "bags"
    existing = out / "run"
    make_bag(existing)
    before = tree_digest(existing)

    rec = procs.recorder(f"output:={out}", "bag_name:=run")
    assert procs.wait(rec) == 2
    lines = error_lines(procs.stderr(rec))
    assert len(lines) == 1, lines
    assert "ERROR" in lines[0] and str(existing) in lines[0] and "overwrite" in lines[0]
    assert tree_digest(existing) == before
    assert sorted(p.name for p in out.iterdir()) == ["run"]


def test_split_per_trial(procs: Procs, tmp_path: Path) -> None:
    n = 400
    out = tmp_path / "bags"
    rec = procs.recorder(f"output:={out}", "bag_name:=run", "split:=trial")
    report = run_fake_sim(procs, "--count", str(n), "--rate", "1000", "--trial-ids", "1,2")
    assert report["published"] == {"/joint_states": 2 * n, "/trial_id": 2}
    assert procs.stop(rec, signal.SIGINT) == 0, procs.stderr(rec)

    assert sorted(p.name for p in out.iterdir()) == ["run_trial0001", "run_trial0002"]
    for k, trial in enumerate((1, 2)):
        bag = out / f"run_trial{trial:04d}"
        assert (bag / "metadata.yaml").is_file()
        msgs = list(read_bag_messages(bag))
        assert [m.data for t, _, _, m in msgs if t == "/trial_id"] == [trial]
        joints = [m for t, _, _, m in msgs if t == "/joint_states"]
        assert [int(m.position[0]) for m in joints] == list(range(k * n, (k + 1) * n))
        assert {float(m.velocity[0]) for m in joints} == {float(trial)}  # fake_sim's marker
        assert msgs[0][0] == "/trial_id"  # the bag opens with the trial's id
        assert check_mcap_readable(bag) == {"/trial_id": 1, "/joint_states": n, STATUS: 1}


def test_trial_bag_collision_keeps_written_bag(procs: Procs, tmp_path: Path) -> None:
    n = 300
    out = tmp_path / "bags"
    taken = out / "run_trial0002"
    taken.mkdir(parents=True)
    (taken / "keep.txt").write_text("not a recorder bag")
    rec = procs.recorder(f"output:={out}", "bag_name:=run", "split:=trial")
    run_fake_sim(procs, "--count", str(n), "--rate", "1000", "--trial-ids", "1,2")
    assert procs.wait(rec) == 2  # it stops by itself
    err = procs.stderr(rec)
    errors = [ln for ln in error_lines(err) if "ERROR" in ln]
    assert len(errors) == 1 and str(taken) in errors[0], err
    assert "Traceback" not in err
    assert [p.name for p in taken.iterdir()] == ["keep.txt"]
    first = out / "run_trial0001"
    assert (first / "metadata.yaml").is_file()
    assert joint_seq(first) == list(range(n))


def test_sigkill_then_bag_recover(
    procs: Procs, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: Any
) -> None:
    n = 1500
    out = tmp_path / "bags"
    bag = out / "run"
    rec = procs.recorder(f"output:={out}", "bag_name:=run", "topics:=[/joint_states]")
    # 200 joints: ~7.4 kB a message, ~11 MB in all, so the recorder closes ~10 chunks.
    report = run_fake_sim(procs, "--count", str(n), "--rate", "2000", "--joints", "200")
    assert report["published"] == {"/joint_states": n}
    mcap_file = bag / "run.mcap"
    deadline = time.monotonic() + TIMEOUT
    while not (mcap_file.exists() and mcap_file.stat().st_size > 4 * 2**20):
        assert time.monotonic() < deadline, "the recorder wrote no complete chunk"
        time.sleep(0.1)
    assert procs.stop(rec, signal.SIGKILL) == -signal.SIGKILL
    assert not (bag / "metadata.yaml").exists()

    monkeypatch.setattr(cli, "SUBCOMMANDS", ("bag_recover",))  # only this subcommand
    assert cli.main(["bag-recover", str(bag), "--json"]) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    recovered = out / "run_recovered"
    assert result["output"] == str(recovered)
    count = result["counts"]["/joint_states"]
    assert 0 < count <= n
    assert result["truncated"] is True
    assert [c["schema_encoding"] for c in result["channels"]] == ["ros2msg"]

    assert (recovered / "metadata.yaml").is_file()
    assert bag_topic_counts(recovered) == {"/joint_states": count}
    seq = joint_seq(recovered)
    assert seq == list(range(count))  # complete chunks: a prefix of what was published
    assert check_mcap_readable(recovered) == {"/joint_states": count}


@pytest.mark.parametrize("split", ["session", "trial"])
def test_sigkill_mid_trial_under_standard_load_loses_at_most_about_a_second(
    procs: Procs,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: Any,
    standard_load: StandardLoad,
    split: str,
) -> None:
    """1 kHz for 20 s (small messages: a 1 MiB chunk would take ~7 s), SIGKILL 8 s in:
    bag-recover restores every message but those of about the last second (chunks reach
    the file every 0.5 s, bags/writer.py), a prefix of what was published."""
    n = 20_000
    out = tmp_path / "bags"
    rec = procs.recorder(f"output:={out}", "bag_name:=run", f"split:={split}")
    sim = procs.start(
        "fake_sim",
        [sys.executable, str(FAKE_SIM), "--count", str(n), "--rate", "1000", "--trial-ids", "1"],
    )
    # fake_sim's first state is stamped when it starts publishing: wait for it in the bag
    bag = out / ("run" if split == "session" else "run_trial0001")
    journal = out / "run_journal"
    mcap_file = (bag / "run.mcap") if split == "session" else (journal / "run_journal.mcap")
    deadline = time.monotonic() + TIMEOUT
    while not (mcap_file.exists() and mcap_file.stat().st_size > 4096):
        assert time.monotonic() < deadline and sim.poll() is None, "nothing reached the file"
        time.sleep(0.05)
    time.sleep(8.0)
    assert sim.poll() is None, "fake_sim ended before the kill"
    killed_ns = time.time_ns()
    assert procs.stop(rec, signal.SIGKILL) == -signal.SIGKILL
    assert procs.wait(sim) == 0

    monkeypatch.setattr(cli, "SUBCOMMANDS", ("bag_recover",))  # only this subcommand
    src = bag if split == "session" else journal
    assert cli.main(["bag-recover", str(src), "--json"]) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    recovered = Path(result["output"])
    seq = joint_seq(recovered)
    assert seq == list(range(len(seq)))  # a prefix of what was published
    last = max(
        int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
        for topic, _, _, msg in read_bag_messages(recovered)
        if topic == "/joint_states"
    )
    lost_s = (killed_ns - last) / 1e9  # fake_sim stamps in wall time
    print(f"split={split}: kept {len(seq)} states, the last {lost_s:.3f} s before the kill lost")
    assert len(seq) > 1000 and lost_s < 1.5, (len(seq), lost_s)


@pytest.mark.parametrize(
    ("param", "name"),
    [
        ("split:=bogus", "split"),
        ("qos_depth:=0", "qos_depth"),
        ("qos_depth:=abc", "qos_depth"),
        ("bag_name:=a/b", "bag_name"),
        ("topics:=[joint_states]", "topics"),
        ("tf:=maybe", "tf"),
    ],
)
def test_bad_parameter_at_startup(procs: Procs, tmp_path: Path, param: str, name: str) -> None:
    out = tmp_path / "bags"
    rec = procs.recorder(f"output:={out}", param)
    assert procs.wait(rec) == 2
    lines = error_lines(procs.stderr(rec))
    assert len(lines) == 1, lines
    assert "ERROR" in lines[0] and name in lines[0]
    assert not out.exists()


def test_bad_parameter_at_runtime_is_rejected(procs: Procs, tmp_path: Path) -> None:
    out = tmp_path / "bags"
    rec = procs.recorder(f"output:={out}", "bag_name:=run")
    spec = [
        ["split", "bogus"],
        ["qos_depth", 0],
        ["split", "trial"],
        ["topics", ["no_slash"]],
        ["qos_depth", 500],
    ]
    proc = procs.start("set_param", [sys.executable, str(SET_PARAM), "recorder", json.dumps(spec)])
    assert procs.wait(proc) == 0, procs.stderr(proc)
    results = json.loads(procs.stdout(proc).strip().splitlines()[-1])
    by = [(r["name"], r["successful"], r["reason"]) for r in results]
    assert [ok for _, ok, _ in by] == [False, False, False, False, True], by
    for name, ok, reason in by:
        if not ok:
            assert reason.startswith(name), reason
    assert "'session' or 'trial'" in by[0][2]
    assert "fixed while recording" in by[2][2]
    assert procs.stop(rec, signal.SIGTERM) == 0, procs.stderr(rec)
    assert (out / "run" / "metadata.yaml").is_file()
