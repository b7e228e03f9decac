"""One clock in a bag: read with the `mcap` package, every message that has a header stamp
(or is a /clock, or a sequence of stamped messages such as MarkerArray and TFMessage) must
have log time == that stamp."""

from __future__ import annotations

from pathlib import Path
from typing import Any

__all__ = ["stamp_mismatches"]


def _stamp(msg: Any) -> int | None:
    firsts = [(getattr(msg, f, None) or [None])[0] for f in ("markers", "transforms")]
    for holder in (msg, *firsts):
        if holder is None:
            continue
        header = getattr(holder, "header", None)
        if header is not None:
            return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)
    clock = getattr(msg, "clock", None)
    if clock is not None and hasattr(clock, "nanosec"):
        return int(clock.sec) * 1_000_000_000 + int(clock.nanosec)
    return None


def stamp_mismatches(bag: Path) -> tuple[int, list[tuple[str, int, int]]]:
    """(stamped messages checked, [(topic, log time, stamp)] of those that differ)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    checked = 0
    wrong: list[tuple[str, int, int]] = []
    for path in sorted(Path(bag).glob("*.mcap")):
        with path.open("rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for _, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
                stamp = _stamp(decoded)
                if stamp is None:
                    continue
                checked += 1
                if stamp != message.log_time:
                    wrong.append((channel.topic, message.log_time, stamp))
    return checked, wrong
