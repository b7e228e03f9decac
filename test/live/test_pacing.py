"""The real-time loop's tick record (live/pacing.py): starts, work durations, gaps, the
period statistics, and the .npz `timing_log` file."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from gripper_sim.live import pacing
from gripper_sim.live.pacing import TickLog, period_stats, sleep_until


def test_starts_and_work_survive_chunk_boundaries(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(pacing, "_CHUNK", 7)
    log = TickLog()
    for k in range(30):
        log.add(1_000_000 * k)
        if k % 3:  # some ticks never report their end: work 0
            log.done(1_000_000 * k + 100 * k)
    assert log.total == 30
    assert np.array_equal(log.starts(), 1_000_000 * np.arange(30))
    expected = np.array([0 if k % 3 == 0 else 100 * k for k in range(30)])
    assert np.array_equal(log.work(), expected)
    path = tmp_path / "ticks.npz"
    log.save(path)
    saved = np.load(path)
    assert np.array_equal(saved["starts"], log.starts())
    assert np.array_equal(saved["work"], expected)
    assert saved["gaps"].size == 0


def test_gaps_split_the_record_and_recent_stays_after_the_latest_gap(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(pacing, "_CHUNK", 4)
    log = TickLog()
    for k in range(5):
        log.add(k)
    log.gap()
    log.gap()  # a second gap at the same place is one gap
    for k in range(10, 13):
        log.add(k)
    assert [s.tolist() for s in log.segments()] == [[0, 1, 2, 3, 4], [10, 11, 12]]
    assert log.recent(10).tolist() == [10, 11, 12]
    assert log.recent(2).tolist() == [11, 12]


def test_period_stats_counts_late_ticks() -> None:
    period = 1_000_000
    starts = np.cumsum([0] + [period] * 98 + [2 * period]).astype(np.int64)
    stats = period_stats(starts, period)
    assert stats["ticks"] == 99
    assert stats["late"] == 1 and stats["late_fraction"] == 1 / 99
    assert stats["p50_ms"] == 1.0 and stats["max_ms"] == 2.0
    assert period_stats(starts[:1], period)["late"] == 0.0


def test_sleep_until_never_returns_early() -> None:
    for delay_ns in (0, 50_000, 300_000, 2_000_000):
        deadline = time.perf_counter_ns() + delay_ns
        sleep_until(deadline)
        assert time.perf_counter_ns() >= deadline
