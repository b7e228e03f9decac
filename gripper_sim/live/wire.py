"""The Foxglove WebSocket protocol as the live view speaks it: subprotocols, frames, ops.

Foxglove's protocol v1 (github.com/foxglove/ws-protocol, docs/spec.md) is offered by
clients under two subprotocol names with one wire format: `foxglove.websocket.v1`
(Lichtblick, older Foxglove app builds, @foxglove/ws-protocol's FoxgloveClient) and
`foxglove.sdk.v1` (foxglove-sdk and newer Foxglove builds). The server side needed here:
JSON `serverInfo`, `advertise` and `status`; binary message data (opcode 1: subscription
id uint32 LE, log time uint64 LE ns, payload); the client's `subscribe` and
`unsubscribe`.

`frame` builds a whole server-to-client WebSocket frame (RFC 6455 section 5.2: FIN,
unmasked, no extension): the server writes a batch of them in one write, about 5 times
cheaper per message than a library send (docs/FOXGLOVE.md, "Live view").
"""

from __future__ import annotations

import json
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from ..errors import GripperSimError

__all__ = [
    "SUBPROTOCOLS",
    "STATUS_WARNING",
    "STATUS_ERROR",
    "ChannelInfo",
    "Subscribe",
    "Unsubscribe",
    "RequestError",
    "frame",
    "message_data",
    "server_info",
    "advertise",
    "status",
    "parse_request",
]

#: Subprotocols accepted, preferred first (the server picks the first the client offers).
SUBPROTOCOLS: tuple[str, ...] = ("foxglove.sdk.v1", "foxglove.websocket.v1")
STATUS_INFO, STATUS_WARNING, STATUS_ERROR = 0, 1, 2
OP_MESSAGE_DATA = 1
_TEXT, _BINARY = 0x81, 0x82  # FIN + opcode
_DATA_HEADER = struct.Struct("<BIQ")
_LEN16 = struct.Struct("!BBH")
_LEN64 = struct.Struct("!BBQ")


class RequestError(GripperSimError):
    """A client request that is not valid protocol v1 (sent back as a status error)."""


@dataclass(frozen=True)
class ChannelInfo:
    """One advertised channel: CDR messages of a ROS 2 type with its ros2msg schema."""

    id: int
    topic: str
    typename: str
    schema: str


@dataclass(frozen=True)
class Subscribe:
    """(subscription id, channel id) pairs of one `subscribe` request."""

    pairs: tuple[tuple[int, int], ...]


@dataclass(frozen=True)
class Unsubscribe:
    """Subscription ids of one `unsubscribe` request."""

    ids: tuple[int, ...]


def frame(payload: bytes, *, text: bool = False) -> bytes:
    """One whole unmasked server frame (binary, or text when `text`) carrying `payload`."""
    first = _TEXT if text else _BINARY
    n = len(payload)
    if n < 126:
        return bytes((first, n)) + payload
    if n < 65536:
        return _LEN16.pack(first, 126, n) + payload
    return _LEN64.pack(first, 127, n) + payload


def message_data(subscription_id: int, log_time_ns: int, data: bytes) -> bytes:
    """The binary frame of one message on a subscription."""
    return frame(_DATA_HEADER.pack(OP_MESSAGE_DATA, subscription_id, log_time_ns) + data)


def _json(obj: dict[str, Any]) -> bytes:
    return frame(json.dumps(obj, separators=(",", ":")).encode(), text=True)


def server_info(name: str, session_id: str) -> bytes:
    """The `serverInfo` frame every connection starts with (no optional capability)."""
    return _json(
        {
            "op": "serverInfo",
            "name": name,
            "capabilities": [],
            "metadata": {},
            "sessionId": session_id,
        }
    )


def advertise(channels: Sequence[ChannelInfo]) -> bytes:
    """The `advertise` frame of `channels` (encoding cdr, schema encoding ros2msg)."""
    return _json(
        {
            "op": "advertise",
            "channels": [
                {
                    "id": c.id,
                    "topic": c.topic,
                    "encoding": "cdr",
                    "schemaName": c.typename,
                    "schema": c.schema,
                    "schemaEncoding": "ros2msg",
                }
                for c in channels
            ],
        }
    )


def status(level: int, message: str) -> bytes:
    """A `status` frame (STATUS_WARNING, STATUS_ERROR) shown to the user by Foxglove."""
    return _json({"op": "status", "level": level, "message": message})


def _ids(value: object, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < 2**32:
        raise RequestError(f"{what} must be an integer 0..2^32-1, got {value!r}")
    return value


def parse_request(text: str) -> Subscribe | Unsubscribe | None:
    """The client's JSON request: Subscribe, Unsubscribe, or None for an op this server
    does not offer (RequestError if it is not a valid request)."""
    try:
        msg = json.loads(text)
    except ValueError:
        raise RequestError(f"not JSON: {text[:80]!r}") from None
    if not isinstance(msg, dict) or not isinstance(msg.get("op"), str):
        raise RequestError(f"a request needs a string 'op': {text[:80]!r}")
    if msg["op"] == "subscribe":
        subs = msg.get("subscriptions")
        if not isinstance(subs, list) or not all(isinstance(s, dict) for s in subs):
            raise RequestError("subscribe needs 'subscriptions': [{id, channelId}, ...]")
        return Subscribe(
            tuple(
                (_ids(s.get("id"), "subscription id"), _ids(s.get("channelId"), "channelId"))
                for s in subs
            )
        )
    if msg["op"] == "unsubscribe":
        ids = msg.get("subscriptionIds")
        if not isinstance(ids, list):
            raise RequestError("unsubscribe needs 'subscriptionIds': [id, ...]")
        return Unsubscribe(tuple(_ids(i, "subscription id") for i in ids))
    return None
