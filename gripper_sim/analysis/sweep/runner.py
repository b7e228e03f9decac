"""Running a sweep: resume from the store, compute what is missing, report progress."""

from __future__ import annotations

import fcntl
import json
import os
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from ...errors import InputError
from .evaluators import Evaluator, LocalEvaluator
from .spec import SweepPoint, SweepSpec, model_hash
from .store import INDEX_FILE, POINTS_FILE, PointResult, PointStore

#: What a sweep directory held before a run: nothing, this sweep, this sweep computed by
#: another version of the model, or another sweep.
Previous = Literal["none", "same", "model", "other"]


__all__ = [
    "Previous",
    "SweepResult",
    "SweepStart",
    "DirectoryLock",
    "stale_count",
    "write_json_atomic",
    "run_sweep",
]


# --------------------------------------------------------------------------- running
@dataclass(frozen=True)
class SweepResult:
    """Every point's result in plan order, and how the run went."""

    spec: SweepSpec
    results: tuple[PointResult, ...]
    reused: int
    computed: int
    damaged_lines: int
    previous: Previous  # what the directory held before
    executor: str
    wall_time: float  # s

    @property
    def best(self) -> PointResult:
        """The point of highest SGR (the first of equals)."""
        return max(self.results, key=lambda r: (r.sgr, -r.point.index))

    def summary(self) -> dict[str, Any]:
        """JSON-ready: definition, every point and the best, values in SI."""

        def row(r: PointResult) -> dict[str, Any]:
            return {
                "index": r.point.index,
                "values": dict(r.point.values),
                "sgr": r.sgr,
                "mean_grasp_time": r.summary.get("mean_grasp_time"),
                "counts": r.counts,
                "n_starts": r.summary.get("n_starts"),
                "grid_step": r.point.grid_step,
                "reused": r.reused,
                "key": r.point.key,
            }

        return {
            **self.spec.describe(),
            "units": "si",
            "n_points": len(self.results),
            "reused": self.reused,
            "computed": self.computed,
            "damaged_lines": self.damaged_lines,
            "previous": self.previous,
            "executor": self.executor,
            "wall_time": self.wall_time,
            "best": row(self.best),
            "points": [row(r) for r in self.results],
        }


@dataclass(frozen=True)
class SweepStart:
    """What `run_sweep` found before computing (passed to its `on_start`)."""

    directory: Path
    points_file: Path
    total: int
    reused: int
    damaged_lines: int
    previous: Previous
    cleared: bool  # resume=False removed the stored points
    executor: str
    stale: int  # stored points of another model version (source hash), never reused


class DirectoryLock:
    """An exclusive lock on a sweep directory (refuses a second writer)."""

    def __init__(self, directory: Path) -> None:
        self.path = directory / ".lock"
        self.fd = -1

    def __enter__(self) -> DirectoryLock:
        self.fd = os.open(self.path, os.O_CREAT | os.O_RDWR, 0o644)
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(self.fd)
            raise InputError(
                "--out", str(self.path.parent), "is in use by another running sweep"
            ) from None
        return self

    def __exit__(self, *exc: object) -> None:
        fcntl.flock(self.fd, fcntl.LOCK_UN)
        os.close(self.fd)


def _previous(index: Path, spec: dict[str, Any]) -> Previous:
    try:
        old = json.loads(index.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return "none"
    if old == spec:
        return "same"
    if isinstance(old, dict) and {**old, "model": spec["model"]} == spec:
        return "model"
    return "other"


def stale_count(records: Mapping[str, Mapping[str, Any]]) -> int:
    """Stored records computed by another version of the model (never reused)."""
    return sum(1 for r in records.values() if r.get("model") != model_hash())


def write_json_atomic(path: Path, doc: Any) -> None:
    """Write `doc` as JSON to `path` via a temporary file and a rename."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    os.replace(tmp, path)


def run_sweep(
    spec: SweepSpec,
    out: str | Path,
    *,
    resume: bool = True,
    evaluator: Evaluator | None = None,
    progress: bool | None = None,
    on_point: Callable[[PointResult], None] | None = None,
    on_start: Callable[[SweepStart], None] | None = None,
) -> SweepResult:
    """Compute every point of `spec` not already stored in `out` (unless resume=False).

    Validation (every point's inputs and grid) happens before anything is written.
    `on_start` gets what was found (reuse) before any computation; `on_point` is called
    after each newly computed point has been stored.
    `progress`: tqdm bar on stderr (None: only when stderr is a terminal).
    """
    from tqdm import tqdm

    points = spec.plan()
    directory = Path(out)
    if directory.exists() and not directory.is_dir():
        raise InputError("--out", str(directory), "exists and is not a directory")
    ev = evaluator if evaluator is not None else LocalEvaluator()
    t0 = time.perf_counter()
    directory.mkdir(parents=True, exist_ok=True)
    with DirectoryLock(directory):
        store = PointStore(directory / POINTS_FILE)
        if not resume:
            store.reset()
        stored, damaged = store.load()
        desc = spec.describe()
        previous = _previous(directory / INDEX_FILE, desc)
        write_json_atomic(directory / INDEX_FILE, desc)
        results: dict[int, PointResult] = {}
        todo: dict[str, list[SweepPoint]] = {}
        for p in points:
            rec = stored.get(p.key)
            if rec is not None:
                results[p.index] = PointResult(p, rec["summary"], reused=True)
            else:
                todo.setdefault(p.key, []).append(p)
        reused = len(results)
        if on_start is not None:
            on_start(
                SweepStart(
                    directory,
                    store.path,
                    len(points),
                    reused,
                    damaged,
                    previous,
                    not resume,
                    ev.description,
                    stale_count(stored),
                )
            )
        bar = tqdm(
            total=len(points),
            initial=reused,
            file=sys.stderr,
            unit="pt",
            desc="sweep",
            disable=(not sys.stderr.isatty()) if progress is None else not progress,
            dynamic_ncols=True,
        )
        try:
            for p, summary in ev.evaluate([ps[0] for ps in todo.values()]):
                store.append(p, summary)
                for same in todo[p.key]:
                    res = PointResult(same, summary, reused=False)
                    results[same.index] = res
                    bar.update(1)
                    if on_point is not None:
                        on_point(res)
                bar.set_postfix_str(f"last SGR {float(summary['sgr']):.4f}", refresh=False)
        finally:
            bar.close()
    return SweepResult(
        spec=spec,
        results=tuple(results[p.index] for p in points),
        reused=reused,
        computed=len(points) - reused,
        damaged_lines=damaged,
        previous=previous,
        executor=ev.description,
        wall_time=time.perf_counter() - t0,
    )
