"""The live view's server process: a `Hub` fed by the simulator through a pipe.

`python -m gripper_sim.live.hub_process HOST PORT NAME [LATCHED_TOPIC ...]` starts a Hub,
prints one JSON line ({"port": bound port}, or {"error": [field, value, allowed]} and
exit 2), then reads records from stdin until EOF (the simulator closed the view or
died) and closes every connection with a close frame. Events go to stdout as JSON
lines ({"subscriptions": n}, {"dropped": n}). SIGINT and SIGTERM are ignored: the
process ends when its feeder does (a Ctrl-C in a terminal reaches the whole process
group, and the feeder still has messages to hand over).

Records (`RECORD`, little endian): payload length uint32, kind uint8, channel id
uint32, log time uint64 ns, payload; kinds CHANNEL (payload "topic\0typename"),
MESSAGE (the CDR bytes), DROPPED (log time = the count of messages the feeder could not
hand over). Nothing here imports rclpy.
"""

from __future__ import annotations

import json
import signal
import struct
import sys
import threading
from typing import Any, BinaryIO

from ..errors import InputError
from .hub import Hub

__all__ = ["RECORD", "CHANNEL", "MESSAGE", "DROPPED", "serve", "main"]

RECORD = struct.Struct("<IBIQ")
CHANNEL, MESSAGE, DROPPED = 1, 2, 3


def _read(stream: BinaryIO, n: int) -> bytes | None:
    data = stream.read(n)
    return data if data is not None and len(data) == n else None


def serve(hub: Hub, stream: BinaryIO) -> None:
    """Hand every record of `stream` to `hub` until EOF."""
    channels: dict[int, tuple[str, str]] = {}
    while (header := _read(stream, RECORD.size)) is not None:
        length, kind, channel_id, value = RECORD.unpack(header)
        payload = _read(stream, length) if length else b""
        if payload is None:
            return
        if kind == CHANNEL:
            topic, typename = payload.decode().split("\0")
            channels[channel_id] = (topic, typename)
            hub.channel(topic, typename)
        elif kind == MESSAGE:
            topic, typename = channels[channel_id]
            hub.log(topic, typename, payload, value)
        elif kind == DROPPED:
            hub.report_dropped(value)


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    host, port, name, *latched = args
    out = sys.stdout
    lock = threading.Lock()

    def emit(event: dict[str, Any]) -> None:
        with lock:
            out.write(json.dumps(event) + "\n")
            out.flush()

    try:
        hub = Hub(host, int(port), latched=latched, name=name, on_event=emit)
    except InputError as exc:
        emit({"error": [exc.field, exc.value, exc.allowed]})
        return 2
    try:
        emit({"port": hub.port})
        serve(hub, sys.stdin.buffer)
    finally:
        hub.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
