"""Lockstep flow control (nodes/recorder_gate.py): the sim waits for lagging recorders,
not for silent ones, and never when the window is 0."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from gripper_sim.nodes.recorder_gate import STALE_S, RecorderGate

MS = 1_000_000


def test_no_recorder_never_waits() -> None:
    gate = RecorderGate()
    assert gate.may_step(10_000 * MS, 250 * MS, 0.0)
    assert gate.waits == 0


def test_waits_for_a_recorder_beyond_the_window_until_it_catches_up() -> None:
    gate = RecorderGate()
    gate.heard("/recorder", 100 * MS)
    assert gate.may_step(350 * MS, 250 * MS, 0.0)  # exactly the window behind: fine
    assert not gate.may_step(351 * MS, 250 * MS, 0.0)
    assert not gate.may_step(351 * MS, 250 * MS, 1.0)
    gate.heard("/recorder", 120 * MS)
    assert gate.may_step(351 * MS, 250 * MS, 1.5)
    assert gate.waits == 2


def test_the_slowest_recorder_decides() -> None:
    gate = RecorderGate()
    gate.heard("/fast", 1_000 * MS)
    gate.heard("/slow", 10 * MS)
    assert not gate.may_step(1_001 * MS, 250 * MS, 0.0)
    gate.heard("/slow", 800 * MS)
    assert gate.may_step(1_001 * MS, 250 * MS, 0.1)


def test_a_silent_recorder_stops_counting_after_stale_s_of_waiting_and_counts_again() -> None:
    gate = RecorderGate()
    gate.heard("/recorder", 0)
    assert not gate.may_step(300 * MS, 250 * MS, 100.0)  # the wait starts now, not at 0 s
    assert not gate.may_step(300 * MS, 250 * MS, 100.0 + STALE_S)
    assert gate.may_step(300 * MS, 250 * MS, 100.1 + STALE_S)
    assert gate.newly_stale == ["/recorder"]
    assert gate.may_step(5_000 * MS, 250 * MS, 200.0)  # stale: ignored
    gate.heard("/recorder", 4_000 * MS)  # it speaks again: waited for again
    assert not gate.may_step(5_000 * MS, 250 * MS, 201.0)


def test_window_zero_never_waits() -> None:
    gate = RecorderGate()
    gate.heard("/recorder", 0)
    assert gate.may_step(10**12, 0, 0.0)


def test_progress_never_goes_back_for_one_recorder() -> None:
    gate = RecorderGate()
    gate.heard("/recorder", 500 * MS)
    gate.heard("/recorder", 100 * MS)  # a repaired old announcement arriving late
    assert gate.may_step(750 * MS, 250 * MS, 0.0)


@given(
    taken=st.lists(st.integers(0, 10_000), min_size=1, max_size=5),
    next_tick=st.integers(0, 20_000),
    window=st.integers(1, 1_000),
)
def test_may_step_iff_every_recorder_is_within_the_window(
    taken: list[int], next_tick: int, window: int
) -> None:
    gate = RecorderGate()
    for i, t in enumerate(taken):
        gate.heard(f"/r{i}", t * MS)
    expected = all(t >= next_tick - window for t in taken)
    assert gate.may_step(next_tick * MS, window * MS, 0.0) == expected
