"""Lockstep flow control (protocol/recorder_gate.py): the sim waits for lagging recorders
however long they take, stops waiting only for one that left the ROS graph, and never
waits when the window is 0."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from gripper_sim.protocol.recorder_gate import (
    MIN_WINDOW,
    PROGRESS_EVERY,
    Announcer,
    RecorderGate,
    window_error,
)

MS = 1_000_000


def test_no_recorder_never_waits() -> None:
    gate = RecorderGate()
    assert gate.may_step(10_000 * MS, 250 * MS)
    assert gate.waits == 0


def test_waits_for_a_recorder_beyond_the_window_until_it_catches_up() -> None:
    gate = RecorderGate()
    gate.heard("/recorder", 100 * MS)
    assert gate.may_step(350 * MS, 250 * MS)  # exactly the window behind: fine
    assert not gate.may_step(351 * MS, 250 * MS)
    assert not gate.may_step(351 * MS, 250 * MS)
    gate.heard("/recorder", 120 * MS)
    assert gate.may_step(351 * MS, 250 * MS)
    assert gate.waits == 2


def test_the_slowest_recorder_decides() -> None:
    gate = RecorderGate()
    gate.heard("/fast", 1_000 * MS)
    gate.heard("/slow", 10 * MS)
    assert not gate.may_step(1_001 * MS, 250 * MS)
    gate.heard("/slow", 800 * MS)
    assert gate.may_step(1_001 * MS, 250 * MS)


def test_a_silent_recorder_is_waited_for_until_it_leaves_the_graph() -> None:
    """No clock: a recorder starved of CPU for any time is still waited for; once it was
    in the graph and is no longer (killed, stopped), it is dropped."""
    gate = RecorderGate()
    gate.heard("/recorder", 0)
    assert gate.present(["/recorder", "/other"]) == []
    for _ in range(1_000):
        assert not gate.may_step(300 * MS, 250 * MS)
    assert gate.present(["/recorder"]) == []
    assert not gate.may_step(300 * MS, 250 * MS)
    assert gate.present([]) == ["/recorder"]
    assert gate.may_step(5_000 * MS, 250 * MS)
    assert gate.recorders == {}
    gate.heard("/recorder", 4_000 * MS)  # a new recorder of that name: waited for again
    assert not gate.may_step(5_000 * MS, 250 * MS)


def test_a_recorder_heard_before_discovery_is_kept() -> None:
    """Its announcement can arrive before the graph lists its publisher: not dropped."""
    gate = RecorderGate()
    gate.heard("/recorder", 0)
    assert gate.present([]) == []
    assert not gate.may_step(300 * MS, 250 * MS)
    assert gate.present(["/recorder"]) == []
    assert gate.present([]) == ["/recorder"]


def test_announcer_announces_every_progress_every_and_when_time_goes_back() -> None:
    a = Announcer()
    assert not a.took(5 * MS, 3)
    assert a.took(9 * MS, PROGRESS_EVERY - 3)
    assert a.announced() == 9 * MS and not a.due()
    assert a.took(1 * MS)  # sim time goes back (a new sim): at once
    assert a.announced() == 1 * MS


def test_window_zero_never_waits() -> None:
    gate = RecorderGate()
    gate.heard("/recorder", 0)
    assert gate.may_step(10**12, 0)


def test_progress_never_goes_back_for_one_recorder() -> None:
    gate = RecorderGate()
    gate.heard("/recorder", 500 * MS)
    gate.heard("/recorder", 100 * MS)  # a repaired old announcement arriving late
    assert gate.may_step(750 * MS, 250 * MS)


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
    assert gate.may_step(next_tick * MS, window * MS) == expected


def test_window_error_names_what_is_allowed() -> None:
    assert window_error(0) is None and window_error(MIN_WINDOW) is None
    assert window_error(100_000) is None
    for bad in (1, MIN_WINDOW - 1, 100_001, -5):
        reason = window_error(bad)
        assert reason is not None and f"{MIN_WINDOW}..100000" in reason


def _run(window: int, dt_ns: int, ticks: int, lag: int) -> int:
    """A lockstep sim and a recorder that takes each state `lag` ticks after it is
    published (0: at once), announcing by the real Announcer rule; the 0.1 s timer never
    fires (the worst case). The number of ticks the sim had to hold back."""
    gate, announcer = RecorderGate(), Announcer()
    gate.heard("/recorder", -1)
    held = 0
    published: list[int] = []
    for k in range(ticks):
        stamp = k * dt_ns
        while not gate.may_step(stamp, window * dt_ns):
            held += 1
            if len(published) == 0:
                raise AssertionError("deadlock")
            taken = published.pop(0)  # the recorder catches up one state
            if announcer.took(taken):
                gate.heard("/recorder", announcer.announced())
        published.append(stamp)
        while len(published) > lag:
            taken = published.pop(0)
            if announcer.took(taken):
                gate.heard("/recorder", announcer.announced())
    return held


@given(
    window=st.integers(MIN_WINDOW, 2_000),
    dt_us=st.sampled_from([10, 50, 100, 1_000, 10_000]),
)
def test_a_recorder_that_keeps_up_never_holds_the_sim_back(window: int, dt_us: int) -> None:
    """Whatever dt, a window of at least MIN_WINDOW ticks never waits for a recorder that
    takes every state as it comes (announcing by count, not by sim time)."""
    assert _run(window, dt_us * 1_000, 5 * window, lag=0) == 0


@given(window=st.integers(MIN_WINDOW, 500), lag=st.integers(0, 2_000))
def test_a_lagging_recorder_is_never_more_than_the_window_behind(window: int, lag: int) -> None:
    """The sim holds back exactly as much as needed: a recorder `lag` ticks behind makes
    it wait only when the lag exceeds the window (less the announcement granularity)."""
    held = _run(window, 1_000_000, 3_000, lag)
    if lag + PROGRESS_EVERY <= window:
        assert held == 0
    elif lag > window:
        assert held > 0
