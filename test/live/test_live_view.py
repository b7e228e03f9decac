"""The live view: a Foxglove WebSocket server of the simulator's CDR messages.

A Foxglove WebSocket client (python `websockets`) on loopback offers one subprotocol
(`foxglove.websocket.v1` unless a test says otherwise: what Lichtblick and
@foxglove/ws-protocol's FoxgloveClient offer), reads the serverInfo and advertise
messages, subscribes to channels, collects the binary message-data frames (opcode 1:
subscription id uint32 LE, log time uint64 LE, payload) and records how the connection
closed (code, and whether a close frame came). Payloads are decoded with the rosbags
Jazzy typestore. The servers are `LiveView` in this process, `gripper-sim live` and a
real sim_node with `foxglove_port`. Every wait ends as soon as its condition holds
(generous timeouts); no assertion depends on how fast the machine is.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore
from signals import default_sigint

from gripper_sim.errors import InputError
from gripper_sim.live import wire
from gripper_sim.live.server import LiveView, message_definition
from gripper_sim.model.engine import Engine, simulate
from gripper_sim.model.params import JOINT_NAMES, GraspInputs
from gripper_sim.protocol import ticks as live
from gripper_sim.protocol.urdf import TIP_FRAMES, robot_description

REPO = Path(__file__).resolve().parents[2]
TIMEOUT = 120.0
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
CLI = "import sys; from gripper_sim.cli import main; sys.exit(main())"
REQUIRED = ["/joint_states", "/tf", "/hand/markers", "/contact/markers", "/object/pose"]
V1, SDK_V1 = "foxglove.websocket.v1", "foxglove.sdk.v1"


class FoxgloveClient:
    """A Foxglove WebSocket client in a thread of its own: subscribes to `topics` (all
    advertised channels if None) as they are advertised and keeps every message."""

    def __init__(self, url: str, topics: list[str] | None = None, subprotocol: str = V1) -> None:
        self.url = url
        self.topics = topics
        self.subprotocol = subprotocol
        self.accepted: str | None = None  # the subprotocol the server chose
        self.close_code: int | None = None  # as the client saw it (1006: no close frame)
        self.close_frame_received = False
        self.statuses: list[dict[str, Any]] = []
        self.server_info: dict[str, Any] = {}
        self.channels: dict[str, dict[str, Any]] = {}  # topic -> advertised channel
        self.messages: dict[str, list[tuple[int, bytes]]] = {}
        self.error: BaseException | None = None
        self.closed = threading.Event()
        self._lock = threading.Lock()
        self._stop: asyncio.Event | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            asyncio.run(self._main())
        except BaseException as exc:
            self.error = exc
        finally:
            self.closed.set()

    async def _main(self) -> None:
        import websockets

        self._loop = asyncio.get_running_loop()
        self._stop = asyncio.Event()
        async with websockets.connect(
            self.url, subprotocols=[self.subprotocol], max_size=None, close_timeout=5.0
        ) as ws:
            self.accepted = ws.subprotocol
            await self._read(ws)
        self.close_code = ws.close_code
        self.close_frame_received = ws.protocol.close_rcvd is not None

    async def _read(self, ws: Any) -> None:
        import websockets

        assert self._stop is not None
        by_sub: dict[int, str] = {}
        stopper = asyncio.ensure_future(self._stop.wait())
        while not self._stop.is_set():
            recv = asyncio.ensure_future(ws.recv())
            done, _ = await asyncio.wait({recv, stopper}, return_when=asyncio.FIRST_COMPLETED)
            if recv not in done:
                recv.cancel()
                break
            try:
                frame = recv.result()
            except websockets.ConnectionClosed:
                break
            if isinstance(frame, bytes):
                if frame[0] == 1:
                    sub, log_time = struct.unpack_from("<IQ", frame, 1)
                    with self._lock:
                        self.messages.setdefault(by_sub[sub], []).append((log_time, frame[13:]))
                continue
            msg = json.loads(frame)
            if msg["op"] == "serverInfo":
                self.server_info = msg
            elif msg["op"] == "status":
                self.statuses.append(msg)
            elif msg["op"] == "advertise":
                subs = []
                for channel in msg["channels"]:
                    self.channels[channel["topic"]] = channel
                    if self.topics is None or channel["topic"] in self.topics:
                        sub_id = len(by_sub) + 1
                        by_sub[sub_id] = channel["topic"]
                        subs.append({"id": sub_id, "channelId": channel["id"]})
                if subs:
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def got(self, topic: str) -> list[tuple[int, bytes]]:
        with self._lock:
            return list(self.messages.get(topic, []))

    def decoded(self, topic: str) -> list[Any]:
        typename = self.channels[topic]["schemaName"]
        return [TYPESTORE.deserialize_cdr(data, typename) for _, data in self.got(topic)]

    def wait_until(self, done: Callable[[], bool], what: str, timeout: float = TIMEOUT) -> None:
        deadline = time.monotonic() + timeout
        while not done():
            if self.error is not None:
                raise AssertionError(f"client failed: {self.error!r}")
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out after {timeout} s waiting for {what}")
            time.sleep(0.02)

    def close(self) -> None:
        if self._loop is not None and self._stop is not None and not self.closed.is_set():
            # the loop may have ended meanwhile (the server closed the connection first)
            with contextlib.suppress(RuntimeError):
                self._loop.call_soon_threadsafe(self._stop.set)
        self._thread.join(timeout=10.0)


@pytest.fixture
def clients() -> Iterator[list[FoxgloveClient]]:
    made: list[FoxgloveClient] = []
    yield made
    for client in made:
        client.close()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def ns_of(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def check_channels(client: FoxgloveClient, topics: list[str]) -> None:
    for topic in topics:
        channel = client.channels[topic]
        assert channel["encoding"] == "cdr", channel
        assert channel["schemaEncoding"] == "ros2msg", channel
        assert channel["schema"] == message_definition(channel["schemaName"]), topic
    names = {"/joint_states": "sensor_msgs/msg/JointState", "/tf": "tf2_msgs/msg/TFMessage"}
    for topic, name in names.items():
        if topic in topics:
            assert client.channels[topic]["schemaName"] == name


def check_tf(client: FoxgloveClient) -> None:
    """/tf carries the link frames (parents palm / link_A / link_B) and the object frame."""
    frames: dict[str, str] = {}
    for msg in client.decoded("/tf"):
        for tr in msg.transforms:
            frames[tr.child_frame_id] = tr.header.frame_id
            q = tr.transform.rotation
            assert abs(q.x**2 + q.y**2 + q.z**2 + q.w**2 - 1.0) < 1e-12
    assert frames == {
        "link_A": "palm",
        "link_B": "palm",
        "link_C": "link_A",
        "link_D": "link_B",
        "object": "palm",
    }


def check_joint_states(
    client: FoxgloveClient, trial_q: np.ndarray, start_ns: int
) -> tuple[list[int], int]:
    """Served /joint_states: each one of the trial starting at `start_ns` equals the
    simulate() row of its tick bit for bit. The stamps and the number of rows checked."""
    msgs = client.decoded("/joint_states")
    stamps = [ns_of(js.header.stamp) for js in msgs]
    checked = 0
    for ns, js in zip(stamps, msgs, strict=True):
        k, rest = divmod(ns - start_ns, 1_000_000)
        if 0 <= k < len(trial_q) and rest == 0:
            assert list(js.name) == ["joint_A", "joint_B", "joint_C", "joint_D"]
            assert np.array_equal(js.position, trial_q[k]), (k, js.position, trial_q[k])
            checked += 1
    return stamps, checked


# ---------------------------------------------------------------------- LiveView itself
def suffix_of(got: list[tuple[int, bytes]], sent: list[tuple[int, bytes]]) -> bool:
    """`got` is what a client that subscribed at some point must get of `sent`: the
    channel's last message at subscription, then everything after it (no gap, no repeat)."""
    return bool(got) and got == sent[len(sent) - len(got) :]


def tick_batch(inputs: GraspInputs, engine: Engine, k: int) -> list[live.LiveMessage]:
    return live.tick_messages(
        engine, inputs, (0, k * 1_000_000), bodies=range(5), markers_text=f"tick {k}"
    )


@pytest.mark.parametrize("subprotocol", [V1, SDK_V1])
def test_each_subprotocol_is_served(subprotocol: str, clients: list[FoxgloveClient]) -> None:
    """A client offering only `subprotocol` gets it: serverInfo, every channel advertised
    (cdr, ros2msg) and every message from its subscription on, bytes and log times
    unchanged; when it closes, the server answers with a close frame (1000)."""
    inputs = GraspInputs()
    engine = Engine(inputs)
    sent: dict[str, list[tuple[int, bytes]]] = {}
    with LiveView("127.0.0.1", 0) as view:
        first = tick_batch(inputs, engine, 1)[0]
        assert first[0] == "/joint_states"
        view.log(*first, 1_000_000)  # before any client: handed over on subscribing
        sent["/joint_states"] = [(1_000_000, first[2])]
        client = FoxgloveClient(view.url, subprotocol=subprotocol)
        clients.append(client)
        client.wait_until(lambda: view.subscribed, "the subscription")
        for k in range(2, 60):
            for topic, typename, data in tick_batch(inputs, engine, k):
                view.log(topic, typename, data, k * 1_000_000)
                sent.setdefault(topic, []).append((k * 1_000_000, data))
        client.wait_until(
            lambda: all(client.got(t)[-1:] == s[-1:] for t, s in sent.items()),
            "the last message of every channel",
        )
        assert client.accepted == subprotocol
        assert client.server_info["op"] == "serverInfo"
        assert client.server_info["name"] == "gripper_sim"
        assert set(client.channels) == set(sent)
        assert client.got("/joint_states") == sent["/joint_states"]  # all of them
        for topic, messages in sent.items():
            assert suffix_of(client.got(topic), messages), topic
        check_channels(client, list(sent))
        assert client.statuses == [] and view.dropped == 0
        client.close()
        assert client.error is None, client.error
        assert (client.close_code, client.close_frame_received) == (1000, True)


def test_server_close_sends_a_close_frame(clients: list[FoxgloveClient]) -> None:
    """close() ends every connection with a close frame (1001, going away)."""
    view = LiveView("127.0.0.1", 0)
    try:
        client = FoxgloveClient(view.url)
        clients.append(client)
        client.wait_until(lambda: bool(client.server_info), "serverInfo")
    finally:
        view.close()
    client.wait_until(client.closed.is_set, "the connection to end")
    assert client.error is None, client.error
    assert (client.close_code, client.close_frame_received) == (1001, True)


@pytest.mark.parametrize("offered", [["foxglove.websocket.v2"], []])
def test_other_subprotocols_are_refused(offered: list[str]) -> None:
    import websockets

    async def connect(url: str) -> None:
        async with websockets.connect(url, subprotocols=offered or None):
            pass

    with LiveView("127.0.0.1", 0) as view, pytest.raises(websockets.InvalidStatus) as exc:
        asyncio.run(connect(view.url))
    assert exc.value.response.status_code == 400


def test_late_subscriber_gets_the_latched_message_alone(clients: list[FoxgloveClient]) -> None:
    """A latched topic's last message goes to the client that subscribes, at once and at
    the newest log time; the clients there already do not get it again; an unlatched
    channel's last message keeps its own log time. (The server runs in its own process,
    fed in order: a client sees each channel's messages from some point on, no gap, no
    repeat; the waits make the point deterministic.)"""
    inputs = GraspInputs()
    engine = Engine(inputs)
    old = live.trial_messages(inputs, (0, 1))[-1]
    markers = live.trial_messages(inputs, (0, 5_000_000))[-1]
    newer = live.trial_messages(inputs, (0, 7_000_000))[-1]
    assert old[0] == markers[0] == "/hand/markers"
    sent = [(1, old[2]), (5_000_000, markers[2])]
    with LiveView("127.0.0.1", 0, latched=["/hand/markers"]) as view:
        view.log(*old, 1)
        view.log(*markers, 5_000_000)
        first = FoxgloveClient(view.url, ["/hand/markers", "/joint_states"])
        clients.append(first)
        first.wait_until(lambda: first.got("/hand/markers")[-1:] == sent[-1:], "the markers")
        assert suffix_of(first.got("/hand/markers"), sent)
        joints = tick_batch(inputs, engine, 6)[0]
        view.log(*joints, 6_000_000)
        first.wait_until(lambda: bool(first.got("/joint_states")), "the joint state")
        second = FoxgloveClient(view.url)  # the server has taken the joint state now
        clients.append(second)
        second.wait_until(
            lambda: bool(second.got("/hand/markers")) and bool(second.got("/joint_states")),
            "the last messages for the second client",
        )
        assert second.got("/hand/markers") == [(6_000_000, markers[2])]  # newest log time
        assert second.got("/joint_states") == [(6_000_000, joints[2])]
        view.log(*newer, 7_000_000)
        first.wait_until(
            lambda: first.got("/hand/markers")[-1:] == [(7_000_000, newer[2])], "the newer"
        )
        assert suffix_of(first.got("/hand/markers"), [*sent, (7_000_000, newer[2])])
        second.wait_until(lambda: len(second.got("/hand/markers")) == 2, "the newer markers")
        assert second.got("/hand/markers")[1] == (7_000_000, newer[2])
        decoded = first.decoded("/hand/markers")[-1]
        frames = {mk.header.frame_id for mk in decoded.markers}
        assert frames == {"palm", "link_A", "link_B", "link_C", "link_D", "object"}
        assert all(mk.frame_locked == (mk.header.frame_id != "palm") for mk in decoded.markers)


def test_a_full_queue_drops_the_oldest_unlatched_message() -> None:
    """A client's queue holds BACKLOG entries; beyond it the oldest that is not a frame
    of its own (serverInfo, advertise) nor a hand-over is dropped, and counted."""
    from gripper_sim.live import hub as server

    loop = asyncio.new_event_loop()
    try:
        client = server._Client(None, loop)  # type: ignore[arg-type]
        client.put((server._FRAME, 0, b"info", True))
        client.put((1, 0, b"latched", True))
        for k in range(server.BACKLOG + 3):
            client.put((2, k, b"x", False))
        assert client.dropped == 5  # 2 kept entries + BACKLOG + 3 puts, BACKLOG kept
        entries = list(client.queue)
        assert len(entries) == server.BACKLOG
        assert entries[:2] == [(server._FRAME, 0, b"info", True), (1, 0, b"latched", True)]
        assert [e[1] for e in entries[2:]] == list(range(5, server.BACKLOG + 3))
    finally:
        loop.close()


def test_a_starved_server_loses_only_what_it_reports(clients: list[FoxgloveClient]) -> None:
    """The server process stopped (SIGSTOP) while the simulator logs on: the pipe fills,
    records queue in the simulator's process, the oldest unlatched ones are dropped;
    after SIGCONT the client gets the latched message logged last, and the messages it
    received plus the drops reported to it in status warnings are exactly those sent."""
    import re

    from gripper_sim.live import server

    inputs = GraspInputs()
    joints = tick_batch(inputs, Engine(inputs), 1)[0]
    markers = live.trial_messages(inputs, (0, 1))[-1]
    with LiveView("127.0.0.1", 0, latched=["/hand/markers"]) as view:
        view.log(*joints, 0)
        view.log(*markers, 0)
        client = FoxgloveClient(view.url)
        clients.append(client)
        client.wait_until(lambda: bool(client.got("/hand/markers")), "the markers")
        client.wait_until(lambda: bool(client.got("/joint_states")), "a joint state")
        os.kill(view._proc.pid, signal.SIGSTOP)
        try:
            sent = 1 + 3 * server.PIPE_BACKLOG  # far more than the pipe and the queue hold
            for k in range(1, sent):
                view.log(*joints, k)
            view.log(*markers, sent)  # latched: never dropped
            assert view.dropped > 0
        finally:
            os.kill(view._proc.pid, signal.SIGCONT)
        client.wait_until(
            lambda: client.got("/hand/markers")[-1:] == [(sent, markers[2])], "the last markers"
        )

        def reported() -> int:
            return sum(int(re.match(r"\d+", st["message"])[0]) for st in client.statuses)  # type: ignore[index]

        client.wait_until(lambda: len(client.got("/joint_states")) + reported() == sent, "all")
        stamps = [t for t, _ in client.got("/joint_states")]
        assert stamps == sorted(set(stamps)) and stamps[-1] == sent - 1
        assert all(st["level"] == wire.STATUS_WARNING for st in client.statuses)
        client.wait_until(lambda: reported() == view.dropped, "the drop counts to agree")


def test_wire_requests() -> None:
    sub = wire.parse_request('{"op": "subscribe", "subscriptions": [{"id": 3, "channelId": 7}]}')
    assert sub == wire.Subscribe(((3, 7),))
    assert wire.parse_request('{"op": "unsubscribe", "subscriptionIds": [3]}') == (
        wire.Unsubscribe((3,))
    )
    assert wire.parse_request('{"op": "getParameters", "parameterNames": []}') is None
    for bad in ("[", "{}", '{"op": "subscribe"}', '{"op": "subscribe", "subscriptions": [{}]}'):
        with pytest.raises(wire.RequestError):
            wire.parse_request(bad)
    for n in (0, 125, 126, 65535, 65536):
        frame = wire.frame(bytes(n))
        assert frame[0] == 0x82 and len(frame) == n + (2 if n < 126 else 4 if n < 65536 else 10)


def test_bad_port_host_and_type() -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(InputError) as exc:
            LiveView("127.0.0.1", port)
        assert exc.value.field == "port" and "in use" in str(exc.value), exc.value
    for bad_port in (-1, 70000, True, 1.5):
        with pytest.raises(InputError) as exc:
            LiveView("127.0.0.1", bad_port)  # type: ignore[arg-type]
        assert exc.value.field == "port"
    for host in ("8.8.8.8", "0.0.0.0", "example.org", ""):
        with pytest.raises(InputError) as exc:
            LiveView(host, 0)
        assert exc.value.field == "host" and "loopback" in str(exc.value)
    with LiveView("::1", 0) as view:
        assert view.url == f"ws://[::1]:{view.port}"
        with pytest.raises(InputError, match="typename"):
            view.log("/x", "std_msgs/msg/NoSuchType", b"", 0)


# ---------------------------------------------------------------------- the CLI
def test_cli_live_serves_a_trial(clients: list[FoxgloveClient]) -> None:
    """`gripper-sim live` waits for a client, serves the grasp and prints its outcome,
    which is simulate()'s; every served joint state is simulate()'s row of its tick;
    every advertised channel carries data; Ctrl-C closes with a close frame (1001)."""
    argv = [sys.executable, "-c", CLI, "live", "--x", "0.05", "--y", "0.08"]
    argv += ["--port", "0", "--json", "--real-time-factor", "4"]
    proc = subprocess.Popen(
        argv, cwd=REPO, stdout=subprocess.PIPE, text=True, preexec_fn=default_sigint
    )
    try:
        assert proc.stdout is not None
        first = json.loads(proc.stdout.readline())
        assert first["url"] == f"ws://127.0.0.1:{first['port']}"
        client = FoxgloveClient(first["url"])
        clients.append(client)
        result = json.loads(proc.stdout.readline())  # after the trial
        end_ns = 1_000_000 * (1 + result["steps"])
        client.wait_until(  # the CLI's last message: every channel is advertised by now
            lambda: [t for t, _ in client.got("/contact/markers")[-1:]] == [end_ns],
            "the final /contact/markers",
        )
        client.wait_until(
            lambda: all(client.got(topic) for topic in client.channels),
            "data on every advertised channel",
        )
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=TIMEOUT) == 130
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    client.wait_until(client.closed.is_set, "the server to close")
    trial = simulate(GraspInputs(x_i=0.05, y_i=0.08))
    assert result["outcome"] == trial.outcome and result["reason"] == trial.reason
    assert result["time"] == trial.time and result["steps"] == trial.steps
    assert result["final"] == trial.final
    check_channels(client, REQUIRED)
    stamps, checked = check_joint_states(client, trial.q, 1_000_000)
    assert stamps == sorted(set(stamps)), "joint stamps must strictly increase"
    assert checked == len(stamps) > 10
    check_tf(client)
    assert client.got("/hand/markers") and client.got("/contact/markers")
    assert [int(m.data) for m in client.decoded("/trial_id")] == [1]
    poses = client.decoded("/object/pose")
    assert all(p.header.frame_id == "palm" for p in poses) and poses
    silent = [topic for topic in client.channels if not client.got(topic)]
    assert silent == [], f"advertised but never carried data: {silent}"
    assert not {"/grasp/phase", "/grasp/outcome", "/trial/status"} & set(client.channels)
    assert (client.close_code, client.close_frame_received) == (1001, True)


def check_late_scene(client: FoxgloveClient, inputs: GraspInputs, q: Any, pose: Any) -> None:
    """The /tf a late client got is the frame tree at joint angles `q` and object pose
    `pose` (unless they are None), and every marker it got (/hand/markers,
    /contact/markers) has a frame that resolves through that /tf to palm (frame-locked,
    or palm itself)."""
    from foxglove_checks import FrameTree

    from gripper_sim.protocol import scene

    tf = client.decoded("/tf")
    tree = FrameTree(tf)
    latest = max(ns_of(tr.header.stamp) for msg in tf for tr in msg.transforms)
    expected = []
    if q is not None and pose is not None:
        expected = [*scene.link_transforms(inputs.P, inputs.L_L, q), scene.object_transform(pose)]
    for child, parent, x, y, yaw in expected:
        tr = tree.at(child, latest)
        assert tr is not None and tr.parent == parent, child
        assert (tr.x, tr.y) == pytest.approx((x, y), abs=1e-12), child
        assert 2.0 * np.arctan2(tr.qz, tr.qw) == pytest.approx(
            np.arctan2(np.sin(yaw), np.cos(yaw)), abs=1e-9
        ), child
    placed = 0
    for topic in ("/hand/markers", "/contact/markers"):
        for marker in client.decoded(topic)[-1].markers:
            frame = marker.header.frame_id
            assert frame == "palm" or marker.frame_locked, (topic, marker.ns)
            assert tree.chain(frame, latest) is not None, (topic, marker.ns, frame)
            placed += 1
    assert placed == len(scene.hand_marker_specs()) + 6, placed


def check_late_frames(client: FoxgloveClient, inputs: GraspInputs) -> None:
    """A late client got the hand's latched frames: /robot_description, the URDF of
    `inputs` whose revolute joints are the hand's (joint_A..joint_D, those of
    /joint_states) and whose fixed joints end at the fingertips, and /tf_static, those
    fingertip frames on their upper links, L_U along them."""
    check_channels(client, ["/robot_description", "/tf_static"])
    assert client.channels["/robot_description"]["schemaName"] == "std_msgs/msg/String"
    assert client.channels["/tf_static"]["schemaName"] == "tf2_msgs/msg/TFMessage"
    (description,) = client.decoded("/robot_description")
    assert description.data == robot_description(inputs)
    joints = {j.get("name"): j for j in ET.fromstring(description.data).iter("joint")}
    revolute = [name for name, j in joints.items() if j.get("type") == "revolute"]
    assert revolute == list(JOINT_NAMES)
    tips = [j.find("child").get("link") for j in joints.values() if j.get("type") == "fixed"]
    assert tips == list(TIP_FRAMES)
    (static,) = client.decoded("/tf_static")
    frames = {
        tr.child_frame_id: (tr.header.frame_id, tr.transform.translation.x)
        for tr in static.transforms
    }
    assert frames == {"link_C_tip": ("link_C", inputs.L_U), "link_D_tip": ("link_D", inputs.L_U)}


def test_cli_late_joiner_gets_the_last_state(clients: list[FoxgloveClient]) -> None:
    """A client that connects after the trial gets /trial_id, the frame tree of the
    final state (/tf), /hand/markers, the final /contact/markers and /joint_limits, the
    hand's URDF and fingertip frames (/robot_description, /tf_static), and can place
    every marker; Ctrl-C then closes it with a close frame (1001)."""
    argv = [sys.executable, "-c", CLI, "live", "--x", "0.05", "--y", "0.08", "--no-wait"]
    argv += ["--port", "0", "--json", "--real-time-factor", "8"]
    proc = subprocess.Popen(
        argv, cwd=REPO, stdout=subprocess.PIPE, text=True, preexec_fn=default_sigint
    )
    try:
        assert proc.stdout is not None
        first = json.loads(proc.stdout.readline())
        result = json.loads(proc.stdout.readline())  # the trial is over
        client = FoxgloveClient(first["url"])
        clients.append(client)
        scene_topics = ["/trial_id", "/tf", "/hand/markers", "/contact/markers", "/joint_limits"]
        scene_topics += ["/robot_description", "/tf_static"]
        client.wait_until(
            lambda: all(client.got(topic) for topic in scene_topics), "the latched scene"
        )
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=TIMEOUT) == 130
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    client.wait_until(client.closed.is_set, "the server to close")
    assert (client.close_code, client.close_frame_received) == (1001, True)
    inputs = GraspInputs(x_i=0.05, y_i=0.08)
    trial = simulate(inputs)
    assert result["final"] == trial.final
    assert [int(m.data) for m in client.decoded("/trial_id")] == [1]
    final = trial.final
    check_late_scene(client, inputs, trial.q[-1], (final["x"], final["y"], final["theta"]))
    check_late_frames(client, inputs)
    end_ns = 1_000_000 * (1 + trial.steps)
    for topic in scene_topics:  # each one message: the last, handed over at the newest time
        assert [t for t, _ in client.got(topic)] == [end_ns], topic
    (limits,) = client.decoded("/joint_limits")
    assert list(limits.effort) == list(inputs.torque_limits)


@pytest.mark.parametrize(
    ("flag", "value", "field"),
    [
        ("--port", "70000", "--port"),
        ("--host", "192.0.2.1", "--host"),
        ("--real-time-factor", "0", "--real-time-factor"),
        ("--marker-rate", "-1", "--marker-rate"),
        ("--out", "results/x", "--out"),  # simulate's output flag: live writes nothing
    ],
)
def test_cli_bad_input_is_one_line(flag: str, value: str, field: str) -> None:
    argv = [sys.executable, "-c", CLI, "live", flag, value, "--no-wait"]
    done = subprocess.run(argv, cwd=REPO, capture_output=True, text=True, timeout=TIMEOUT)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and f"{field} = " in lines[0], done.stderr
    assert done.stdout == ""


def test_cli_port_in_use() -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = str(taken.getsockname()[1])
        argv = [sys.executable, "-c", CLI, "live", "--port", port, "--no-wait"]
        done = subprocess.run(argv, cwd=REPO, capture_output=True, text=True, timeout=TIMEOUT)
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1 and f"--port = {port}" in done.stderr, done.stderr


# ---------------------------------------------------------------------- sim_node
@pytest.mark.ros
def test_sim_node_serves_a_lockstep_grasp(tmp_path: Path, clients: list[FoxgloveClient]) -> None:
    """sim_node with foxglove_port (lockstep, with grasp_controller): the grasp still
    equals simulate() (outcome and every served joint state); /tf and the scene are
    served; every advertised channel carries data (/joint_commands too); a client that
    connects after the grasp gets the latched topics (the URDF naming the hand's joints
    and the fingertip frames among them) and the scene, and can place every marker."""
    from ros_helpers.graph import NodeProcs, Probe, domain

    from gripper_sim.ros.client import GraspClient

    port = free_port()
    procs = NodeProcs(tmp_path, domain(83))
    probe = Probe(procs.domain_id, "live_probe")
    try:
        sim = procs.node("sim_node", "mode:=lockstep", f"foxglove_port:={port}")
        procs.node("grasp_controller")
        probe.spin_until(
            lambda: (
                probe.node.count_publishers("/grasp/outcome") > 0
                and probe.node.count_publishers("/joint_states") > 0
                and probe.node.count_subscribers("/joint_states") > 0
                and f"live view: ws://127.0.0.1:{port}" in procs.output(sim)
            ),
            TIMEOUT,
            "sim_node (with its live view) and grasp_controller",
        )
        client = FoxgloveClient(f"ws://127.0.0.1:{port}")
        clients.append(client)
        client.wait_until(lambda: all(t in client.channels for t in REQUIRED), "the channels")
        client.wait_until(lambda: bool(client.got("/hand/markers")), "the hand markers")
        result = GraspClient(probe.node, executor=probe.executor).grasp_at(
            0.0, 0.12, timeout=TIMEOUT
        )
        client.wait_until(lambda: bool(client.got("/grasp/outcome")), "the outcome")
        trial = simulate(GraspInputs(x_i=0.0, y_i=0.12))
        assert (result.outcome, result.time, result.steps) == (
            trial.outcome,
            trial.time,
            trial.steps,
        )
        status = {
            kv.key: kv.value for kv in client.decoded("/trial/status")[-1].values
        }  # the latest: the ended trial
        assert int(status["trial_id"]) == result.trial_id
        start_ns = int(status["trial_start_ns"])
        stamps, checked = check_joint_states(client, trial.q, start_ns)
        # lockstep publishes an unanswered state again with its stamp: never decreasing
        assert stamps == sorted(stamps) and checked > 10
        check_channels(client, REQUIRED)
        check_tf(client)
        outcome = client.decoded("/grasp/outcome")[-1]
        assert outcome.message == trial.outcome

        silent = [topic for topic in client.channels if not client.got(topic)]
        assert silent == [], f"advertised but never carried data: {silent}"
        assert client.got("/joint_commands"), "the controller's commands are served"

        latched = ["/trial_id", "/trial/status", "/grasp/phase", "/grasp/outcome"]
        latched += ["/robot_description", "/tf_static"]  # published before the client came
        scene_topics = ["/tf", "/hand/markers", "/contact/markers", "/joint_limits"]
        late = FoxgloveClient(f"ws://127.0.0.1:{port}", latched + scene_topics)
        clients.append(late)
        late.wait_until(
            lambda: all(late.got(topic) for topic in latched + scene_topics),
            "the latched topics and the scene for a late client",
        )
        assert late.got("/hand/markers")[0][1] == client.got("/hand/markers")[-1][1]
        assert late.decoded("/grasp/outcome")[0].message == trial.outcome
        early_tf = {data for _, data in client.got("/tf")}
        assert late.got("/tf")[0][1] in early_tf  # a state the sim served, not a made-up one
        check_late_scene(late, GraspInputs(x_i=0.0, y_i=0.12), None, None)
        check_late_frames(late, GraspInputs(x_i=0.0, y_i=0.12))
        assert procs.stop(sim, signal.SIGINT) == 0, procs.output(sim)
    finally:
        procs.close()
        probe.close()


@pytest.mark.ros
@pytest.mark.parametrize(
    ("override", "field"),
    [("foxglove_port:=70000", "foxglove_port"), ("foxglove_host:=192.0.2.1", "foxglove_host")],
)
def test_sim_node_bad_foxglove_parameter(tmp_path: Path, override: str, field: str) -> None:
    from ros_helpers.graph import NodeProcs, domain

    procs = NodeProcs(tmp_path, domain(84))
    try:
        proc = procs.node("sim_node", f"foxglove_port:={free_port()}", override)
        assert procs.wait(proc) == 2, procs.output(proc)
        lines = [ln for ln in procs.output(proc).splitlines() if ln.strip()]
        assert len(lines) == 1 and field in lines[0], lines
    finally:
        procs.close()


@pytest.mark.ros
def test_sim_node_port_in_use(tmp_path: Path) -> None:
    from ros_helpers.graph import NodeProcs, domain

    procs = NodeProcs(tmp_path, domain(85))
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        try:
            proc = procs.node("sim_node", f"foxglove_port:={port}")
            assert procs.wait(proc) == 2, procs.output(proc)
            out = procs.output(proc)
            assert f"invalid parameter foxglove_port = {port}" in out and "in use" in out, out
            assert "Traceback" not in out
        finally:
            procs.close()
