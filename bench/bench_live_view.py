"""Benchmark of the live view's cost per tick (what sim_node adds with `foxglove_port`).

Run: .venv/bin/python bench/bench_live_view.py [--repeat N]

Replays one reference grasp (0, 0.12) m, 1628 ticks, through the engine with the drive,
and times, per tick, what sim_node's live path does on top of its own publishing
(`live_messages.tick_messages` with every contact body and markers every 33rd tick, then
`LiveView.log` of each message):
* build: tick_messages only (CDR packing of ~15 messages, /tf included);
* build + log, no client: the channels exist but nobody subscribes (sim_node skips both
  while no client subscribes; this is the server-side cost of an idle channel);
* build + log, one client: a WebSocket client in another process (offering only the
  subprotocol --subprotocol, foxglove.websocket.v1 by default) subscribed to every
  channel, counting what it receives.
Prints the median over N replays of the mean time per tick (us), the messages the
client got and what the server dropped for it. With --paced the replays with the client
run at real time instead (one tick per dt, paced as sim_node paces its loop) and the
tick periods are printed too (p50/p99/max, late = more than 1.5 dt after the previous
tick). Timings are noisy on shared machines.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import textwrap
import time

from gripper_sim.live.pacing import TickLog, period_stats, sleep_until
from gripper_sim.live.server import LiveView, open_live_view
from gripper_sim.model.engine import Drive, Engine
from gripper_sim.model.params import GraspInputs
from gripper_sim.protocol import messages as m
from gripper_sim.protocol import ticks as live

CLIENT = textwrap.dedent(
    """
    import asyncio, json, sys, websockets
    async def main(url):
        async with websockets.connect(url, subprotocols=[sys.argv[3]], max_size=None,
                                      close_timeout=0.5) as ws:
            chans = []
            deadline = asyncio.get_running_loop().time() + 5.0
            while len(chans) < int(sys.argv[2]):
                msg = json.loads(await asyncio.wait_for(ws.recv(), 10))
                if msg["op"] == "advertise":
                    chans += [c["id"] for c in msg["channels"]]
            subs = [{"id": k, "channelId": c} for k, c in enumerate(chans)]
            await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
            print("subscribed", flush=True)
            n = 0
            try:
                while True:
                    data = await asyncio.wait_for(ws.recv(), 2.0)
                    n += isinstance(data, bytes)
            except (asyncio.TimeoutError, websockets.ConnectionClosed):
                pass
            print(n, flush=True)
    asyncio.run(main(sys.argv[1]))
    """
)


def states(inputs: GraspInputs) -> list[Engine]:
    """Engines at every state of one grasp (copies), as the sim steps them."""
    import copy

    engine = Engine(inputs)
    engine.reset()
    drive = Drive(inputs)
    out = [copy.deepcopy(engine)]
    while True:
        cmd = drive.update(engine.q, engine.effort)
        if drive.motors_off:
            return out
        engine.step(cmd)
        out.append(copy.deepcopy(engine))


def replay(
    engines: list[Engine], inputs: GraspInputs, view: LiveView | None, log: TickLog | None = None
) -> float:
    """Mean seconds per tick of building (and logging, if `view`) every tick; with `log`
    one tick per dt of wall time, each tick's start recorded in `log`."""
    bodies = range(5)
    period = round(inputs.dt * 1e9)
    deadline = time.perf_counter_ns()
    busy = 0
    t0 = time.perf_counter()
    for k, engine in enumerate(engines):
        if log is not None:
            deadline += period
            sleep_until(deadline)
            start = time.perf_counter_ns()
            log.add(start)
        ns = (k + 1) * 1_000_000
        t = m.split_ns(ns)
        text = "finger 1: lower, finger 2: lower  |  CONTACT none" if k % 33 == 0 else None
        msgs = live.tick_messages(engine, inputs, t, bodies=bodies, markers_text=text)
        if view is not None:
            for topic, typename, data in msgs:
                view.log(topic, typename, data, ns)
        if log is not None:
            busy += time.perf_counter_ns() - start
    if log is not None:
        log.gap()
        return busy * 1e-9 / len(engines)
    return (time.perf_counter() - t0) / len(engines)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=7)
    p.add_argument("--subprotocol", default="foxglove.websocket.v1")
    p.add_argument("--paced", action="store_true", help="the client's replays at real time")
    args = p.parse_args()
    inputs = GraspInputs()
    engines = states(inputs)
    replay(engines[:50], inputs, None)  # warm (numba, layouts)
    view = open_live_view("127.0.0.1", 0)
    try:
        build = statistics.median(replay(engines, inputs, None) for _ in range(args.repeat))
        idle = statistics.median(replay(engines, inputs, view) for _ in range(args.repeat))
        channels = view.channels  # every channel of the replay exists now
        client = subprocess.Popen(
            [sys.executable, "-c", CLIENT, view.url, str(channels), args.subprotocol],
            stdout=subprocess.PIPE,
            text=True,
        )
        assert client.stdout is not None
        client.stdout.readline()  # subscribed
        while not view.subscribed:
            time.sleep(0.01)
        ticks = TickLog() if args.paced else None
        cpu0 = time.process_time()
        watched = statistics.median(
            replay(engines, inputs, view, ticks) for _ in range(args.repeat)
        )
        cpu = (time.process_time() - cpu0) / (len(engines) * args.repeat)
        received = int(client.stdout.readline())
        client.wait(timeout=30)
        dropped = view.dropped
    finally:
        view.close()
    n = len(engines)
    print(f"{n} ticks per replay, median of {args.repeat} replays, per tick:")
    print(f"  build (tick_messages)          {build * 1e6:7.1f} us")
    print(f"  build + log, no client         {idle * 1e6:7.1f} us")
    print(f"  build + log, one client        {watched * 1e6:7.1f} us")
    print(f"  CPU of this process per tick, one client (all threads) {cpu * 1e6:7.1f} us")
    per_tick = received / (n * args.repeat)
    print(f"  client ({args.subprotocol}) received {received} messages ({per_tick:.1f} per tick)")
    print(f"  dropped by the server for the client: {dropped}")
    if ticks is not None:
        stats = [period_stats(seg, round(inputs.dt * 1e9)) for seg in ticks.segments()]
        p99 = statistics.median(s["p99_ms"] for s in stats)
        late = sum(s["late"] for s in stats) / sum(s["ticks"] for s in stats)
        worst = max(s["max_ms"] for s in stats)
        print(f"  paced: tick period p99 {p99:.3f} ms (median of replays), max {worst:.2f} ms,")
        print(f"  late {100 * late:.2f} % of ticks; the 'one client' line is the work per tick")


if __name__ == "__main__":
    main()
