"""sim_node's trial services (std_srvs/Trigger): `~/reset`, `~/pause`, `~/resume`, `~/step`
(docs/ROS.md, "Topics and services"). Each handler runs under the node's lock and answers
success and a sentence; a refusal changes nothing."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

from rclpy.node import Node
from std_srvs.srv import Trigger

from ..errors import InputError
from ..model.session import TrialSession
from .sim_parameters import trial_refusal

__all__ = ["TrialServices"]


def _answer(response: Trigger.Response, success: bool, message: str) -> Trigger.Response:
    response.success, response.message = success, message
    return response


class TrialServices:
    """The services of `node` over its `session`: `reset()` opens a new trial with the
    current inputs (InputError: refused), `changed()` publishes the trial's status,
    `wake()` lets the loops tick again, `step_count()` is the `step_count` parameter."""

    def __init__(
        self,
        node: Node,
        lock: threading.RLock,
        session: TrialSession,
        *,
        reset: Callable[[], None],
        changed: Callable[[], None],
        wake: Callable[[], None],
        step_count: Callable[[], int],
    ) -> None:
        self._lock, self._session = lock, session
        self._reset, self._changed, self._wake, self._step_count = reset, changed, wake, step_count
        node.create_service(Trigger, "~/reset", self._on_reset)
        node.create_service(Trigger, "~/pause", self._on_pause)
        node.create_service(Trigger, "~/resume", self._on_resume)
        node.create_service(Trigger, "~/step", self._on_step)

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Any:
        with self._lock:
            why = trial_refusal(self._session)
            if why is not None:
                return _answer(response, False, why)
            try:
                self._reset()
            except InputError as exc:
                return _answer(response, False, f"{exc.field} = {exc.value!r}: {exc.allowed}")
            x, y = self._session.inputs.x_i, self._session.inputs.y_i
            trial = self._session.trial_id
            return _answer(response, True, f"trial {trial} ready: object at x={x!r} y={y!r} m")

    def _on_pause(self, request: Trigger.Request, response: Trigger.Response) -> Any:
        with self._lock:
            if not self._session.pause():
                return _answer(response, False, "already paused")
            self._changed()
            return _answer(response, True, f"paused at t={self._session.engine.t!r} s")

    def _on_resume(self, request: Trigger.Request, response: Trigger.Response) -> Any:
        with self._lock:
            if not self._session.resume():
                return _answer(response, False, "not paused")
            self._changed()
            self._wake()
            return _answer(response, True, "resumed")

    def _on_step(self, request: Trigger.Request, response: Trigger.Response) -> Any:
        with self._lock:
            if not self._session.paused:
                why = "not paused: ~/step runs ticks only while paused (~/pause)"
                return _answer(response, False, why)
            n = self._step_count()
            budget = self._session.grant(n)
            self._wake()
            return _answer(response, True, f"stepping {n} ticks ({budget} to go)")
