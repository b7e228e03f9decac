"""Stand-in for the simulator's publishers, for the recorder tests and benchmark.

Publishes `--count` sensor_msgs/JointState messages on /joint_states per trial, paced to
`--rate` Hz with a deadline loop (sleep until ~0.2 ms before each deadline, then spin), or
as fast as possible with `--rate 0`. With `--trial-ids 1,2` it publishes each id on
/trial_id (std_msgs/UInt32, reliable, transient-local, depth 1: the simulator's contract)
before that trial's messages. `--extra` adds /object_pose (PoseStamped, every tick) and
/markers (MarkerArray, every 33rd tick, ~30 Hz at 1 kHz). `--reuse` republishes one
JointState object (the benchmark's fastest publisher; no pose, markers or velocity mark).
`--status` ends each trial with a /trial/status (DiagnosticStatus, latched) carrying the
simulator's contract keys: trial_id, trial_start_ns, stamp_ns and `published:<topic>`,
the messages published on each topic in that trial.

It waits until every publisher has `--wait-subs` matched subscriptions, publishes, waits
until every message is acknowledged (reliable QoS), prints one JSON line
{"published": {topic: count}, "acked": bool, "elapsed": s} and exits 0 (3 if nobody
subscribed in time).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import UInt32
from visualization_msgs.msg import Marker, MarkerArray

DATA_QOS = QoSProfile(
    depth=1000, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE
)
TRIAL_QOS = QoSProfile(
    depth=1,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)


def _parse(argv: list[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--count", type=int, default=1000, help="JointState messages per trial")
    p.add_argument("--rate", type=float, default=1000.0, help="Hz; 0 = as fast as possible")
    p.add_argument("--trial-ids", default="", help="comma-separated ids, e.g. 1,2")
    p.add_argument("--joints", type=int, default=4, help="joints per JointState (payload)")
    p.add_argument("--extra", action="store_true", help="also publish pose and markers")
    p.add_argument("--wait-subs", type=int, default=1, help="subscriptions to wait for")
    p.add_argument("--wait-timeout", type=float, default=300.0, help="s: failure bound")
    p.add_argument("--trial-gap", type=float, default=0.05, help="s between trials")
    p.add_argument("--status", action="store_true", help="a final /trial/status per trial")
    p.add_argument(
        "--reuse",
        action="store_true",
        help="republish one JointState object (only position[0] changes): fastest publisher",
    )
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = _parse(sys.argv[1:] if argv is None else argv)
    rclpy.init()
    node = Node("fake_sim")
    try:
        return _run(node, args)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _run(node: Node, args: argparse.Namespace) -> int:
    trial_ids = [int(x) for x in args.trial_ids.split(",") if x.strip()]
    js_pub = node.create_publisher(JointState, "/joint_states", DATA_QOS)
    pubs = {"/joint_states": js_pub}
    trial_pub = None
    if trial_ids:
        trial_pub = node.create_publisher(UInt32, "/trial_id", TRIAL_QOS)
        pubs["/trial_id"] = trial_pub
    pose_pub = marker_pub = None
    if args.extra:
        pose_pub = node.create_publisher(PoseStamped, "/object_pose", DATA_QOS)
        marker_pub = node.create_publisher(MarkerArray, "/markers", DATA_QOS)
        pubs["/object_pose"] = pose_pub
        pubs["/markers"] = marker_pub
    counts = dict.fromkeys(pubs, 0)
    status_pub = None
    if args.status:
        status_qos = QoSProfile(
            depth=10,
            history=HistoryPolicy.KEEP_LAST,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        status_pub = node.create_publisher(DiagnosticStatus, "/trial/status", status_qos)

    if trial_pub is not None:  # latched: a late recorder still learns the current trial
        trial_pub.publish(UInt32(data=trial_ids[0]))
        counts["/trial_id"] += 1

    deadline = time.monotonic() + args.wait_timeout
    while any(p.get_subscription_count() < args.wait_subs for p in pubs.values()):
        if time.monotonic() > deadline:
            missing = [t for t, p in pubs.items() if p.get_subscription_count() < args.wait_subs]
            print(json.dumps({"error": "no subscriber", "topics": missing}), flush=True)
            return 3
        rclpy.spin_once(node, timeout_sec=0.02)
    time.sleep(0.2)  # let the matched subscriptions settle (reliable handshake)

    names = [f"joint_{i}" for i in range(args.joints)]
    period = 1.0 / args.rate if args.rate > 0 else 0.0
    seq = 0
    reused = JointState(name=names, position=[0.0] * args.joints)
    reused.header.frame_id = "palm"
    reused.header.stamp = node.get_clock().now().to_msg()
    t_start = time.monotonic()
    for k, trial in enumerate(trial_ids or [None]):
        if trial is not None and k > 0:
            time.sleep(args.trial_gap)
            assert trial_pub is not None
            trial_pub.publish(UInt32(data=trial))
            counts["/trial_id"] += 1
            time.sleep(args.trial_gap)
        before = dict(counts)
        first_ns = last_ns = -1
        next_t = time.monotonic()
        for _ in range(args.count):
            if period:
                next_t += period
                while True:  # deadline pacing: coarse sleep, then spin
                    left = next_t - time.monotonic()
                    if left <= 0:
                        break
                    if left > 0.0004:
                        time.sleep(left - 0.0002)
            if args.reuse:
                reused.position[0] = float(seq)
                js_pub.publish(reused)
                counts["/joint_states"] += 1
                seq += 1
                continue
            stamp = node.get_clock().now().to_msg()
            last_ns = stamp.sec * 1_000_000_000 + stamp.nanosec
            first_ns = last_ns if first_ns < 0 else first_ns
            msg = JointState()
            msg.header.stamp = stamp
            msg.header.frame_id = "palm"
            msg.name = names
            msg.position = [float(seq)] + [0.0] * (args.joints - 1)
            msg.velocity = [float(trial or 0)] * args.joints
            msg.effort = [0.0] * args.joints
            js_pub.publish(msg)
            counts["/joint_states"] += 1
            if pose_pub is not None and marker_pub is not None:
                pose = PoseStamped()
                pose.header.stamp = stamp
                pose.header.frame_id = "palm"
                pose.pose.position.x = float(seq)
                pose_pub.publish(pose)
                counts["/object_pose"] += 1
                if seq % 33 == 0:
                    marker = Marker()
                    marker.header.stamp = stamp
                    marker.header.frame_id = "palm"
                    marker.id = seq
                    marker_pub.publish(MarkerArray(markers=[marker]))
                    counts["/markers"] += 1
            seq += 1
        if status_pub is not None:
            values = {"trial_id": str(trial or 1), "trial_start_ns": str(first_ns)}
            values["stamp_ns"] = str(last_ns)
            for topic, n in counts.items():
                values[f"published:{topic}"] = str(n - before[topic])
            kvs = [KeyValue(key=k, value=v) for k, v in values.items()]
            status_pub.publish(DiagnosticStatus(name="fake_sim", message="ended", values=kvs))
    elapsed = time.monotonic() - t_start
    acked = all(p.wait_for_all_acked(Duration(seconds=120)) for p in pubs.values())
    print(json.dumps({"published": counts, "acked": acked, "elapsed": elapsed}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
