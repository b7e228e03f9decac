"""BagFile (bags/writer.py): a killed writer loses at most CHUNK_MAX_S of messages, since
chunks reach the file on a size and a time bound from the first message on."""

from __future__ import annotations

from pathlib import Path

from gripper_sim.bags.tools import read_bag_messages, recover_bag
from gripper_sim.bags.writer import CHUNK_MAX_S, BagFile, typestore

TS = typestore()


def _state(k: int) -> bytes:
    msg = TS.types["std_msgs/msg/UInt32"](data=k)
    return bytes(TS.serialize_cdr(msg, "std_msgs/msg/UInt32"))


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def _mcap(bag: BagFile) -> Path:
    return bag.path / f"{bag.path.name}.mcap"


def test_a_chunk_reaches_the_file_once_its_first_message_is_chunk_max_s_old(
    tmp_path: Path,
) -> None:
    bag = BagFile(tmp_path / "b")
    clock = Clock()
    bag._clock = clock
    bag.add("/n", "std_msgs/msg/UInt32")
    bag.write("/n", 1, _state(1))
    size0 = _mcap(bag).stat().st_size
    assert size0 < 100  # the header at most: the chunk is still in memory
    clock.now += CHUNK_MAX_S / 2
    bag.write("/n", 2, _state(2))
    assert not bag.flush_due() and _mcap(bag).stat().st_size == size0
    clock.now += CHUNK_MAX_S / 2
    assert bag.flush_due()  # idle: the writer thread's call
    size1 = _mcap(bag).stat().st_size
    assert size1 > size0 and bag.flushes == 1
    clock.now += 10 * CHUNK_MAX_S
    assert not bag.flush_due()  # nothing pending: nothing to do
    clock.now += 1
    bag.write("/n", 3, _state(3))  # a new chunk starts its own clock
    assert _mcap(bag).stat().st_size == size1
    clock.now += CHUNK_MAX_S
    bag.write("/n", 4, _state(4))  # checked on every write, too
    assert _mcap(bag).stat().st_size > size1 and bag.flushes == 2
    bag.close()


def test_a_killed_writers_file_holds_every_flushed_message(tmp_path: Path) -> None:
    """What reached the file before a kill (no close, no summary) is read back by
    bag-recover's reader."""
    bag = BagFile(tmp_path / "k")
    clock = Clock()
    bag._clock = clock
    bag.add("/n", "std_msgs/msg/UInt32")
    for k in range(30):
        bag.write("/n", k, _state(k))
        clock.now += CHUNK_MAX_S / 4
    # never closed: as after SIGKILL. At most the last CHUNK_MAX_S of messages is lost.
    report = recover_bag(bag.path, tmp_path / "recovered")
    kept = report.counts["/n"]
    assert 30 - 4 <= kept <= 30
    times = [log_ns for _, _, log_ns, _ in read_bag_messages(tmp_path / "recovered")]
    assert times == list(range(kept))
