"""Real-time mode: does sim_node hold 1 kHz while grasping (and recording)?

Starts sim_node in realtime mode (real_time_factor 1, dt 1 ms) with `timing_log`,
grasp_controller, and the recorder recording every topic when
gripper_sim.ros.recorder exists (unless `--no-recorder`). Grasps run back to back for
`--duration` seconds (default 60) with GraspClient, alternating (0, 0.12) and
(0.05, 0.08) m; then every node gets SIGINT and the sim's tick log is read.

Definitions (printed with the figures):
- tick period: wall time between the starts of two consecutive ticks of the sim's
  real-time thread (time.perf_counter_ns when the deadline wait ends); nominal 1.000 ms.
- late tick: a tick whose period exceeds 1.5 x nominal (1.5 ms).
Only the ticks that start inside the measurement window (from the first grasp after a
warm-up grasp to the end) count. Also printed: ticks/s achieved, CPU use of each process,
the recorder's message count and the 1-minute load average (the machine may be shared).

Usage: .venv/bin/python bench/bench_ros_realtime.py [--duration 60] [--no-recorder]
       [--record-in-process] [--in-process]
       [--executor events|single] [--contacts touching|all|none] [--priority 0..99]
Targets: p99 <= 1.2 ms, late ticks <= 0.1 %.
"""

from __future__ import annotations

import argparse
import signal
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_ros_lockstep import STARTS, cpu_s, env, node, recorder_available

from gripper_sim.live.pacing import LATE_FACTOR, period_stats

NOMINAL_NS = 1_000_000


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=60.0, help="s of grasping (default 60)")
    p.add_argument("--no-recorder", action="store_true")
    p.add_argument("--in-process", action="store_true", help="controller inside sim_node")
    p.add_argument(
        "--record-in-process",
        action="store_true",
        help="sim_node writes the bag itself (record_output, one session bag) instead of "
        "the recorder node",
    )
    p.add_argument("--executor", choices=("events", "single"), default="events")
    p.add_argument("--contacts", choices=("touching", "all", "none"), default="touching")
    p.add_argument("--priority", type=int, default=50, help="sim_node realtime_priority")
    args = p.parse_args()
    import os

    os.environ.update({k: v for k, v in env().items() if k.startswith("ROS_")})
    import rclpy
    from rclpy.node import Node

    from gripper_sim.ros.client import GraspClient

    work = Path(tempfile.mkdtemp(prefix="bench_realtime_"))
    ticks_file = work / "ticks.npz"
    sim_params = [
        "mode:=realtime",
        "real_time_factor:=1.0",
        f"executor:={args.executor}",
        f"contact_topics:={args.contacts}",
        f"timing_log:={ticks_file}",
        f"realtime_priority:={args.priority}",
    ]
    if args.record_in_process:
        sim_params += [f"record_output:={work / 'own'}", "record_bag_name:=realtime"]
        sim_params.append("record_split:=session")
    if args.in_process:
        sim_params.append("with_controller:=true")
    procs = {"sim": node("sim_node", sim_params, work / "sim.log")}
    if not args.in_process:
        procs["controller"] = node(
            "grasp_controller", [f"executor:={args.executor}"], work / "controller.log"
        )
    recording = recorder_available() and not args.no_recorder and not args.record_in_process
    if recording:
        procs["recorder"] = node(
            "recorder", [f"output:={work / 'bags'}", "bag_name:=realtime"], work / "rec.log"
        )
    rclpy.init()
    client_node = Node("bench_realtime")
    client = GraspClient(client_node)
    outcomes: dict[str, int] = {}
    try:
        client.grasp_at(*STARTS[0], timeout=300.0)  # warm-up: discovery, compilation
        cpu0 = {k: cpu_s(proc.pid) for k, proc in procs.items()}
        begin = time.perf_counter_ns()
        k = 0
        boundaries: list[int] = []
        while time.perf_counter_ns() - begin < args.duration * 1e9:
            boundaries.append(time.perf_counter_ns())
            result = client.grasp_at(*STARTS[k % len(STARTS)], timeout=300.0)
            outcomes[result.outcome] = outcomes.get(result.outcome, 0) + 1
            k += 1
        end = time.perf_counter_ns()
        cpu = {k: cpu_s(proc.pid) - cpu0[k] for k, proc in procs.items()}
    finally:
        client.close()
        client_node.destroy_node()
        rclpy.try_shutdown()
        for proc in procs.values():
            proc.send_signal(signal.SIGINT)
        for proc in procs.values():
            proc.wait(timeout=60)
    log = np.load(ticks_file)
    starts = log["starts"]
    inside = (starts >= begin) & (starts <= end)
    window = starts[inside]
    work_ns = log["work"][inside]
    stats = period_stats(window, NOMINAL_NS)
    span_s = (end - begin) / 1e9
    print(
        f"realtime, 1 kHz nominal, executor {args.executor}, contact_topics {args.contacts}, "
        f"realtime_priority {args.priority}, recorder {'on' if recording else 'off'}, "
        f"in-process recording {'on' if args.record_in_process else 'off'}, "
        f"controller {'in the sim process' if args.in_process else 'separate'}, "
        f"{span_s:.1f} s window"
    )
    print("  tick period = wall time between consecutive tick starts of the real-time thread;")
    print(f"  late tick = period > {LATE_FACTOR} x nominal ({LATE_FACTOR * NOMINAL_NS / 1e6} ms)")
    print(f"  ticks: {window.size} ({window.size / span_s:.1f} ticks/s)")
    print(
        f"  period p50 {stats['p50_ms']:.4f} ms, p99 {stats['p99_ms']:.4f} ms, "
        f"max {stats['max_ms']:.3f} ms"
    )
    print(f"  late ticks: {int(stats['late'])} ({100 * stats['late_fraction']:.3f} %)")
    periods = np.diff(window)
    late_at = window[1:][periods > LATE_FACTOR * NOMINAL_NS]
    near = sum(int(np.any(np.abs(np.asarray(boundaries) - t) < 100_000_000)) for t in late_at)
    print(f"    of which within 0.1 s of a grasp start (set start, reset, start_grasp): {near}")
    late = np.flatnonzero(periods > LATE_FACTOR * NOMINAL_NS)  # tick late[i] + 1 is late
    overran = int(np.count_nonzero(work_ns[late] > NOMINAL_NS))
    print(
        f"    after a tick whose work overran the period: {overran}; "
        f"woke late after a normal tick: {late.size - overran}"
    )
    print(
        f"  work per tick: p50 {np.median(work_ns) / 1e3:.0f} us, "
        f"p99 {np.percentile(work_ns, 99) / 1e3:.0f} us, max {work_ns.max() / 1e3:.0f} us"
    )
    print(f"  grasps: {sum(outcomes.values())} {outcomes}")
    for name, seconds in cpu.items():
        print(f"  CPU {name}: {100 * seconds / span_s:.0f} % of one core")
    if recording:
        from gripper_sim.bags.tools import bag_topic_counts

        counts = bag_topic_counts(work / "bags" / "realtime")
        print(
            f"  recorder: {sum(counts.values())} messages in {len(counts)} topics "
            f"({counts.get('/joint_states', 0)} /joint_states)"
        )
    if args.record_in_process:
        from gripper_sim.bags.tools import bag_topic_counts

        counts = bag_topic_counts(work / "own" / "realtime")
        print(f"  sim_node's own bag: {sum(counts.values())} messages in {len(counts)} topics")
    print(f"  load average (1 min) at the end: {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
    ok = stats["p99_ms"] <= 1.2 and stats["late_fraction"] <= 0.001
    print(f"  targets (p99 <= 1.2 ms, late <= 0.1 %): {'met' if ok else 'NOT met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
