"""Checks that a bag is a scene Foxglove can draw, read with Foxglove's own Python readers.

`read_bag` decodes every message of a rosbag2 MCAP with `mcap` + `mcap_ros2`; the checks
then assert what Foxglove's 3D panel needs: `ros2msg` schemas that define every type they
use, a /tf frame tree in which every frame id resolves to the display frame at the
message's stamp, and hand markers whose geometry is the hand's.
"""

from __future__ import annotations

import bisect
import math
import re
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

DISPLAY = "palm"
PRIMITIVES = frozenset(
    [
        "bool",
        "byte",
        "char",
        "float32",
        "float64",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "string",
        "wstring",
    ]
)


@dataclass
class Bag:
    """Everything in one bag: per topic its schema and (stamp-less) decoded messages."""

    schemas: dict[str, tuple[str, str, str]] = field(default_factory=dict)  # name, enc, text
    encodings: dict[str, str] = field(default_factory=dict)  # topic -> message encoding
    messages: dict[str, list[Any]] = field(default_factory=lambda: defaultdict(list))
    log_times: dict[str, list[int]] = field(default_factory=lambda: defaultdict(list))
    counts: dict[str, int] = field(default_factory=dict)  # topic -> messages per the summary


def read_bag(bag_dir: Path) -> Bag:
    """Decode every message of the bag's .mcap with mcap + mcap_ros2 (raises if one fails)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    (path,) = Path(bag_dir).glob("*.mcap")
    out = Bag()
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None, f"{path}: no summary (not closed cleanly?)"
        for channel in summary.channels.values():
            schema = summary.schemas[channel.schema_id]
            out.schemas[channel.topic] = (schema.name, schema.encoding, schema.data.decode())
            out.encodings[channel.topic] = channel.message_encoding
            stats = summary.statistics
            assert stats is not None, f"{path}: no statistics"
            out.counts[channel.topic] = stats.channel_message_counts.get(channel.id, 0)
        for _, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            out.messages[channel.topic].append(decoded)
            out.log_times[channel.topic].append(message.log_time)
    return out


# ---------------------------------------------------------------------- schemas
def _package(name: str) -> str:
    return name.split("/")[0]


def _normalise(name: str) -> str:
    parts = name.split("/")
    return f"{parts[0]}/{parts[-1]}"


def undefined_types(schema_name: str, text: str) -> set[str]:
    """Types a ros2msg schema uses but does not define (empty: self-contained)."""
    sections: list[tuple[str, str]] = []
    current, lines = _normalise(schema_name), []
    for line in text.splitlines():
        if line.startswith("=" * 10):
            sections.append((current, "\n".join(lines)))
            current, lines = "", []
        elif line.startswith("MSG: ") and not current:
            current = _normalise(line[5:].strip())
        else:
            lines.append(line)
    sections.append((current, "\n".join(lines)))
    defined = {name for name, _ in sections}
    missing: set[str] = set()
    for name, body in sections:
        for raw in body.splitlines():
            line = raw.split("#", 1)[0].strip()
            if not line:
                continue
            kind, rest = line.split(None, 1)
            if re.match(r"^[A-Za-z0-9_]+\s*=", rest):  # a constant
                continue
            base = re.sub(r"\[.*\]$", "", kind)
            base = re.sub(r"<=\d+$", "", base)
            if base in PRIMITIVES:
                continue
            if "/" in base:
                full = _normalise(base)
            elif base == "Header":
                full = "std_msgs/Header"
            else:
                full = f"{_package(name)}/{base}"
            if full not in defined:
                missing.add(full)
    return missing


# ---------------------------------------------------------------------- frames
def ns_of(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


@dataclass
class Transform:
    parent: str
    x: float
    y: float
    z: float
    qz: float
    qw: float


class FrameTree:
    """The /tf of a bag: per child frame its parent and transforms by stamp."""

    def __init__(self, tf_messages: list[Any]) -> None:
        by_child: dict[str, list[tuple[int, Transform]]] = defaultdict(list)
        for msg in tf_messages:
            for ts in msg.transforms:
                tr, rot = ts.transform.translation, ts.transform.rotation
                assert abs(rot.x) < 1e-12 and abs(rot.y) < 1e-12, "planar: rotations about z"
                by_child[ts.child_frame_id].append(
                    (
                        ns_of(ts.header.stamp),
                        Transform(ts.header.frame_id, tr.x, tr.y, tr.z, rot.z, rot.w),
                    )
                )
        self.stamps: dict[str, list[int]] = {}
        self.transforms: dict[str, list[Transform]] = {}
        for child, entries in by_child.items():
            entries.sort(key=lambda e: e[0])
            self.stamps[child] = [s for s, _ in entries]
            self.transforms[child] = [t for _, t in entries]
            parents = {t.parent for t in self.transforms[child]}
            assert len(parents) == 1, f"{child} has several parents: {parents}"

    def frames(self) -> set[str]:
        return set(self.stamps) | {ts[0].parent for ts in self.transforms.values()}

    def at(self, child: str, t_ns: int) -> Transform | None:
        """The transform of `child` at t: the one stamped exactly t, or the latest before t
        when a later one exists too (Foxglove interpolates between them); None outside."""
        stamps = self.stamps.get(child)
        if not stamps:
            return None
        k = bisect.bisect_right(stamps, t_ns) - 1
        if k < 0:
            return None
        if stamps[k] != t_ns and k + 1 >= len(stamps):
            return None  # after the last transform: not resolvable at t
        return self.transforms[child][k]

    def chain(self, frame: str, t_ns: int) -> list[Transform] | None:
        """The transforms from `frame` up to the display frame at t (None: unresolved)."""
        out: list[Transform] = []
        while frame != DISPLAY:
            tr = self.at(frame, t_ns)
            if tr is None or len(out) > 16:
                return None
            out.append(tr)
            frame = tr.parent
        return out

    def to_display(self, frame: str, t_ns: int, x: float, y: float) -> tuple[float, float]:
        """Point (x, y) of `frame` in the display frame at t."""
        chain = self.chain(frame, t_ns)
        assert chain is not None, f"{frame} does not resolve at {t_ns}"
        for tr in chain:
            yaw = 2.0 * math.atan2(tr.qz, tr.qw)
            c, s = math.cos(yaw), math.sin(yaw)
            x, y = tr.x + c * x - s * y, tr.y + s * x + c * y
        return x, y


def stamped_frames(bag: Bag) -> list[tuple[str, str, int]]:
    """(topic, frame id, stamp) of every message with a header, markers one by one."""
    out: list[tuple[str, str, int]] = []
    for topic, msgs in bag.messages.items():
        for msg in msgs:
            if hasattr(msg, "markers"):
                out += [(topic, mk.header.frame_id, ns_of(mk.header.stamp)) for mk in msg.markers]
            elif topic == "/tf":
                out += [
                    (topic, ts.header.frame_id, ns_of(ts.header.stamp)) for ts in msg.transforms
                ]
            elif hasattr(msg, "header") and msg.header.frame_id:
                out.append((topic, msg.header.frame_id, ns_of(msg.header.stamp)))
    return out
