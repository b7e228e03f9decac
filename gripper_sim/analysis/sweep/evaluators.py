"""Evaluators: where the points are computed (all local cores, or one task each on a Dask
cluster).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any, Protocol

from ...errors import GripperSimError, InputError
from ...model.params import GraspInputs
from .spec import SweepPoint, _jsonable, model_hash

#: Environment variable naming a Dask scheduler; `--scheduler` overrides it.
SCHEDULER_ENV = "GRIPPER_SIM_SCHEDULER"


__all__ = [
    "SCHEDULER_ENV",
    "ComputeFn",
    "compute_point",
    "Evaluator",
    "LocalEvaluator",
    "DaskEvaluator",
    "evaluator_for",
]


# --------------------------------------------------------------------------- evaluators
ComputeFn = Callable[[GraspInputs, float], dict[str, Any]]


def compute_point(inputs: GraspInputs, grid_step: float) -> dict[str, Any]:
    """One grid evaluation on this machine: SGRResult.summary() plus the model hash."""
    from ..sgr import compute_sgr

    summary = compute_sgr(inputs, grid_step).summary()
    summary["model"] = model_hash()
    return summary


class Evaluator(Protocol):
    """Runs grid evaluations and yields each (point, summary) as it finishes."""

    description: str

    def evaluate(
        self, points: Sequence[SweepPoint]
    ) -> Iterator[tuple[SweepPoint, dict[str, Any]]]: ...

    def close(self) -> None: ...


class LocalEvaluator:
    """Points one after another, each on every local core (compute_sgr is parallel)."""

    description = "local"

    def __init__(self, compute: ComputeFn = compute_point) -> None:
        self.compute = compute

    def evaluate(self, points: Sequence[SweepPoint]) -> Iterator[tuple[SweepPoint, dict[str, Any]]]:
        for p in points:
            yield p, self.compute(p.inputs, p.grid_step)

    def close(self) -> None:
        return None


def _dask_task(
    inputs_si: dict[str, Any], grid_step: float, threads: Mapping[str, int], fixed: int | None
) -> dict[str, Any]:
    """One grid point on a Dask worker, with a numba thread count fit for that worker."""
    import numba

    n = fixed
    if n is None:
        try:
            from distributed import get_worker

            n = threads.get(get_worker().address, 1)
        except (ImportError, ValueError):
            n = 1
    n = max(1, min(int(n), int(numba.config.NUMBA_NUM_THREADS)))  # type: ignore[attr-defined]
    before = numba.get_num_threads()
    numba.set_num_threads(n)  # thread-local: affects only this task's launches
    try:
        summary = compute_point(GraspInputs.from_mapping(inputs_si, units="si"), grid_step)
    finally:
        numba.set_num_threads(before)
    summary["numba_threads"] = n
    return summary


class DaskEvaluator:
    """Each point is one task on a Dask distributed cluster; results arrive as completed.

    Numba threads per task: `task_threads` if given, else each worker host's cores
    divided by the worker threads on that host (at least 1), so that the workers of one
    host together use its cores once.
    """

    def __init__(
        self, address: str, task_threads: int | None = None, timeout: float = 10.0
    ) -> None:
        if task_threads is not None and task_threads < 1:
            raise InputError("--task-threads", task_threads, "must be >= 1")
        try:
            from distributed import Client
        except ImportError:  # pragma: no cover - distributed is a runtime requirement
            raise GripperSimError("the Dask scheduler needs the 'distributed' package") from None
        self.address = address
        self.task_threads = task_threads
        try:
            self.client = Client(address, timeout=timeout, set_as_default=False)
        except (ValueError, TypeError) as exc:
            msg = f"is not a scheduler address ({exc})"
            raise InputError("--scheduler", address, msg) from None
        except (OSError, TimeoutError) as exc:
            msg = f"cannot connect to the Dask scheduler {address}: {exc}"
            raise GripperSimError(msg) from None
        self.description = f"dask {address}"

    def _threads(self) -> dict[str, int]:
        workers: dict[str, Any] = self.client.scheduler_info(n_workers=-1)["workers"]
        cores: dict[str, int] = self.client.run(os.cpu_count, on_error="ignore")
        per_host: dict[str, int] = {}
        for info in workers.values():
            host = str(info.get("host"))
            per_host[host] = per_host.get(host, 0) + int(info.get("nthreads", 1))
        out: dict[str, int] = {}
        for addr, info in workers.items():
            c = cores.get(addr)
            share = per_host.get(str(info.get("host")), 1)
            out[addr] = max(1, int(c) // max(share, 1)) if isinstance(c, int) else 1
        return out

    def evaluate(self, points: Sequence[SweepPoint]) -> Iterator[tuple[SweepPoint, dict[str, Any]]]:
        from distributed import as_completed

        if not points:
            return
        threads = self._threads() if self.task_threads is None else {}
        by_key: dict[str, SweepPoint] = {}
        futures = []
        for p in points:
            fut = self.client.submit(
                _dask_task,
                _jsonable(p.inputs),
                p.grid_step,
                threads,
                self.task_threads,
                key=f"gripper-sim-sgr-{p.key}",
            )
            by_key[str(fut.key)] = p
            futures.append(fut)
        try:
            done = as_completed(futures, loop=self.client.loop, with_results=True)
            for fut, summary in done:
                if summary.get("model") != model_hash():
                    raise GripperSimError(
                        f"a Dask worker runs another gripper_sim model (source hash "
                        f"{summary.get('model')} vs {model_hash()} here); install the same version"
                    )
                yield by_key[str(fut.key)], summary
        finally:
            self.client.cancel([f for f in futures if not f.done()])

    def close(self) -> None:
        self.client.close()


def evaluator_for(scheduler: str | None, task_threads: int | None = None) -> Evaluator:
    """`--scheduler` (or $GRIPPER_SIM_SCHEDULER; "local" forces local) -> an Evaluator."""
    address = scheduler if scheduler is not None else os.environ.get(SCHEDULER_ENV) or None
    if address is None or address.strip().lower() == "local":
        return LocalEvaluator()
    return DaskEvaluator(address.strip(), task_threads)
