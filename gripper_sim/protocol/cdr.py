"""Plain CDR (XCDR1, little endian) bytes of messages whose strings and lengths are fixed.

The per-tick messages always have the same frame id, joint names and array lengths, so
their CDR is constant except for a few numeric runs. A `Layout` computes the constant
chunks once; `pack` then costs one struct.pack per run and `Publisher.publish(bytes)`
skips rclpy's Python-to-C message conversion (several times cheaper per message).
`unpack` reads such bytes back, or returns None when the constant parts differ (another
publisher's layout), so that the caller can fall back to `deserialize_message`.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

__all__ = ["ENCAPSULATION", "Layout"]

ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR_LE, no options


class Layout:
    """Builder, then packer/unpacker, of one fixed CDR layout (see the module docstring)."""

    def __init__(self) -> None:
        self._chunks: list[bytes] = []
        self._buf = bytearray(ENCAPSULATION)
        self._off = 0  # payload offset: CDR aligns relative to the end of the encapsulation
        self._runs: list[struct.Struct] = []
        self._pads: list[tuple[int, int]] = []  # padding (start, end) in the open chunk
        self._checks: list[list[tuple[int, bytes]]] = []  # per chunk: (offset, bytes) to match
        self._offsets: list[int] = []  # byte offset of each chunk, then of each run
        self.size = 0

    # ------------------------------------------------------------------ building
    def _align(self, n: int) -> None:
        pad = -self._off % n
        if pad:
            self._pads.append((len(self._buf), len(self._buf) + pad))
        self._buf += bytes(pad)
        self._off += pad

    def _close_chunk(self) -> None:
        """End the constant chunk; keep its non-padding parts (padding is arbitrary)."""
        chunk = bytes(self._buf)
        checks, pos = [], 0
        for start, end in [*self._pads, (len(chunk), len(chunk))]:
            if start > pos:
                checks.append((pos, chunk[pos:start]))
            pos = end
        self._chunks.append(chunk)
        self._checks.append(checks)
        self._buf = bytearray()
        self._pads = []

    def uint32(self, value: int) -> Layout:
        """A constant uint32 (e.g. an empty sequence's length)."""
        self._align(4)
        self._buf += struct.pack("<I", value)
        self._off += 4
        return self

    def int32(self, value: int) -> Layout:
        """A constant int32."""
        self._align(4)
        self._buf += struct.pack("<i", value)
        self._off += 4
        return self

    def uint8(self, value: int) -> Layout:
        """A constant uint8 (or boolean)."""
        self._buf += struct.pack("<B", value)
        self._off += 1
        return self

    def float32s(self, values: Sequence[float]) -> Layout:
        """Constant float32 values (e.g. a std_msgs/ColorRGBA)."""
        self._align(4)
        self._buf += struct.pack(f"<{len(values)}f", *values)
        self._off += 4 * len(values)
        return self

    def string(self, text: str) -> Layout:
        """A constant string."""
        data = text.encode() + b"\x00"
        self.uint32(len(data))
        self._buf += data
        self._off += len(data)
        return self

    def strings(self, texts: Sequence[str]) -> Layout:
        """A constant sequence<string>."""
        self.uint32(len(texts))
        for text in texts:
            self.string(text)
        return self

    def run(self, fmt: str, align: int) -> Layout:
        """Variable fields packed with struct format `fmt` (no byte order mark)."""
        self._align(align)
        self._close_chunk()
        run = struct.Struct("<" + fmt)
        self._runs.append(run)
        self._off += run.size
        return self

    def stamp(self) -> Layout:
        """builtin_interfaces/Time: (sec, nanosec)."""
        return self.run("iI", 4)

    def doubles(self, n: int) -> Layout:
        return self.run(f"{n}d", 8)

    def double_seq(self, n: int) -> Layout:
        """A sequence<double> of fixed length n."""
        self.uint32(n)
        return self.doubles(n) if n else self

    def done(self) -> Layout:
        """Close the layout (the total is padded to a multiple of 4, as rmw does)."""
        self._align(4)
        self._close_chunk()
        offsets = []
        pos = 0
        for k, chunk in enumerate(self._chunks):
            offsets.append(pos)
            pos += len(chunk)
            if k < len(self._runs):
                pos += self._runs[k].size
        run_offsets = [offsets[k] + len(self._chunks[k]) for k in range(len(self._runs))]
        self._offsets = offsets + run_offsets
        self.size = pos
        return self

    # ------------------------------------------------------------------ use
    def pack(self, *runs: Sequence[float | int]) -> bytes:
        """The message's bytes, given the values of each variable run in order."""
        parts: list[bytes] = []
        chunks = self._chunks
        for k, (fmt, values) in enumerate(zip(self._runs, runs, strict=True)):
            parts.append(chunks[k])
            parts.append(fmt.pack(*values))
        parts.append(chunks[-1])
        return b"".join(parts)

    def unpack(self, data: bytes) -> list[tuple[float | int, ...]] | None:
        """The values of each run, or None if `data` does not have this layout (padding
        bytes may hold anything, as rmw leaves them)."""
        if not self.size <= len(data) < self.size + 8:  # serializers may pad the end to 8
            return None
        n_chunks = len(self._chunks)
        for k, checks in enumerate(self._checks):
            base = self._offsets[k]
            for at, expected in checks:
                if data[base + at : base + at + len(expected)] != expected:
                    return None
        return [
            run.unpack_from(data, self._offsets[n_chunks + k]) for k, run in enumerate(self._runs)
        ]
