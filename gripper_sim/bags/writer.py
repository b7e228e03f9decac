"""One rosbag2 MCAP bag being written: the part the recorder and sim_node's own recording share.

`BagFile` opens a bag with rosbags (`Writer(..., version=9, storage_plugin=MCAP)`, message
definitions from the Jazzy typestore, so every reader gets `ros2msg` schemas and `cdr`
messages), refuses to overwrite an existing one, adds a topic's connection the first time
it is written (or up front), counts messages per topic and closes with metadata.yaml.
"""

from __future__ import annotations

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
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from ..errors import BagError

__all__ = ["BagExistsError", "BagFile", "to_bag_qos", "typestore", "definition"]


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
        except Exception as exc:
            if self.path.exists() and "exists already" in str(exc):
                raise BagExistsError(f"refusing to overwrite existing bag: {self.path}") from None
            raise BagError(f"cannot create bag {self.path}: {exc}") from None
        for key, value in (custom or {}).items():
            writer.set_custom_data(key, value)
        self.writer = writer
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

    def close(self) -> None:
        """Close the bag (metadata.yaml, MCAP summary); BagError if that fails."""
        if self.closed:
            return
        self.closed = True
        try:
            self.writer.close()
        except Exception as exc:
            raise BagError(f"could not close bag {self.path}: {exc}") from None

    @property
    def total(self) -> int:
        return sum(self.counts.values())
