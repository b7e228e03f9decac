"""A Foxglove WebSocket server (foxglove-sdk) that serves ROS 2 CDR messages live.

`LiveView(host, port)` starts the server on a loopback address (port 0: any free port;
`port` is the one bound) in a foxglove `Context` of its own, so several live views in one
process never share channels. `log(topic, typename, data, log_time_ns)` sends the CDR
bytes of one message; each (topic, typename) gets a channel on first use (message
encoding `cdr`, schema encoding `ros2msg`, schema = the full message definition with its
dependencies as rosbags writes it into bags), so Foxglove decodes them like a bag.

Latching: for the topics named in `latched` the last message is kept and sent again,
from a worker thread, whenever a client subscribes to that channel (foxglove's
`on_subscribe`), so a client that connects late still gets the hand markers, the trial
status and the phases. The server cannot address one client, so the subscribers already
there receive it once more (the same content, stamped with the newest log time seen so
that no client's clock goes back).

Only loopback addresses are accepted: the server has no authentication (view it from
another machine through an SSH tunnel). Nothing here imports rclpy.
"""

from __future__ import annotations

import ipaddress
import queue
import threading
import time
from collections.abc import Iterable
from functools import lru_cache
from typing import Any

import foxglove
from foxglove import Channel, Context, Schema
from foxglove.websocket import ChannelView, Client, ServerListener, WebSocketServer

from ..bags.writer import definition
from ..errors import InputError
from ..protocol.ticks import LATCHED_TOPICS, TICK_TOPICS, TYPES

__all__ = ["LiveView", "open_live_view", "message_definition", "check_host", "check_port"]

MESSAGE_ENCODING = "cdr"
SCHEMA_ENCODING = "ros2msg"
#: WebSocket subprotocol the server speaks (foxglove.websocket.v1 is refused).
SUBPROTOCOL = "foxglove.sdk.v1"
#: A latched message is re-sent this long after the subscription (see _resend_loop).
RESEND_DELAY_S = 0.05
_LOOPBACK_NAMES = ("localhost",)


@lru_cache(maxsize=64)
def message_definition(typename: str) -> str:
    """Full ros2msg definition of `typename` (e.g. sensor_msgs/msg/JointState) with its
    dependencies, as rosbags generates it for bags (InputError if the type is unknown)."""
    try:
        return definition(typename)[0]
    except Exception as exc:  # rosbags raises its own TypesysError (and KeyError)
        raise InputError(
            "typename", typename, f"is not a ROS 2 Jazzy message type ({exc})"
        ) from None


def check_host(host: str) -> str:
    """`host` if it is a loopback address (127.0.0.0/8, ::1) or `localhost`; else
    InputError: the server has no authentication, so it never listens on a network."""
    if host in _LOOPBACK_NAMES:
        return host
    try:
        address = ipaddress.ip_address(host)
    except ValueError:
        raise InputError(
            "host", host, "must be a loopback IP address such as 127.0.0.1 or ::1, or localhost"
        ) from None
    if not address.is_loopback:
        raise InputError(
            "host",
            host,
            "must be a loopback address (127.0.0.1, ::1, localhost): the live view has no "
            "authentication; reach it from another machine through an SSH tunnel",
        )
    return host


def check_port(port: object) -> int:
    """`port` as an int if it is 0 (any free port) or 1..65535; else InputError."""
    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
        raise InputError("port", port, "must be an integer 1..65535 (0: any free port)")
    return port


class _Listener(ServerListener):
    """foxglove ServerListener: counts subscriptions and queues latched re-sends."""

    def __init__(self, view: LiveView) -> None:
        self._view = view

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        self._view._subscribed(channel.id, +1)

    def on_unsubscribe(self, client: Client, channel: ChannelView) -> None:
        self._view._subscribed(channel.id, -1)


class LiveView:
    """A live Foxglove WebSocket server of ROS 2 CDR channels (see the module docstring)."""

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 0,
        *,
        latched: Iterable[str] = (),
        name: str = "gripper_sim",
    ) -> None:
        self.host = check_host(host)
        check_port(port)
        self._latched = frozenset(latched)
        self._context = Context()
        self._channels: dict[tuple[str, str], Channel] = {}
        self._lock = threading.Lock()
        self._last: dict[int, bytes] = {}  # channel id -> last message of a latched topic
        self._subscriptions = 0
        self._log_time = 0
        self._resend: queue.SimpleQueue[int | None] = queue.SimpleQueue()
        try:
            self._server: WebSocketServer = foxglove.start_server(
                name=name,
                host=self.host,
                port=port,
                server_listener=_Listener(self),
                context=self._context,
            )
        except RuntimeError as exc:  # FoxgloveError: "Failed to bind port: ..."
            reason = str(exc).split(": ", 1)[-1]
            raise InputError(
                "port", port, f"cannot serve on {host}:{port} ({reason}); choose a free port"
            ) from None
        self.port = int(self._server.port)
        self._worker = threading.Thread(target=self._resend_loop, name="live_view", daemon=True)
        self._worker.start()
        self._closed = False

    @property
    def url(self) -> str:
        """ws:// URL for Foxglove's "Open connection -> Foxglove WebSocket"."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"ws://{host}:{self.port}"

    @property
    def watched(self) -> bool:
        """True while at least one client subscribes to at least one channel."""
        return self._subscriptions > 0

    def channel(self, topic: str, typename: str) -> Channel:
        """The channel of (topic, typename), created (and advertised) on first use."""
        key = (topic, typename)
        found = self._channels.get(key)
        if found is not None:
            return found
        schema = Schema(
            name=typename, encoding=SCHEMA_ENCODING, data=message_definition(typename).encode()
        )
        with self._lock:
            found = self._channels.get(key)
            if found is None:
                found = Channel(
                    topic, schema=schema, message_encoding=MESSAGE_ENCODING, context=self._context
                )
                self._channels[key] = found
        return found

    def log(self, topic: str, typename: str, data: bytes, log_time_ns: int) -> None:
        """Send one message (CDR bytes) on `topic`; kept for late subscribers if latched."""
        channel = self.channel(topic, typename)
        if log_time_ns > self._log_time:
            self._log_time = log_time_ns
        if topic in self._latched:
            self._last[channel.id()] = data
        channel.log(data, log_time=log_time_ns)

    def close(self) -> None:
        """Stop the server and the re-send thread (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self._resend.put(None)
        self._worker.join(timeout=2.0)
        self._server.stop()
        for channel in self._channels.values():
            channel.close()

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # ------------------------------------------------------------------ internals
    def _subscribed(self, channel_id: int, change: int) -> None:
        """From the server's thread: count the subscription; queue a latched re-send
        (logging from inside the server's callback could wait on its own locks)."""
        with self._lock:
            self._subscriptions = max(0, self._subscriptions + change)
        if change > 0 and channel_id in self._last:
            self._resend.put(channel_id)

    def _resend_loop(self) -> None:
        by_id = {}
        while (channel_id := self._resend.get()) is not None:
            # the server calls on_subscribe before the subscription takes effect for
            # log(): a message sent at once can miss the new subscriber
            time.sleep(RESEND_DELAY_S)
            if channel_id not in by_id:
                by_id = {c.id(): c for c in list(self._channels.values())}
            data = self._last.get(channel_id)
            channel = by_id.get(channel_id)
            if data is not None and channel is not None:
                channel.log(data, log_time=self._log_time)


def open_live_view(host: str, port: int, *, name: str = "gripper_sim") -> LiveView:
    """A LiveView with the simulator's latched topics, every TICK_TOPICS and
    LATCHED_TOPICS channel advertised at once (a client that subscribes on connecting
    then gets their first message, e.g. the outcome, as it is sent)."""
    view = LiveView(host, port, latched=LATCHED_TOPICS, name=name)
    try:
        for topic in (*TICK_TOPICS, *LATCHED_TOPICS):
            view.channel(topic, TYPES[topic])
    except BaseException:
        view.close()
        raise
    return view
