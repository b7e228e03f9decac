"""Benchmark: sim_node's real-time loop with and without the live view and a client.

Run: .venv/bin/python bench/bench_live_realtime.py [--seconds S] [--rounds N]
     [--domain ID]

Starts sim_node (realtime, controller in process, `timing_log`) for S seconds, first
with `foxglove_port` 0, then with the live view on and a WebSocket client in this
process that offers only `foxglove.websocket.v1` and subscribes to every channel,
N rounds interleaved, in ROS_DOMAIN_ID `--domain` (discovery on localhost). Prints per
run the tick periods after the first 1000 ticks (p50/p99/max, late = more than 1.5
periods), the messages the client received and the status warnings it got, and the
load average. Numbers depend on the machine's load; compare runs of one invocation.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from gripper_sim.live.pacing import period_stats

REPO = Path(__file__).resolve().parents[1]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def client(url: str, seen: dict[str, Any], stop: threading.Event) -> None:
    """Subscribe to every channel as it is advertised; count message data frames."""
    import websockets
    from websockets.typing import Subprotocol

    async def main() -> None:
        async with websockets.connect(
            url, subprotocols=[Subprotocol("foxglove.websocket.v1")], max_size=None
        ) as ws:
            sub = 0
            while not stop.is_set():
                try:
                    frame = await asyncio.wait_for(ws.recv(), 0.5)
                except TimeoutError:
                    continue
                if isinstance(frame, bytes):
                    seen["messages"] += 1
                    continue
                msg = json.loads(frame)
                if msg["op"] == "advertise":
                    subs = []
                    for channel in msg["channels"]:
                        sub += 1
                        subs.append({"id": sub, "channelId": channel["id"]})
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                elif msg["op"] == "status":
                    seen["statuses"].append(msg["message"])

    asyncio.run(main())


def run(live: bool, seconds: float, domain: int, tmp: Path, tag: str) -> None:
    log = tmp / f"{tag}.npz"
    port = free_port() if live else 0
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    params = ["mode:=realtime", "with_controller:=true", f"timing_log:={log}"]
    params.append(f"foxglove_port:={port}")
    argv = [sys.executable, "-m", "gripper_sim.ros.sim_node", "--ros-args", "--params-file"]
    argv.append(str(REPO / "config" / "gripper_sim.params.yaml"))
    for p in params:
        argv += ["-p", p]
    proc = subprocess.Popen(
        argv, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    assert proc.stdout is not None
    for line in proc.stdout:
        if "ready" in line:
            break
    drain = threading.Thread(target=proc.stdout.read, daemon=True)
    drain.start()
    seen: dict[str, Any] = {"messages": 0, "statuses": []}
    stop = threading.Event()
    watcher = None
    if live:
        watcher = threading.Thread(target=client, args=(f"ws://127.0.0.1:{port}", seen, stop))
        watcher.start()
    time.sleep(seconds)
    stop.set()
    if watcher is not None:
        watcher.join()
    proc.send_signal(signal.SIGINT)
    proc.wait()
    data = np.load(log)
    segments = np.split(data["starts"], data["gaps"]) if data["gaps"].size else [data["starts"]]
    st = period_stats(max(segments, key=len)[1000:], 1_000_000)
    print(
        f"{tag}: live view {'on ' if live else 'off'}  ticks {int(st['ticks'])}  "
        f"p50 {st['p50_ms']:.3f}  p99 {st['p99_ms']:.3f}  max {st['max_ms']:.2f} ms  "
        f"late {100 * st['late_fraction']:.2f} %  client {seen['messages']} messages, "
        f"statuses {seen['statuses'][:2]}  load {os.getloadavg()[0]:.1f}",
        flush=True,
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=15.0)
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--domain", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", "0")))
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            run(False, args.seconds, args.domain, Path(tmp), f"round {r + 1}")
            run(True, args.seconds, args.domain, Path(tmp), f"round {r + 1}")


if __name__ == "__main__":
    main()
