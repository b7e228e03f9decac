"""Recording under load: per topic, published / recorded / lost / reported, real time and
lockstep, idle and under the standard load (2 x os.cpu_count() busy processes).

Each scenario starts the recorder, sim_node and grasp_controller (separate processes),
runs grasps back to back with GraspClient after one warm-up grasp (real time: for
`--duration` s at 1 kHz, one session bag; lockstep: `--grasps` grasps, one bag per trial),
stops every node with SIGINT and reads the bags:

- recorded: messages of the topic in the bag(s);
- published: what sim_node says it published (`published:<topic>` of each trial's last
  /trial/status) where it says so; else, for /joint_states, the ticks between the first
  and the last stamp recorded (real time: one state per tick) or between each trial's
  trial_start_ns and its last stamp_ns (lockstep); '?' where neither is known;
- lost = published - recorded (for /joint_states also the ticks whose stamp is in no bag);
- reported = what the recorder's final /recorder/status of each bag says it lost.

Usage: .venv/bin/python bench/bench_ros_under_load.py [--duration 60] [--grasps 6]
       [--only realtime|lockstep] [--load idle|standard|both]
Runs on loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) in ROS_DOMAIN_ID (or a
private one).
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "test"))
from bench_ros_lockstep import STARTS, env, node  # noqa: E402

DT_NS = 1_000_000  # the params file's dt: 1 ms


def _values(msg: Any) -> dict[str, str]:
    return {kv.key: kv.value for kv in msg.values}


def _messages(bag: Path, topics: set[str]) -> Any:
    """(topic, CDR bytes) of `topics` in a bag, read with `mcap` (no decoding of the rest)."""
    from mcap.reader import make_reader

    for path in sorted(bag.glob("*.mcap")):
        with path.open("rb") as f:
            for _, channel, message in make_reader(f).iter_messages(topics=sorted(topics)):
                yield channel.topic, message.data


def analyse(bags: list[Path], mode: str) -> dict[str, dict[str, Any]]:
    """Per topic: published (or None), recorded, lost (or None), reported."""
    import yaml

    from gripper_sim.bags.loss import published_counts
    from gripper_sim.bags.router import stamp_ns
    from gripper_sim.bags.writer import typestore

    store = typestore()
    recorded: dict[str, int] = {}
    reported: dict[str, int] = {}
    stamps: set[int] = set()
    finals: dict[str, dict[str, int]] = {}  # trial -> its latest published counts
    spans: dict[str, tuple[int, int]] = {}  # trial -> (trial_start_ns, last stamp_ns)
    for bag in bags:
        meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        for entry in meta["topics_with_message_count"]:
            topic = entry["topic_metadata"]["name"]
            if topic != "/recorder/status":
                recorded[topic] = recorded.get(topic, 0) + int(entry["message_count"])
        last_status: dict[str, str] = {}
        wanted = {"/recorder/status", "/trial/status", "/joint_states"}
        for topic, data in _messages(bag, wanted):
            if topic == "/joint_states":
                stamp = stamp_ns(data, 4)
                if stamp is not None:
                    stamps.add(stamp)
                continue
            msg = store.deserialize_cdr(data, "diagnostic_msgs/msg/DiagnosticStatus")
            v = _values(msg)
            if topic == "/recorder/status":
                last_status = v
                continue
            counts = published_counts(v)
            if counts:
                finals[v["trial_id"]] = counts
            try:
                first, last = int(v["trial_start_ns"]), int(v["stamp_ns"])
            except (KeyError, ValueError):
                continue
            if first >= 0 and last >= first:
                old = spans.get(v["trial_id"], (first, last))
                spans[v["trial_id"]] = (first, max(last, old[1]))
        for key, value in last_status.items():
            if key.startswith("lost:"):
                reported[key[5:]] = reported.get(key[5:], 0) + int(value)
    published: dict[str, int] = {}
    for counts in finals.values():
        for topic, n in counts.items():
            published[topic] = published.get(topic, 0) + n
    out: dict[str, dict[str, Any]] = {}
    for topic in sorted(set(recorded) | set(published)):
        pub: int | None = published.get(topic)
        rec = recorded.get(topic, 0)
        if topic == "/joint_states":
            # ticks: every stamp the sim's trials span (real time: first to last); a state
            # republished while unanswered (lockstep, same stamp) counts once as a tick and
            # once more as a publication, so lost = the larger of missing ticks and
            # missing publications
            want: set[int] = set()
            for first, last in spans.values():
                want.update(range(first, last + 1, DT_NS))
            if mode == "realtime" and pub is None and stamps:  # no counts: first to last
                want.update(range(min(stamps), max(stamps) + 1, DT_NS))
            missing_ticks = len(want - stamps)
            if pub is None:
                pub = len(want) if want else None
                lost = missing_ticks if want else None
            else:
                lost = max(pub - rec, missing_ticks)
        else:
            lost = None if pub is None else pub - rec
        out[topic] = {
            "published": pub,
            "recorded": rec,
            "lost": lost,
            "reported": reported.get(topic, 0),
        }
    return out


def print_table(table: dict[str, dict[str, Any]]) -> None:
    print(f"  {'topic':<28} {'published':>10} {'recorded':>10} {'lost':>6} {'reported':>9}")
    for topic, row in table.items():
        pub = "?" if row["published"] is None else str(row["published"])
        lost = "?" if row["lost"] is None else str(row["lost"])
        print(f"  {topic:<28} {pub:>10} {row['recorded']:>10} {lost:>6} {row['reported']:>9}")


def run(mode: str, load: bool, args: argparse.Namespace) -> None:
    import rclpy
    from rclpy.node import Node
    from ros_helpers.load import StandardLoad

    from gripper_sim.ros.client import GraspClient

    work = Path(tempfile.mkdtemp(prefix=f"bench_under_load_{mode}_"))
    split = "session" if mode == "realtime" else "trial"
    busy = StandardLoad(None if load else 0).start()
    procs: dict[str, subprocess.Popen[bytes]] = {}
    grasps = 0
    try:
        procs["recorder"] = node(
            "recorder", [f"output:={work}", "bag_name:=run", f"split:={split}"], work / "rec.log"
        )
        time.sleep(2.0)
        sim_params = [f"mode:={mode}"] + (["real_time_factor:=1.0"] if mode == "realtime" else [])
        procs["sim"] = node("sim_node", sim_params, work / "sim.log")
        procs["controller"] = node("grasp_controller", [], work / "controller.log")
        rclpy.init()
        client_node = Node("bench_under_load")
        client = GraspClient(client_node)
        try:
            client.grasp_at(*STARTS[0], timeout=600.0)  # warm-up: discovery, compilation
            begin = time.monotonic()
            while (
                time.monotonic() - begin < args.duration
                if mode == "realtime"
                else grasps < args.grasps
            ):
                client.grasp_at(*STARTS[grasps % len(STARTS)], timeout=600.0)
                grasps += 1
            span = time.monotonic() - begin
        finally:
            client.close()
            client_node.destroy_node()
            rclpy.try_shutdown()
        loadavg = os.getloadavg()[0]
    finally:
        for name in ("controller", "sim", "recorder"):
            proc = procs.get(name)
            if proc is not None and proc.poll() is None:
                proc.send_signal(signal.SIGINT)
                try:
                    proc.wait(timeout=120)
                except subprocess.TimeoutExpired:
                    proc.kill()
        busy.stop()
    bags = sorted(p for p in work.iterdir() if p.is_dir() and p.name.startswith("run"))
    table = analyse(bags, mode)
    print(
        f"\n{mode}, {'standard load (' + str(busy.count) + ' busy)' if load else 'idle'}: "
        f"{grasps} grasps in {span:.1f} s after the warm-up, {len(bags)} bag(s), "
        f"load average (1 min) {loadavg:.2f} on {os.cpu_count()} CPUs"
    )
    print_table(table)
    size = sum(f.stat().st_size for b in bags for f in b.glob("*.mcap"))
    print(f"  bag size {size / 1e6:.1f} MB")
    if mode == "lockstep":
        outcomes = sum(row["recorded"] for t, row in table.items() if t == "/grasp/outcome")
        print(f"  trial bags: {len(bags)}, /grasp/outcome messages in them: {outcomes}")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=60.0, help="real time: s of grasps")
    p.add_argument("--grasps", type=int, default=6, help="lockstep: grasps")
    p.add_argument("--only", choices=("realtime", "lockstep"))
    p.add_argument("--load", choices=("idle", "standard", "both"), default="both")
    args = p.parse_args()
    os.environ.update({k: v for k, v in env().items() if k.startswith("ROS_")})
    modes = [args.only] if args.only else ["realtime", "lockstep"]
    loads = {"idle": [False], "standard": [True], "both": [False, True]}[args.load]
    for mode in modes:
        for load in loads:
            run(mode, load, args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
