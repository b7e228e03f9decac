"""Reading rosbag2 MCAP bags and recovering the ones whose writer was killed.

No rclpy here: these work on any machine with rosbags and mcap.

- `read_bag_messages(path)` yields (topic, msgtype, log_time_ns, decoded message) of a
  bag (directory with metadata.yaml, or a single .mcap), via rosbags AnyReader with the
  Jazzy typestore.
- `bag_topic_counts(path)` counts messages per topic.
- `recover_bag(src, dst)` rebuilds a readable bag from a bag whose writer died (SIGKILL,
  power loss): only the .mcap remains, without footer or summary, and seeking readers
  reject it. It streams the file with `mcap.reader.NonSeekingReader`, keeps every message
  of every complete chunk (the chunk being written when the writer died is lost: up to
  1 MiB), and writes them, with the same topics, types, message definitions and offered
  QoS, into a new bag.
"""

from __future__ import annotations

import contextlib
import shutil
from collections.abc import Collection, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import BagError, BagInputError

__all__ = [
    "ChannelInfo",
    "RecoveryReport",
    "bag_topic_counts",
    "find_mcap",
    "read_bag_messages",
    "recover_bag",
]

MCAP_MAGIC = b"\x89MCAP0\r\n"


@dataclass(frozen=True)
class ChannelInfo:
    """One recovered channel (topic)."""

    topic: str
    msgtype: str
    schema_encoding: str
    message_encoding: str
    messages: int


@dataclass(frozen=True)
class RecoveryReport:
    """What `recover_bag` recovered."""

    source: Path  #: the .mcap that was read
    output: Path  #: the new bag directory
    counts: dict[str, int]  #: messages recovered per topic
    channels: tuple[ChannelInfo, ...]
    truncated: bool  #: the source ended inside a record (the usual case after SIGKILL)
    stop_reason: str | None  #: what the reader raised at the end, if anything
    skipped: dict[str, int] = field(default_factory=dict)  #: topic -> messages not kept

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def as_dict(self) -> dict[str, Any]:
        return {
            "source": str(self.source),
            "output": str(self.output),
            "total": self.total,
            "counts": dict(self.counts),
            "channels": [
                {
                    "topic": c.topic,
                    "type": c.msgtype,
                    "schema_encoding": c.schema_encoding,
                    "message_encoding": c.message_encoding,
                    "messages": c.messages,
                }
                for c in self.channels
            ],
            "truncated": self.truncated,
            "stop_reason": self.stop_reason,
            "skipped": dict(self.skipped),
        }


def _typestore() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def find_mcap(src: str | Path) -> Path:
    """The .mcap file of a bag: `src` itself, or the single .mcap inside directory `src`."""
    path = Path(src)
    if not path.exists():
        raise BagInputError("bag", path, "no such bag (no such file or directory)")
    if path.is_dir():
        files = sorted(path.glob("*.mcap"))
        if not files:
            raise BagInputError("bag", path, "is not a bag: no .mcap file in the directory")
        if len(files) > 1:
            names = ", ".join(f.name for f in files)
            raise BagInputError("bag", path, f"holds several .mcap files ({names}); give one")
        path = files[0]
    try:
        with path.open("rb") as f:
            magic = f.read(len(MCAP_MAGIC))
    except OSError as exc:
        raise BagInputError("bag", path, f"cannot be read ({exc.strerror})") from None
    if not magic:
        raise BagInputError("bag", path, "is empty (0 bytes): nothing was recorded")
    if magic != MCAP_MAGIC:
        raise BagInputError("bag", path, "is not an MCAP file")
    return path


def _recover_hint(path: Path) -> str:
    return f"recover it with `gripper-sim bag-recover {path}`"


def _damaged(given: Path, exc: BaseException) -> BagInputError:
    from .read_errors import error_text

    return BagInputError("bag", given, f"is damaged: a record cannot be read ({error_text(exc)})")


def _open_reader(path: Path) -> Any:
    from rosbags.highlevel import AnyReader

    from .read_errors import BAG_READ_ERRORS, error_text

    if not path.exists():
        raise BagInputError("bag", path, "no such bag (no such file or directory)")
    given = path
    if path.is_file() or not (path / "metadata.yaml").exists():
        mcap = find_mcap(path)
        if path.is_dir():
            raise BagInputError(
                "bag",
                path,
                f"metadata.yaml is missing (recorder killed?): {_recover_hint(path)}",
            )
        path = mcap
    for mcap in [path] if path.is_file() else sorted(path.glob("*.mcap")):
        if _tail(mcap) != MCAP_MAGIC:  # a complete MCAP file ends with the magic
            raise BagInputError(
                "bag", given, f"is truncated (its recorder was killed?): {_recover_hint(given)}"
            )
    try:
        reader = AnyReader([path], default_typestore=_typestore())
        reader.open()
    except BAG_READ_ERRORS as exc:
        raise BagInputError("bag", given, f"cannot be read as a bag ({error_text(exc)})") from None
    return reader


def _records(
    reader: Any, given: Path, connections: Collection[Any] = ()
) -> Iterator[tuple[Any, int, bytes]]:
    """`reader.messages(connections)`; a record that cannot be read is a BagInputError
    naming the bag (rosbags raises its parsers' own errors: see read_errors)."""
    from .read_errors import BAG_READ_ERRORS

    messages = reader.messages(connections=connections)
    while True:
        try:
            item = next(messages)
        except StopIteration:
            return
        except BAG_READ_ERRORS as exc:
            raise _damaged(given, exc) from None
        yield item


def _tail(path: Path) -> bytes:
    """The last bytes of `path`, as many as the MCAP magic has (fewer if it is shorter)."""
    try:
        with path.open("rb") as f:
            size = f.seek(0, 2)
            f.seek(max(0, size - len(MCAP_MAGIC)))
            return f.read()
    except OSError as exc:
        raise BagInputError("bag", path, f"cannot be read ({exc.strerror})") from None


def read_bag_messages(
    path: str | Path, topics: Collection[str] | None = None
) -> Iterator[tuple[str, str, int, Any]]:
    """Yield (topic, msgtype, log_time_ns, decoded message) of every message (of `topics`
    only, if given), in time order."""
    from rosbags.highlevel import AnyReaderError

    reader = _open_reader(Path(path))
    try:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        if not conns:  # (rosbags would read every connection for an empty filter)
            return
        for conn, log_ns, raw in _records(reader, Path(path), conns):
            try:
                msg = reader.deserialize(raw, conn.msgtype)
            except AnyReaderError as exc:  # it wraps every SerdeError of the decoder
                raise BagError(
                    f"cannot decode a {conn.msgtype} message on {conn.topic} in {path}: {exc}"
                ) from None
            yield conn.topic, conn.msgtype, log_ns, msg
    finally:
        reader.close()


def bag_topic_counts(path: str | Path) -> dict[str, int]:
    """Messages per topic, counted by reading the bag (not from its metadata)."""
    reader = _open_reader(Path(path))
    counts: dict[str, int] = {c.topic: 0 for c in reader.connections}
    try:
        for conn, _, _ in _records(reader, Path(path)):
            counts[conn.topic] += 1
    finally:
        reader.close()
    return counts


def _definition(schema: Any, msgtype: str) -> tuple[str, str]:
    """(msgdef, RIHS01 hash) of a ros2msg/ros2idl schema, consistent with each other."""
    from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

    text = schema.data.decode("utf-8")
    store = get_typestore(Stores.EMPTY)
    if schema.encoding == "ros2msg":
        store.register(get_types_from_msg(text, msgtype))
    else:
        sep = "=" * 80 + "\n"
        parts = text.split(sep)[1:] if text.startswith(sep + "IDL: ") else [text]
        for part in parts:
            body = part.split("\n", 1)[1] if part.startswith("IDL: ") else part
            store.register(get_types_from_idl(body))
    return text, str(store.hash_rihs01(msgtype))


def _offered_qos(channel: Any) -> list[Any]:
    """The channel's offered QoS profiles; none if its metadata does not parse (they
    only describe the recording, and a damaged one must not stop the recovery)."""
    from rosbags.rosbag2.metadata import parse_qos

    from .read_errors import QOS_ERRORS

    text = channel.metadata.get("offered_qos_profiles", "")
    try:
        return list(parse_qos(text)) if text else []
    except QOS_ERRORS:
        return []


def recover_bag(src: str | Path, dst: str | Path) -> RecoveryReport:
    """Rebuild a readable rosbag2 MCAP bag at `dst` from the (killed) bag or .mcap `src`.

    Every message of every complete chunk is kept, in file order, with its log time.
    Raises BagError (one line) for a missing source, a file that is not MCAP, an existing
    destination, or when nothing can be recovered (no complete chunk).
    """
    from mcap.reader import NonSeekingReader
    from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

    from .read_errors import MCAP_RECORD_ERRORS, SCHEMA_ERRORS

    source = find_mcap(src)
    out = Path(dst)
    if out.exists():
        raise BagInputError("--output", out, "destination exists already; not overwriting it")

    writer: Any = None
    conns: dict[int, Any] = {}  # mcap channel id -> rosbags connection
    infos: dict[int, tuple[str, str, str, str]] = {}
    counts: dict[str, int] = {}
    per_channel: dict[int, int] = {}
    skipped: dict[str, int] = {}
    unusable: set[int] = set()
    stop_reason: str | None = None
    try:
        with source.open("rb") as stream:
            messages = NonSeekingReader(stream).iter_messages(log_time_order=False)
            while True:
                try:
                    schema, channel, message = next(messages)
                except StopIteration:
                    break
                except MCAP_RECORD_ERRORS as exc:  # the cut end (EndOfFile), a bad record
                    stop_reason = f"{type(exc).__name__}: {exc}".strip().rstrip(":")
                    break
                cid = channel.id
                if cid in unusable:
                    skipped[channel.topic] = skipped.get(channel.topic, 0) + 1
                    continue
                conn = conns.get(cid)
                if conn is None:
                    if (
                        schema is None
                        or schema.encoding not in ("ros2msg", "ros2idl")
                        or channel.message_encoding != "cdr"
                    ):
                        unusable.add(cid)
                        skipped[channel.topic] = skipped.get(channel.topic, 0) + 1
                        continue
                    try:
                        msgdef, rihs01 = _definition(schema, schema.name)
                    except SCHEMA_ERRORS:
                        unusable.add(cid)
                        skipped[channel.topic] = skipped.get(channel.topic, 0) + 1
                        continue
                    if writer is None:
                        writer = Writer(out, version=9, storage_plugin=StoragePlugin.MCAP)
                        writer.open()
                        writer.set_custom_data("gripper_sim.recovered_from", str(source))
                    conn = writer.add_connection(
                        channel.topic,
                        schema.name,
                        msgdef=msgdef,
                        rihs01=rihs01,
                        offered_qos_profiles=_offered_qos(channel),
                    )
                    conns[cid] = conn
                    infos[cid] = (
                        channel.topic,
                        schema.name,
                        schema.encoding,
                        channel.message_encoding,
                    )
                    per_channel[cid] = 0
                writer.write(conn, message.log_time, message.data)
                per_channel[cid] += 1
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
        if writer is None:
            why = f" ({stop_reason})" if stop_reason else ""
            raise BagInputError("bag", source, f"has nothing recoverable: no complete chunk{why}")
        writer.close()
    except BagError:
        raise
    except (OSError, WriterError) as exc:  # the new bag cannot be written (or the source read)
        _discard(writer, out)
        raise BagError(f"cannot recover {source} into {out}: {exc}") from None

    channels = tuple(
        ChannelInfo(t, m, se, me, per_channel[cid]) for cid, (t, m, se, me) in infos.items()
    )
    return RecoveryReport(
        source=source,
        output=out,
        counts=counts,
        channels=channels,
        truncated=stop_reason is not None,
        stop_reason=stop_reason,
        skipped=skipped,
    )


def _discard(writer: Any, out: Path) -> None:
    """Remove a half-written recovery output (it did not exist before recover_bag)."""
    from rosbags.rosbag2 import WriterError

    if writer is None:
        return
    with contextlib.suppress(WriterError, OSError):  # the failure itself is being reported
        writer.abort()
    shutil.rmtree(out, ignore_errors=True)
