"""The live view as the simulator sees it: a Foxglove WebSocket server in its own process.

`LiveView(host, port)` starts `hub_process` (a `hub.Hub`: Foxglove's protocol v1 under
both subprotocol names, close frames, late subscribers handed each channel's last
message; see there) and feeds it through a pipe. `log(topic, typename, data,
log_time_ns)` appends one record to the pipe: a non-blocking write, so the simulator
never waits for the server, and the server's work (framing, sockets, its Python
interpreter) never holds the simulator's GIL. When the pipe is full (the server process
starved for about a second: the pipe holds PIPE_BYTES) records queue here, at most
PIPE_BACKLOG of them, written by a flusher thread as soon as the pipe has room; beyond
that the oldest record that is not latched is dropped, counted (`dropped`) and reported
to every client in a `status` warning. `close()` hands over what is queued, closes the
pipe and waits for the server process to close every connection with a close frame.

`watched` is always True: the live view keeps every channel's last message (the
current frame tree among them) for clients that join later, so it takes every message.
Only loopback addresses are accepted. Nothing here imports rclpy.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import select
import subprocess
import sys
import threading
from collections import deque
from collections.abc import Iterable
from pathlib import Path
from typing import IO, Any

from ..errors import GripperSimError, InputError
from ..protocol.ticks import LIVE_LATCHED
from . import hub_process as hp
from .hub import check_host, check_port, message_definition

__all__ = [
    "LiveView",
    "open_live_view",
    "message_definition",
    "check_host",
    "check_port",
    "PIPE_BYTES",
    "PIPE_BACKLOG",
]

#: Size asked for the pipe to the server process (Linux caps it at pipe-max-size, 1 MiB).
PIPE_BYTES = 1 << 20
#: Records queued in the simulator's process at most while the pipe is full.
PIPE_BACKLOG = 8192
#: The flusher re-checks for a close this often while the pipe stays full (s).
_RECHECK_S = 0.5
_PACKAGE_ROOT = str(Path(__file__).resolve().parents[2])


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
        self._ids: dict[tuple[str, str], int] = {}
        self._lock = threading.Lock()
        self._queue: deque[tuple[bytes, bool]] = deque()  # records the pipe had no room for
        self._offset = 0  # bytes of the queue's first record written already
        self._dropped = 0  # records dropped here, not yet reported to the server
        self._dropped_total = 0
        self._hub_dropped = 0
        self._subscriptions = 0
        self._closed = False
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(
            p for p in (_PACKAGE_ROOT, env.get("PYTHONPATH", "")) if p
        )
        command = [sys.executable, "-m", "gripper_sim.live.hub_process", self.host, str(port)]
        self._proc = subprocess.Popen(
            [*command, name, *sorted(self._latched)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            env=env,
        )
        assert self._proc.stdin is not None and self._proc.stdout is not None
        self._events: IO[bytes] = self._proc.stdout
        first = json.loads(self._events.readline() or b"null")
        if not isinstance(first, dict) or "port" not in first:
            self._proc.stdin.close()
            self._proc.wait()
            if isinstance(first, dict) and "error" in first:
                field, value, allowed = first["error"]
                raise InputError(field, value, allowed)
            raise GripperSimError(
                f"the live view's server process failed ({self._proc.returncode})"
            )
        self.port = int(first["port"])
        self._fd = self._proc.stdin.fileno()
        with contextlib.suppress(OSError):  # F_SETPIPE_SZ: Linux only
            fcntl.fcntl(self._fd, getattr(fcntl, "F_SETPIPE_SZ", 1031), PIPE_BYTES)
        os.set_blocking(self._fd, False)
        self._wake = threading.Event()
        self._reader = threading.Thread(target=self._read_events, name="live_view_events")
        self._flusher = threading.Thread(target=self._flush_loop, name="live_view_flush")
        for thread in (self._reader, self._flusher):
            thread.daemon = True
            thread.start()

    @property
    def url(self) -> str:
        """ws:// URL for Foxglove's "Open connection -> Foxglove WebSocket"."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"ws://{host}:{self.port}"

    @property
    def watched(self) -> bool:
        """Always True: the view keeps every channel's last message (the current frame
        tree among them) for clients that join later, so it takes every message."""
        return True

    @property
    def subscribed(self) -> bool:
        """True while at least one client subscribes to at least one channel."""
        return self._subscriptions > 0

    @property
    def dropped(self) -> int:
        """Messages lost so far: not handed to the server, or not to a slow client."""
        return self._dropped_total + self._hub_dropped

    @property
    def channels(self) -> int:
        """Channels created so far (each advertised with its first message)."""
        return len(self._ids)

    def log(self, topic: str, typename: str, data: bytes, log_time_ns: int) -> None:
        """Send one message (CDR bytes) on `topic` (the server keeps the last of each)."""
        key = (topic, typename)
        channel = self._ids.get(key)
        with self._lock:
            if channel is None:
                message_definition(typename)  # InputError for an unknown type, here
                channel = self._ids.setdefault(key, len(self._ids) + 1)
                name = f"{topic}\0{typename}".encode()
                self._put(hp.RECORD.pack(len(name), hp.CHANNEL, channel, 0) + name, True)
            record = hp.RECORD.pack(len(data), hp.MESSAGE, channel, log_time_ns) + data
            self._put(record, topic in self._latched)
            self._flush()

    def close(self) -> None:
        """Hand over what is queued, end the server process (it closes every connection
        with a close frame) and wait for it (idempotent)."""
        if self._closed:
            return
        with self._lock:
            self._closed = True
            self._wake.set()
            with contextlib.suppress(OSError):
                os.set_blocking(self._fd, True)
                self._flush()
        assert self._proc.stdin is not None
        with contextlib.suppress(OSError):
            self._proc.stdin.close()
        self._proc.wait()
        self._reader.join()
        self._flusher.join()

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # ------------------------------------------------------------------ internals
    def _put(self, record: bytes, keep: bool) -> None:
        """Queue one record; when full drop the oldest unlatched one (lock held)."""
        queue = self._queue
        if len(queue) >= PIPE_BACKLOG:
            for k in range(1, len(queue)):  # not the first: it may be half written
                if not queue[k][1]:
                    del queue[k]
                    self._dropped += 1
                    self._dropped_total += 1
                    break
        queue.append((record, keep))

    def _flush(self) -> None:
        """Write queued records while the pipe takes them; once the queue is empty, the
        count of records dropped meanwhile follows as a DROPPED record (lock held)."""
        queue = self._queue
        while True:
            if not queue:
                if not self._dropped:
                    return
                report, self._dropped = self._dropped, 0
                queue.append((hp.RECORD.pack(0, hp.DROPPED, 0, report), True))
            record = queue[0][0]
            try:
                n = os.write(self._fd, memoryview(record)[self._offset :])
            except BlockingIOError:
                self._wake.set()  # the flusher waits for room
                return
            except (BrokenPipeError, ValueError):
                queue.clear()  # the server process is gone
                return
            self._offset += n
            if self._offset == len(record):
                queue.popleft()
                self._offset = 0

    def _flush_loop(self) -> None:
        """Write what the pipe had no room for as soon as it has (select releases the
        GIL), so a late client gets the last state even when nothing more is logged."""
        while True:
            self._wake.wait()
            with self._lock:
                self._wake.clear()
                if self._closed:
                    return
                pending = bool(self._queue)
            if pending:
                with contextlib.suppress(OSError, ValueError):
                    # wakes when the pipe has room; the bound only lets it see a close
                    select.select([], [self._fd], [], _RECHECK_S)
                with self._lock:
                    if self._closed:
                        return
                    self._flush()  # sets the wake-up again if the pipe is still full

    def _read_events(self) -> None:
        for line in self._events:
            event = json.loads(line)
            if "subscriptions" in event:
                self._subscriptions = int(event["subscriptions"])
            if "dropped" in event:
                self._hub_dropped = int(event["dropped"])


def open_live_view(host: str, port: int, *, name: str = "gripper_sim") -> LiveView:
    """A LiveView that latches the simulator's scene and trial topics (`LIVE_LATCHED`)."""
    return LiveView(host, port, latched=LIVE_LATCHED, name=name)
