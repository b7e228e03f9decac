"""Stand-in for sim_node and grasp_controller that runs short trials back to back.

For the recorder's split=trial test: `--trials` trials of `--ticks` ticks each (dt = 1 ms
of sim time, trial k starting at stamp TRIAL_NS * k = k * 1000 s), published as the
simulator does:
/trial_id (std_msgs/UInt32, reliable, transient-local, depth 1), /trial/status `ready`
(trial_id, trial_start_ns, stamp_ns = the last state before it), then per tick a
/joint_states (stamped, position[0] = the tick's index in the trial, velocity[0] = the
trial) and a /contact/state (UInt8 = trial % 256, no stamp), then /trial/status `ended`;
each trial's /grasp/outcome goes out `--late` trials later (the middleware has delivered
outcomes that late), the last ones at the end. It can also imitate what the middleware
does to the recorder: `--skip-ids 3,7` publishes no /trial_id for those trials (as if
lost), `--early 5,9` publishes the first `--early-ticks` states of those trials before
their /trial_id and status (as if the announcement were delivered after them), and
`--status-delay S` holds those trials' ready status S seconds after their /trial_id.

It waits until the recorder's subscriptions have matched, paces the ticks to `--rate` Hz,
waits until every message is acknowledged and prints one JSON line {"trials": N, "ticks":
M, "ids": [trials whose /trial_id was published], "acked": bool}; exit 0 (3 if nobody
subscribed in time).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import UInt8, UInt32

DT_NS = 1_000_000
TRIAL_NS = 1_000 * 1_000_000_000  # trial k starts at k * 1000 s of sim time
DATA_QOS = QoSProfile(
    depth=100_000, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE
)


def latched(depth: int) -> QoSProfile:
    return QoSProfile(
        depth=depth,
        history=HistoryPolicy.KEEP_LAST,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )


def _ids(text: str) -> set[int]:
    return {int(x) for x in text.split(",") if x.strip()}


def _status(name: str, values: dict[str, object]) -> DiagnosticStatus:
    return DiagnosticStatus(
        name=name,
        message=str(values.get("state", values.get("outcome", ""))),
        values=[KeyValue(key=k, value=str(v)) for k, v in values.items()],
    )


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trials", type=int, default=20)
    p.add_argument("--ticks", type=int, default=25)
    p.add_argument("--rate", type=float, default=1000.0, help="ticks per second")
    p.add_argument("--late", type=int, default=2, help="outcome of trial k after trial k+late")
    p.add_argument("--skip-ids", default="", help="trials without /trial_id")
    p.add_argument("--early", default="", help="trials whose first states precede /trial_id")
    p.add_argument("--early-ticks", type=int, default=5)
    p.add_argument(
        "--status-delay",
        type=float,
        default=0.0,
        help="s between an --early trial's /trial_id and its ready /trial/status",
    )
    p.add_argument("--wait-timeout", type=float, default=60.0)
    args = p.parse_args()
    if not 0 < args.ticks < TRIAL_NS // DT_NS:
        p.error(f"--ticks must be in [1, {TRIAL_NS // DT_NS - 1}]")
    rclpy.init()
    node = Node("trial_sim")
    try:
        return _run(node, args)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _run(node: Node, args: argparse.Namespace) -> int:
    skip, early = _ids(args.skip_ids), _ids(args.early)
    pubs = {
        "/trial_id": node.create_publisher(UInt32, "/trial_id", latched(1)),  # as sim_node
        "/trial/status": node.create_publisher(DiagnosticStatus, "/trial/status", latched(1000)),
        "/grasp/outcome": node.create_publisher(DiagnosticStatus, "/grasp/outcome", latched(1000)),
        "/joint_states": node.create_publisher(JointState, "/joint_states", DATA_QOS),
        "/contact/state": node.create_publisher(UInt8, "/contact/state", DATA_QOS),
    }
    deadline = time.monotonic() + args.wait_timeout
    while any(pub.get_subscription_count() < 1 for pub in pubs.values()):
        if time.monotonic() > deadline:
            print(json.dumps({"error": "no subscriber"}), flush=True)
            return 3
        rclpy.spin_once(node, timeout_sec=0.02)
    time.sleep(0.5)  # let the matched endpoints settle (reliable handshake)

    period = 1.0 / args.rate
    next_t = time.monotonic()

    def tick() -> None:
        nonlocal next_t
        next_t += period
        while (left := next_t - time.monotonic()) > 0:
            time.sleep(max(0.0, left - 0.0002) if left > 0.0004 else 0.0)

    def state(trial: int, i: int) -> None:
        ns = trial * TRIAL_NS + i * DT_NS
        msg = JointState(name=["a"], position=[float(i)], velocity=[float(trial)], effort=[0.0])
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        pubs["/joint_states"].publish(msg)

    def outcome(trial: int) -> None:
        values = {"outcome": "failed", "trial_id": trial, "termination": "motors_off"}
        pubs["/grasp/outcome"].publish(_status("grasp_controller: outcome", values))

    ids = []
    last_ns = 0
    for trial in range(1, args.trials + 1):
        start = trial * TRIAL_NS
        first = args.early_ticks if trial in early else 0
        for i in range(first):  # these states overtake the trial's announcement
            state(trial, i)
        if trial not in skip:
            pubs["/trial_id"].publish(UInt32(data=trial))
            ids.append(trial)
        if trial in early and args.status_delay > 0:
            time.sleep(args.status_delay)  # the recorder knows the trial, not its start
            next_t = time.monotonic()
        ready = {"trial_id": trial, "state": "ready", "trial_start_ns": start, "stamp_ns": last_ns}
        pubs["/trial/status"].publish(_status("gripper_sim: trial", ready))
        for i in range(args.ticks):
            tick()
            if i >= first:
                state(trial, i)
            pubs["/contact/state"].publish(UInt8(data=trial % 256))
        last_ns = start + (args.ticks - 1) * DT_NS
        ended = dict(ready, state="ended", stamp_ns=last_ns)
        pubs["/trial/status"].publish(_status("gripper_sim: trial", ended))
        if trial - args.late >= 1:
            outcome(trial - args.late)
    for trial in range(max(1, args.trials - args.late + 1), args.trials + 1):
        outcome(trial)
    acked = all(pub.wait_for_all_acked(Duration(seconds=30)) for pub in pubs.values())
    report = {"trials": args.trials, "ticks": args.ticks, "ids": ids, "acked": acked}
    print(json.dumps(report), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
