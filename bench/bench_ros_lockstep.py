"""Lockstep step rate: ticks per second of sim_node + grasp_controller, publishing included.

Starts sim_node in lockstep mode and grasp_controller (separate processes, or one process
with `--in-process`: sim_node's `with_controller`), and the recorder recording every topic
when gripper_sim.ros.recorder exists (unless `--no-recorder`). Then runs `--grasps`
grasps with GraspClient, alternating (0, 0.12) and (0.05, 0.08) m, after one warm-up grasp.

Reported: ticks/s = ticks stepped / wall time of the grasps (each grasp_at call: set
x_i/y_i, reset, start, every tick, outcome), the CPU time per tick of each process
(user + system, from /proc), the recorder's message count, and the 1-minute load
average (the machine may be shared).

Usage: .venv/bin/python bench/bench_ros_lockstep.py [--grasps 10] [--in-process]
       [--executor events|single] [--contacts touching|all|none] [--publish-every N]
       [--no-recorder] [--recorder-window 250] [--record-in-process]
Runs on loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) in a private ROS_DOMAIN_ID.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
PARAMS = REPO / "config" / "gripper_sim.params.yaml"
STARTS = [(0.0, 0.12), (0.05, 0.08)]


def env() -> dict[str, str]:
    e = dict(os.environ)
    e["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    e.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
    e["PYTHONPATH"] = os.pathsep.join([str(REPO), e.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    e["PYTHONUNBUFFERED"] = "1"
    return e


def missing_states(bag: Path, steps: dict[int, int]) -> int:
    """How many of the trials' /joint_states (steps + 1 distinct stamps each, from the
    trial's trial_start_ns in /trial/status) a bag lacks."""
    from gripper_sim.bags.tools import read_bag_messages
    from gripper_sim.ros.msgs import nanoseconds

    starts: dict[int, int] = {}
    stamps: set[int] = set()
    for topic, _, _, msg in read_bag_messages(bag, ("/trial/status", "/joint_states")):
        if topic == "/joint_states":
            stamps.add(int(nanoseconds(msg.header.stamp)))
        else:
            v = {kv.key: kv.value for kv in msg.values}
            starts[int(v["trial_id"])] = int(v["trial_start_ns"])
    missing = 0
    for trial, n in steps.items():
        first = starts[trial]
        want = {first + k * 1_000_000 for k in range(n + 1)}  # dt 1 ms (the params file)
        missing += len(want - stamps)
    return missing


def node(module: str, params: list[str], log: Path) -> subprocess.Popen[bytes]:
    argv = [sys.executable, "-m", f"gripper_sim.ros.{module}", "--ros-args"]
    if module != "recorder":
        argv += ["--params-file", str(PARAMS)]
    for p in params:
        argv += ["-p", p]
    with log.open("wb") as out:
        return subprocess.Popen(argv, cwd=REPO, env=env(), stdout=out, stderr=subprocess.STDOUT)


def cpu_s(pid: int) -> float:
    """User + system CPU time of a process, s."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def recorder_available() -> bool:
    return importlib.util.find_spec("gripper_sim.ros.recorder") is not None


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--grasps", type=int, default=10)
    p.add_argument("--in-process", action="store_true", help="controller inside sim_node")
    p.add_argument("--executor", choices=("events", "single"), default="events")
    p.add_argument("--contacts", choices=("touching", "all", "none"), default="touching")
    p.add_argument("--publish-every", type=int, default=1, help="sim_node publish_every")
    p.add_argument("--no-recorder", action="store_true")
    p.add_argument(
        "--recorder-window",
        type=int,
        default=250,
        help="sim_node recorder_window (ticks; 0: lockstep never waits for the recorder)",
    )
    p.add_argument(
        "--record-in-process",
        action="store_true",
        help="sim_node writes the bags itself (record_output) instead of the recorder node",
    )
    p.add_argument(
        "--record-split",
        choices=("trial", "session"),
        default="trial",
        help="record_split of --record-in-process (a bag per trial costs ~0.1 s per trial "
        "to open and close)",
    )
    args = p.parse_args()
    os.environ.update({k: v for k, v in env().items() if k.startswith("ROS_")})

    import rclpy
    from rclpy.node import Node

    from gripper_sim.ros.client import GraspClient

    work = Path(tempfile.mkdtemp(prefix="bench_lockstep_"))
    sim_params = ["mode:=lockstep", f"executor:={args.executor}"]
    sim_params += [f"contact_topics:={args.contacts}", f"publish_every:={args.publish_every}"]
    sim_params.append(f"recorder_window:={args.recorder_window}")
    if args.in_process:
        sim_params.append("with_controller:=true")
    if args.record_in_process:
        sim_params += [f"record_output:={work / 'own'}", "record_bag_name:=lockstep"]
        sim_params.append(f"record_split:={args.record_split}")
    procs = {"sim": node("sim_node", sim_params, work / "sim.log")}
    if not args.in_process:
        procs["controller"] = node(
            "grasp_controller", [f"executor:={args.executor}"], work / "controller.log"
        )
    recording = recorder_available() and not args.no_recorder and not args.record_in_process
    if recording:
        procs["recorder"] = node(
            "recorder", [f"output:={work / 'bags'}", "bag_name:=lockstep"], work / "rec.log"
        )
    rclpy.init()
    client_node = Node("bench_lockstep")
    client = GraspClient(client_node)
    try:
        client.grasp_at(*STARTS[0], timeout=300.0)  # warm-up; discovery; recorder subscribed
        time.sleep(1.0 if recording else 0.0)
        cpu0 = {k: cpu_s(proc.pid) for k, proc in procs.items()}
        ticks, wall = 0, 0.0
        results = []
        for k in range(args.grasps):
            t0 = time.perf_counter()
            result = client.grasp_at(*STARTS[k % len(STARTS)], timeout=300.0)
            wall += time.perf_counter() - t0
            ticks += result.steps
            results.append(result)
        cpu = {k: cpu_s(proc.pid) - cpu0[k] for k, proc in procs.items()}
    finally:
        client.close()
        client_node.destroy_node()
        rclpy.try_shutdown()
        for proc in procs.values():
            proc.send_signal(signal.SIGINT)
        for proc in procs.values():
            proc.wait(timeout=60)
    layout = "one process (with_controller)" if args.in_process else "two processes"
    print(
        f"lockstep, {layout}, executor {args.executor}, contact_topics {args.contacts}, "
        f"publish_every {args.publish_every}, recorder {'on' if recording else 'off'} "
        f"(recorder_window {args.recorder_window}), "
        f"in-process recording "
        f"{('split ' + args.record_split) if args.record_in_process else 'off'}"
    )
    print(f"  {args.grasps} grasps, {ticks} ticks in {wall:.2f} s: {ticks / wall:.0f} ticks/s")
    for name, seconds in cpu.items():
        print(f"  CPU per tick, {name}: {seconds / ticks * 1e6:.0f} us")
    if recording:
        from gripper_sim.bags.tools import bag_topic_counts

        bag = work / "bags" / "lockstep"
        counts = bag_topic_counts(bag)
        print(
            f"  recorder: {sum(counts.values())} messages in {len(counts)} topics "
            f"({counts.get('/joint_states', 0)} /joint_states)"
        )
        missing = missing_states(bag, {r.trial_id: r.steps for r in results})
        print(f"  /joint_states of the measured trials missing from the bag: {missing}")
    if args.record_in_process:
        from gripper_sim.bags.tools import bag_topic_counts

        bags = sorted((work / "own").glob("lockstep*"))
        total = sum(sum(bag_topic_counts(b).values()) for b in bags)
        print(f"  sim_node's own bags: {total} messages in {len(bags)} bags")
    print(f"  load average (1 min) at the end: {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
    return 0


if __name__ == "__main__":
    sys.exit(main())
