"""The Foxglove WebSocket server itself, run in a process of its own (`hub_process`).

`Hub(host, port)` serves Foxglove's WebSocket protocol v1 under both of its subprotocol
names (`wire.SUBPROTOCOLS`: `foxglove.sdk.v1` and `foxglove.websocket.v1`, so Foxglove,
Lichtblick and @foxglove/ws-protocol's FoxgloveClient all connect) from an asyncio loop
in a thread (`websockets`), on a loopback address (port 0: any free port; `port` is the
one bound). `log(topic, typename, data, log_time_ns)` sends the CDR bytes of one
message; each (topic, typename) gets a channel, advertised to every client when its
first message is logged (so no channel is advertised that carries nothing), with
message encoding `cdr`, schema encoding `ros2msg` and the full message definition with
its dependencies as rosbags writes it into bags, so Foxglove decodes the messages like
a bag's.

Late subscribers: the last message of every channel is kept, and a client that
subscribes to a channel gets it at once, ahead of anything newer on that channel and from
nobody else (the subscription and the hand-over happen under the lock `log` takes), so
a subscription never misses a channel's only message. For the topics named in `latched`
(the scene and the trial: they describe the present) it is handed over with the newest
log time seen, as a ROS bridge hands over a transient-local message when it gets it, so
no client's clock goes back; any other channel's last message keeps its own log time,
so nothing is shown at a time it did not happen.

Each client has a queue of at most BACKLOG messages; when a client cannot keep up the
oldest message that is not a hand-over is dropped, counted (`dropped`) and reported to
that client in a `status` warning. `close()` ends every connection with a close frame
(1001), and a client's close frame is answered (1000). `on_event` (if given) is called
with {"subscriptions": n} whenever the number of subscriptions changes, and with
{"dropped": n} (the total so far) whenever a client's messages were dropped.

Only loopback addresses are accepted: the server has no authentication (view it from
another machine through an SSH tunnel). Nothing here imports rclpy.
"""

from __future__ import annotations

import asyncio
import contextlib
import ipaddress
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable
from functools import lru_cache
from typing import Any

from rosbags.typesys import TypesysError
from websockets.asyncio.server import Server, ServerConnection, serve
from websockets.exceptions import ConnectionClosed
from websockets.protocol import State
from websockets.typing import Subprotocol

from ..bags.writer import definition
from ..errors import InputError
from . import wire

__all__ = [
    "Hub",
    "message_definition",
    "check_host",
    "check_port",
    "BACKLOG",
    "WRITE_BATCH",
    "CLOSE_TIMEOUT_S",
]

#: Messages queued per client at most; beyond it the oldest unlatched one is dropped.
BACKLOG = 4096
#: Messages framed per socket write (about 0.1 ms of framing between two writes).
WRITE_BATCH = 64
#: A client that does not answer the server's close frame is cut off after this long
#: (only at shutdown; nothing served depends on it).
CLOSE_TIMEOUT_S = 2.0
_LOOPBACK_NAMES = ("localhost",)
#: Marks a queue entry that is a whole frame already (serverInfo, advertise, status).
_FRAME = -1


@lru_cache(maxsize=64)
def message_definition(typename: str) -> str:
    """Full ros2msg definition of `typename` (e.g. sensor_msgs/msg/JointState) with its
    dependencies, as rosbags generates it for bags (InputError if the type is unknown)."""
    try:
        return definition(typename)[0]
    except (TypesysError, KeyError) as exc:  # unknown type; KeyError: a dependency missing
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


# A queued entry: (subscription id or _FRAME, log time ns, payload or frame, latched).
_Entry = tuple[int, int, bytes, bool]


class _Client:
    """One connection: its subscriptions and its queue (guarded by the view's lock)."""

    def __init__(self, ws: ServerConnection, loop: asyncio.AbstractEventLoop) -> None:
        self.ws = ws
        self.loop = loop
        self.subscriptions: dict[int, int] = {}  # subscription id -> channel id
        self.queue: deque[_Entry] = deque()
        self.dropped = 0  # since the last status warning
        self.wake = asyncio.Event()
        self.woken = False  # a wake-up is scheduled

    def put(self, entry: _Entry) -> None:
        """Queue one entry, dropping the oldest unlatched message when full (lock held)."""
        queue = self.queue
        if len(queue) >= BACKLOG:
            for k, (sub, _, _, keep) in enumerate(queue):
                if sub != _FRAME and not keep:
                    del queue[k]
                    self.dropped += 1
                    break
        queue.append(entry)
        if not self.woken:
            self.woken = True
            self.loop.call_soon_threadsafe(self.wake.set)


class Hub:
    """A live Foxglove WebSocket server of ROS 2 CDR channels (see the module docstring)."""

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 0,
        *,
        latched: Iterable[str] = (),
        name: str = "gripper_sim",
        on_event: Callable[[dict[str, int]], None] | None = None,
    ) -> None:
        self.host = check_host(host)
        self._on_event = on_event
        check_port(port)
        self.name = name
        self._latched = frozenset(latched)
        self._lock = threading.Lock()
        self._channels: dict[tuple[str, str], wire.ChannelInfo] = {}
        self._by_id: dict[int, wire.ChannelInfo] = {}
        self._subscribers: dict[int, dict[_Client, int]] = {}  # channel id -> client: sub
        self._last: dict[int, tuple[int, bytes]] = {}  # channel id -> last (log time, data)
        self._clients: list[_Client] = []
        self._log_time = 0
        self._dropped_total = 0
        self._session = str(time.time_ns())
        self._closed = False
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._loop.run_forever, name="live_view")
        self._thread.daemon = True
        self._thread.start()
        try:
            self._server: Server = asyncio.run_coroutine_threadsafe(
                self._start(port), self._loop
            ).result()
        except OSError as exc:
            self._stop_loop()
            reason = exc.strerror or str(exc)
            raise InputError(
                "port", port, f"cannot serve on {host}:{port} ({reason}); choose a free port"
            ) from None
        except BaseException:
            self._stop_loop()
            raise
        self.port = int(self._server.sockets[0].getsockname()[1])

    @property
    def url(self) -> str:
        """ws:// URL for Foxglove's "Open connection -> Foxglove WebSocket"."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"ws://{host}:{self.port}"

    @property
    def subscribed(self) -> bool:
        """True while at least one client subscribes to at least one channel."""
        with self._lock:
            return any(c.subscriptions for c in self._clients)

    @property
    def dropped(self) -> int:
        """Messages dropped so far because a client could not keep up (all clients; not
        those `report_dropped` reports)."""
        with self._lock:
            return self._dropped_total + sum(c.dropped for c in self._clients)

    def channel(self, topic: str, typename: str) -> wire.ChannelInfo:
        """The channel of (topic, typename), created and advertised on first use."""
        key = (topic, typename)
        found = self._channels.get(key)
        if found is not None:
            return found
        schema = message_definition(typename)
        with self._lock:
            found = self._channels.get(key)
            if found is None:
                found = wire.ChannelInfo(len(self._channels) + 1, topic, typename, schema)
                self._channels[key] = found
                self._by_id[found.id] = found
                self._subscribers[found.id] = {}
                frame = wire.advertise([found])
                for client in self._clients:
                    client.put((_FRAME, 0, frame, True))
        return found

    def log(self, topic: str, typename: str, data: bytes, log_time_ns: int) -> None:
        """Send one message (CDR bytes) on `topic` (kept as the channel's last message)."""
        channel = self.channel(topic, typename)
        with self._lock:
            if log_time_ns > self._log_time:
                self._log_time = log_time_ns
            self._last[channel.id] = (log_time_ns, data)
            for client, sub in self._subscribers[channel.id].items():
                client.put((sub, log_time_ns, data, False))

    def close(self) -> None:
        """Close every connection with a close frame and stop the server (idempotent)."""
        if self._closed:
            return
        self._closed = True
        with contextlib.suppress(RuntimeError):  # the loop is gone already
            asyncio.run_coroutine_threadsafe(self._shutdown(), self._loop).result()
        self._stop_loop()

    def report_dropped(self, count: int) -> None:
        """`count` messages were lost before they reached the hub: tell every client."""
        with self._lock:
            for client in self._clients:
                text = f"{count} messages dropped before the server: it did not keep up"
                client.put((_FRAME, 0, wire.status(wire.STATUS_WARNING, text), True))

    def __enter__(self) -> Hub:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # ------------------------------------------------------------------ loop thread
    async def _start(self, port: int) -> Server:
        return await serve(
            self._serve_client,
            self.host,
            port,
            subprotocols=[Subprotocol(name) for name in wire.SUBPROTOCOLS],
            compression=None,  # wire.frame writes plain frames
            close_timeout=CLOSE_TIMEOUT_S,
            max_size=2**20,
        )

    async def _shutdown(self) -> None:
        self._server.close()  # close frames (1001) to every client, then wait for them
        await self._server.wait_closed()

    def _stop_loop(self) -> None:
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join()
        self._loop.close()

    async def _serve_client(self, ws: ServerConnection) -> None:
        client = _Client(ws, asyncio.get_running_loop())
        with self._lock:
            client.put((_FRAME, 0, wire.server_info(self.name, self._session), True))
            if self._by_id:
                client.put((_FRAME, 0, wire.advertise(list(self._by_id.values())), True))
            self._clients.append(client)
        writer = asyncio.create_task(self._send_loop(client))
        try:
            async for message in ws:
                if isinstance(message, str):
                    self._request(client, message)
                else:
                    self._status(client, wire.STATUS_ERROR, "this server takes no client data")
        except ConnectionClosed:
            pass
        finally:
            with self._lock:
                self._clients.remove(client)
                self._dropped_total += client.dropped
                for channel_id in client.subscriptions.values():
                    self._subscribers[channel_id].pop(client, None)
                client.subscriptions.clear()
            self._changed()
            writer.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await writer

    async def _send_loop(self, client: _Client) -> None:
        """Write the client's queue, a batch of whole frames per write, while it is open."""
        ws = client.ws
        while True:
            await client.wake.wait()
            with self._lock:
                client.wake.clear()
                client.woken = False
                entries, client.queue = client.queue, deque()
                dropped = client.dropped
                if dropped:
                    self._dropped_total += dropped
                    client.dropped = 0
            if dropped and self._on_event is not None:
                self._on_event({"dropped": self.dropped})
            if ws.state is not State.OPEN:
                return
            parts = []
            if dropped:
                text = f"{dropped} messages dropped: this client did not keep up"
                parts.append(wire.status(wire.STATUS_WARNING, text))
            for k, (sub, log_time, data, _) in enumerate(entries, 1):
                parts.append(data if sub == _FRAME else wire.message_data(sub, log_time, data))
                if k % WRITE_BATCH == 0 or k == len(entries):
                    # the socket write releases the GIL: the tick thread never waits
                    # for more than one batch's framing
                    ws.transport.write(b"".join(parts))
                    parts = []
            if parts:
                ws.transport.write(b"".join(parts))
            await ws.drain()  # waits while the socket's buffer is full

    def _status(self, client: _Client, level: int, text: str) -> None:
        with self._lock:
            client.put((_FRAME, 0, wire.status(level, text), True))

    def _request(self, client: _Client, text: str) -> None:
        """A subscribe or unsubscribe from `client` (other ops: a status error)."""
        try:
            request = wire.parse_request(text)
        except wire.RequestError as exc:
            self._status(client, wire.STATUS_ERROR, str(exc))
            return
        if isinstance(request, wire.Subscribe):
            for sub, channel_id in request.pairs:
                self._subscribe(client, sub, channel_id)
        elif isinstance(request, wire.Unsubscribe):
            with self._lock:
                for sub in request.ids:
                    gone = client.subscriptions.pop(sub, None)
                    if gone is not None:
                        self._subscribers[gone].pop(client, None)
            self._changed()
        else:
            self._status(client, wire.STATUS_ERROR, "this server offers subscribe only")

    def _subscribe(self, client: _Client, sub: int, channel_id: int) -> None:
        """One subscription, with the channel's latched message handed over at once."""
        with self._lock:
            if channel_id not in self._by_id:
                problem = f"unknown channel id {channel_id}"
            elif sub in client.subscriptions:
                problem = f"subscription id {sub} is in use"
            elif channel_id in client.subscriptions.values():
                problem = f"already subscribed to channel {channel_id}"
            else:
                client.subscriptions[sub] = channel_id
                self._subscribers[channel_id][client] = sub
                last = self._last.get(channel_id)
                if last is not None:
                    topic = self._by_id[channel_id].topic
                    log_time = self._log_time if topic in self._latched else last[0]
                    client.put((sub, log_time, last[1], True))
                problem = ""
        if problem:
            self._status(client, wire.STATUS_WARNING, f"subscribe ignored: {problem}")
        else:
            self._changed()

    def _changed(self) -> None:
        """Report the number of subscriptions (loop thread, lock not held)."""
        if self._on_event is not None:
            with self._lock:
                count = sum(len(c.subscriptions) for c in self._clients)
            self._on_event({"subscriptions": count})
