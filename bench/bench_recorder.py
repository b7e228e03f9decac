"""The recorder's ceiling: how many JointState messages a second it records without loss.

For each target rate, one process (test/ros_helpers/fake_sim.py) publishes `--count`
sensor_msgs/JointState (4 joints, ~200 B of CDR) on /joint_states, reliable, depth 1000,
paced to the rate or, for rate 0, as fast as it can (one reused message object); the
recorder (`python -m gripper_sim.ros.recorder`) records it in another process. After the
publisher is done and every message is acknowledged the recorder gets SIGINT, and the bag
is counted. Reported per rate: published, recorded, lost, the publisher's elapsed time, the
span of the recorded log times, and recorded / span (msgs/s). The "writer only" row is
rosbags' Writer alone, in this process, on the same bytes (the ceiling of the disk path).

`--extra` adds fake_sim's pose and markers and records every topic (lost counts all
topics), `--qos-depth` sets the recorder's depth, `--load` runs the standard load
(2 x nproc busy processes) beside it, and `--recorder-root DIR` runs the recorder of
another checkout (e.g. `git worktree add /tmp/old <commit>`) to compare implementations.

Usage: .venv/bin/python bench/bench_recorder.py [--count N] [--rates 1000,5000,0]
       [--extra] [--qos-depth 10000] [--load] [--recorder-root DIR]
Runs on loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) in a private ROS_DOMAIN_ID.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from gripper_sim.bags.tools import bag_topic_counts  # noqa: E402

FAKE_SIM = REPO / "test" / "ros_helpers" / "fake_sim.py"


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _log_span_s(bag: Path) -> float:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        times = [t for _, t, _ in reader.messages()]
    return (max(times) - min(times)) / 1e9 if len(times) > 1 else 0.0


def run_once(
    rate: float, count: int, work: Path, args: argparse.Namespace
) -> dict[str, float | int | str]:
    env = _env()
    rec_env = dict(env)
    root = Path(args.recorder_root).resolve() if args.recorder_root else REPO
    rec_env["PYTHONPATH"] = os.pathsep.join([str(root), env["PYTHONPATH"]])
    out = work / f"rate_{int(rate)}"
    rec_log = (work / f"recorder_{int(rate)}.log").open("wb")
    params = [f"output:={out}", "bag_name:=bench"]
    if not args.extra:
        params.append("topics:=[/joint_states]")
    if args.qos_depth:
        params.append(f"qos_depth:={args.qos_depth}")
    argv = [sys.executable, "-m", "gripper_sim.ros.recorder", "--ros-args"]
    for param in params:
        argv += ["-p", param]
    rec = subprocess.Popen(
        argv,
        cwd=root,
        env=rec_env,
        stdout=rec_log,
        stderr=subprocess.STDOUT,
    )
    try:
        pub_args = [sys.executable, str(FAKE_SIM), "--count", str(count), "--rate", str(rate)]
        if rate == 0:
            pub_args.append("--reuse")
        elif args.extra:
            pub_args.append("--extra")
        pub = subprocess.run(
            pub_args, cwd=REPO, env=env, capture_output=True, text=True, timeout=600
        )
        if pub.returncode != 0:
            raise RuntimeError(f"fake_sim failed: {pub.stdout} {pub.stderr}")
        report = json.loads(pub.stdout.strip().splitlines()[-1])
        time.sleep(0.5)
        rec.send_signal(signal.SIGINT)
        rc = rec.wait(timeout=120)
    finally:
        if rec.poll() is None:
            rec.kill()
            rec.wait()
        rec_log.close()
    if rc != 0:
        raise RuntimeError(f"recorder exited {rc}; see {rec_log.name}")
    bag = out / "bench"
    counts = bag_topic_counts(bag)
    recorded = sum(counts.get(t, 0) for t in report["published"])
    span = _log_span_s(bag)
    published = sum(int(n) for n in report["published"].values())
    return {
        "target": "max" if rate == 0 else f"{int(rate)}",
        "published": published,
        "recorded": recorded,
        "lost": published - recorded,
        "pub_elapsed_s": round(float(report["elapsed"]), 3),
        "rec_span_s": round(span, 3),
        "msgs_per_s": round(recorded / span) if span > 0 else 0,
    }


def writer_only(count: int, work: Path) -> dict[str, float | int | str]:
    """rosbags Writer alone on JointState CDR bytes: the recorder's disk-path ceiling."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    js = ts.types["sensor_msgs/msg/JointState"]
    hdr = ts.types["std_msgs/msg/Header"]
    stamp = ts.types["builtin_interfaces/msg/Time"]
    import numpy as np

    msg = js(
        header=hdr(stamp=stamp(sec=0, nanosec=0), frame_id="palm"),
        name=[f"joint_{i}" for i in range(4)],
        position=np.zeros(4),
        velocity=np.zeros(4),
        effort=np.zeros(4),
    )
    data = bytes(ts.serialize_cdr(msg, "sensor_msgs/msg/JointState"))
    path = work / "writer_only"
    t0 = time.perf_counter()
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=ts)
        now = time.time_ns
        for _ in range(count):
            w.write(conn, now(), data)
    elapsed = time.perf_counter() - t0
    return {
        "target": "writer only",
        "published": count,
        "recorded": count,
        "lost": 0,
        "pub_elapsed_s": round(elapsed, 3),
        "rec_span_s": round(elapsed, 3),
        "msgs_per_s": round(count / elapsed),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    p.add_argument("--count", type=int, default=50_000, help="messages per rate")
    p.add_argument("--rates", default="1000,5000,10000,20000,0", help="Hz; 0 = as fast")
    p.add_argument("--json", action="store_true", help="print the rows as JSON too")
    p.add_argument("--extra", action="store_true", help="pose and markers too, all topics")
    p.add_argument("--qos-depth", type=int, default=0, help="recorder qos_depth (0: its own)")
    p.add_argument("--load", action="store_true", help="the standard load beside it")
    p.add_argument("--recorder-root", default="", help="checkout whose recorder to run")
    args = p.parse_args(argv)
    sys.path.insert(0, str(REPO / "test"))
    from ros_helpers.load import StandardLoad

    load = StandardLoad(None if args.load else 0).start()
    rates = [float(r) for r in args.rates.split(",") if r.strip()]
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_recorder_") as tmp:
        work = Path(tmp)
        for rate in rates:
            count = min(args.count, int(rate * 10)) if rate else args.count  # <= 10 s a row
            try:
                rows.append(run_once(rate, max(count, 1000), work, args))
            except BaseException:
                load.stop()
                raise
        load.stop()
        rows.append(writer_only(args.count, work))
    cols = ["target", "published", "recorded", "lost", "pub_elapsed_s", "rec_span_s"]
    cols.append("msgs_per_s")
    widths = [max(len(c), *(len(str(r[c])) for r in rows)) for c in cols]
    print("  ".join(c.rjust(w) for c, w in zip(cols, widths, strict=True)))
    for r in rows:
        print("  ".join(str(r[c]).rjust(w) for c, w in zip(cols, widths, strict=True)))
    print(
        f"recorder {args.recorder_root or 'this checkout'}, qos_depth "
        f"{args.qos_depth or 'default'}, {'all topics' if args.extra else '/joint_states'}, "
        f"{'standard load (' + str(load.count) + ' busy)' if args.load else 'no added load'}, "
        f"load average (1 min) {os.getloadavg()[0]:.2f}"
    )
    if args.json:
        print(json.dumps(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
