"""One rosbag2 MCAP bag being written: the part the recorder and sim_node's own recording share.

`BagFile` opens a bag with rosbags (`Writer(..., version=9, storage_plugin=MCAP)`, message
definitions from the Jazzy typestore, so every reader gets `ros2msg` schemas and `cdr`
messages), refuses to overwrite an existing one, adds a topic's connection the first time
it is written (or up front), counts messages per topic and closes with metadata.yaml.

A killed writer loses at most about CHUNK_MAX_S of messages: the MCAP chunk being filled
is closed and handed to the OS once it holds CHUNK_MAX_BYTES (rosbags' own bound, 1 MiB)
or its first message is CHUNK_MAX_S old, checked on every write and by `flush_due()`
(the recorder's writer thread calls it when idle), from the first message on. What the
OS has is kept by a SIGKILL; `gripper-sim bag-recover` reads the closed chunks back.
"""

from __future__ import annotations

import time
from functools import lru_cache
from pathlib import Path
from typing import Any

from rosbags.interfaces import (
    Connection,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.typesys import Stores, get_typestore

from ..errors import BagError

__all__ = [
    "CHUNK_MAX_BYTES",
    "CHUNK_MAX_S",
    "BagExistsError",
    "BagFile",
    "to_bag_qos",
    "typestore",
    "definition",
]

CHUNK_MAX_BYTES = 2**20  # rosbags closes a chunk past this many bytes by itself
CHUNK_MAX_S = 0.5  # s (monotonic): a chunk is closed this long after its first message


class BagExistsError(BagError):
    """The bag directory exists already (bags are never overwritten)."""


@lru_cache(maxsize=1)
def typestore() -> Any:
    """The rosbags typestore of ROS 2 Jazzy (`Stores.LATEST` would be Kilted)."""
    return get_typestore(Stores.ROS2_JAZZY)


@lru_cache(maxsize=256)
def definition(msgtype: str) -> tuple[str, str]:
    """(ros2msg definition with its dependencies, RIHS01 hash) of `msgtype`."""
    store = typestore()
    return store.generate_msgdef(msgtype, ros_version=2)[0], store.hash_rihs01(msgtype)


def to_bag_qos(profile: Any) -> Qos:
    """An rclpy QoSProfile as rosbags' Qos (the enum values are the same in both)."""

    def enum(cls: Any, value: Any, unknown: Any) -> Any:
        try:
            return cls(int(value))
        except (TypeError, ValueError):
            return unknown

    def dur(d: Any) -> QosTime:
        ns = int(d.nanoseconds)
        return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)

    return Qos(
        enum(QosHistory, profile.history, QosHistory.UNKNOWN),
        int(profile.depth),
        enum(QosReliability, profile.reliability, QosReliability.UNKNOWN),
        enum(QosDurability, profile.durability, QosDurability.UNKNOWN),
        dur(profile.deadline),
        dur(profile.lifespan),
        enum(QosLiveliness, profile.liveliness, QosLiveliness.UNKNOWN),
        dur(profile.liveliness_lease_duration),
        bool(profile.avoid_ros_namespace_conventions),
    )


class BagFile:
    """An open bag at `path` (see the module docstring); `custom` goes into its metadata."""

    def __init__(self, path: Path, custom: dict[str, str] | None = None) -> None:
        self.path = Path(path)
        if self.path.exists():
            raise BagExistsError(f"refusing to overwrite existing bag: {self.path}")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
            writer.open()
        except FileExistsError:
            raise BagExistsError(f"refusing to overwrite existing bag: {self.path}") from None
        except (WriterError, OSError) as exc:
            if self.path.exists() and "exists already" in str(exc):
                raise BagExistsError(f"refusing to overwrite existing bag: {self.path}") from None
            raise BagError(f"cannot create bag {self.path}: {exc}") from None
        for key, value in (custom or {}).items():
            writer.set_custom_data(key, value)
        self.writer = writer
        self._chunk_since: float | None = None  # monotonic s of the open chunk's first write
        self._clock = time.monotonic
        self.flushes = 0  # chunks closed by the time bound
        self.conns: dict[str, Connection] = {}
        self.counts: dict[str, int] = {}
        self.closed = False

    def add(
        self,
        topic: str,
        msgtype: str,
        offered_qos: list[Qos] | None = None,
        *,
        msgdef: str | None = None,
        rihs01: str | None = None,
    ) -> Connection:
        """The connection of `topic`, added now if new (definition from the typestore)."""
        conn = self.conns.get(topic)
        if conn is None:
            if msgdef is None or rihs01 is None:
                msgdef, rihs01 = definition(msgtype)
            conn = self.writer.add_connection(
                topic, msgtype, msgdef=msgdef, rihs01=rihs01, offered_qos_profiles=offered_qos or []
            )
            self.conns[topic] = conn
            self.counts[topic] = 0
        return conn

    def write(self, topic: str, log_ns: int, data: bytes, msgtype: str | None = None) -> None:
        """Write CDR `data` on `topic` (its connection added first when `msgtype` is given)."""
        conn = self.conns.get(topic)
        if conn is None:
            if msgtype is None:
                raise BagError(f"{self.path}: no connection for {topic} and no type given")
            conn = self.add(topic, msgtype)
        self.writer.write(conn, log_ns, data)
        self.counts[topic] += 1
        if self._chunk_since is None:
            self._chunk_since = self._clock()
        self.flush_due()

    def flush_due(self) -> bool:
        """Close the open chunk and hand the file's buffer to the OS if the chunk's first
        message is CHUNK_MAX_S old, or if rosbags closed it (CHUNK_MAX_BYTES); True if
        something was flushed."""
        storage = getattr(self.writer, "storage", None)
        if storage is None or self.closed or self._chunk_since is None:
            return False
        pending = storage.chunk.bio.tell()
        if pending and self._clock() - self._chunk_since < CHUNK_MAX_S:
            return False
        if pending:
            storage.close_chunk()
            self.flushes += 1
        storage.bio.flush()
        self._chunk_since = None
        return True

    def set_custom(self, key: str, value: str) -> None:
        """A custom_data entry of metadata.yaml (and the MCAP's rosbag2 metadata record)."""
        self.writer.set_custom_data(key, value)

    def close(self) -> None:
        """Close the bag (metadata.yaml, MCAP summary); BagError if that fails."""
        if self.closed:
            return
        self.closed = True
        try:
            self.writer.close()
        except (WriterError, OSError) as exc:
            raise BagError(f"could not close bag {self.path}: {exc}") from None

    @property
    def total(self) -> int:
        return sum(self.counts.values())
