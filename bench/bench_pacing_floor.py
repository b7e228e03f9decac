"""The machine's floor for real-time pacing: sim_node's deadline loop with no work, no ROS.

Runs `gripper_sim.live.pacing.sleep_until` at 1 kHz in a process of its own (SCHED_FIFO
`--priority` when permitted, as sim_node's real-time thread) for `--duration` seconds and
prints the same statistics as bench/bench_ros_realtime.py: tick period p50/p99/max and
late ticks (period > 1.5 x nominal). Whatever late ticks this loop shows come from the
machine (the kernel, a hypervisor that deschedules the vCPU), not from the simulator: it
is the floor under sim_node's figures on the same machine. Also printed: how often the
coarse sleep returned more than 0.5 ms after the deadline (late wake-ups), and the
1-minute load average.

Usage: .venv/bin/python bench/bench_pacing_floor.py [--duration 60] [--priority 50]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from gripper_sim.live.pacing import LATE_FACTOR, SPIN_NS, period_stats, set_priority

NOMINAL_NS = 1_000_000


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=60.0, help="s (default 60)")
    p.add_argument("--priority", type=int, default=50, help="SCHED_FIFO priority (0: normal)")
    args = p.parse_args()
    if not (args.duration > 0 and 0 <= args.priority <= 99):
        p.error("--duration must be > 0 and --priority in 0..99")
    scheduling = "normal scheduling"
    if args.priority > 0:
        try:
            set_priority(0, args.priority)
            scheduling = f"SCHED_FIFO {args.priority}"
        except OSError as exc:
            scheduling = f"normal scheduling (SCHED_FIFO refused: {exc.strerror})"
    n = int(args.duration * 1e9 / NOMINAL_NS)
    starts = np.zeros(n, np.int64)
    woke = np.zeros(n, np.int64)  # ns after the deadline at which the coarse sleep returned
    deadline = time.perf_counter_ns() + NOMINAL_NS
    for k in range(n):  # sleep_until, with the wake-up time noted
        left = deadline - time.perf_counter_ns()
        if left > SPIN_NS:
            time.sleep((left - SPIN_NS) * 1e-9)
        woke[k] = time.perf_counter_ns() - deadline
        while time.perf_counter_ns() < deadline:
            pass
        starts[k] = time.perf_counter_ns()
        deadline += NOMINAL_NS
    stats = period_stats(starts, NOMINAL_NS)
    print(f"pacing floor: 1 kHz deadline loop, no work, {scheduling}, {args.duration:g} s")
    print(f"  late tick = period > {LATE_FACTOR} x nominal ({LATE_FACTOR * NOMINAL_NS / 1e6} ms)")
    print(
        f"  period p50 {stats['p50_ms']:.4f} ms, p99 {stats['p99_ms']:.4f} ms, "
        f"max {stats['max_ms']:.3f} ms"
    )
    print(f"  late ticks: {int(stats['late'])} ({100 * stats['late_fraction']:.3f} %)")
    print(f"  coarse sleep returned > 0.5 ms after the deadline: {int(np.sum(woke > 500_000))}")
    print(f"  load average (1 min) at the end: {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
    return 0


if __name__ == "__main__":
    sys.exit(main())
