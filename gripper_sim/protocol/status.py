"""The key/value messages of the node protocol, ROS-free: their keys and typed codecs.

sim_node's /trial/status, grasp_controller's /grasp/phase and /grasp/outcome are
diagnostic_msgs/DiagnosticStatus messages whose key/values are strings. This module is
the one place that names the keys and turns the strings into typed values, so that the
nodes, the client, the sweep and the bag tools read a trial id from a field (never from
a service's response text).

Identity: every trial has an id (1, 2, ...: /trial/status `trial_id`) and, when a client
asked for it, the request id it asked with (`request_id`, sim_node parameter
`trial_request`); the controller copies both into /grasp/phase (`sim_trial_id`,
`sim_request_id`) and /grasp/outcome (`trial_id`, `request_id`).

Counts: /trial/status carries `published:<topic>`, the number of messages sim_node has
published on <topic> in the current trial so far, for every per-trial topic; the last
status of a trial (the one at its end, or the one sim_node publishes before the next
trial when more came after the end) is final.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = [
    "READY",
    "RUNNING",
    "ENDED",
    "TRIAL_ID",
    "STATE",
    "REQUEST_ID",
    "SIM_TRIAL_ID",
    "SIM_STATE",
    "SIM_REQUEST_ID",
    "PUBLISHED_PREFIX",
    "encode",
    "published_key",
    "published_counts",
    "TrialStatus",
    "GraspPhase",
    "GraspOutcome",
]

READY, RUNNING, ENDED = "ready", "running", "ended"
#: Keys of /trial/status (besides the GraspInputs fields, protocol.parameters)
TRIAL_ID = "trial_id"
STATE = "state"
REQUEST_ID = "request_id"
TERMINATION = "termination"
TRIAL_START_NS = "trial_start_ns"
PENDING = "pending"
#: Keys of /grasp/phase that say which sim trial the controller saw last
SIM_TRIAL_ID = "sim_trial_id"
SIM_STATE = "sim_state"
SIM_REQUEST_ID = "sim_request_id"
#: Key prefix of sim_node's per-topic message counts in /trial/status
PUBLISHED_PREFIX = "published:"


def encode(value: Any) -> str:
    """The string of a key/value: floats as their exact repr, sequences comma-joined."""
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, list | tuple):
        return ",".join(encode(v) for v in value)
    return str(value)


def published_key(topic: str) -> str:
    return PUBLISHED_PREFIX + topic


def published_counts(values: Mapping[str, str]) -> dict[str, int]:
    """The `published:<topic>` counts of a /trial/status ({} if it has none; a value that
    is not a non-negative decimal integer is left out)."""
    out: dict[str, int] = {}
    for key, value in values.items():
        topic = key[len(PUBLISHED_PREFIX) :]
        if key.startswith(PUBLISHED_PREFIX) and topic.startswith("/") and value.strip().isdecimal():
            out[topic] = int(value)
    return out


def _trial_id(values: Mapping[str, str], key: str) -> int:
    """A trial id field (ValueError when missing or not a decimal integer >= 0)."""
    text = values.get(key, "")
    if not text.isdecimal():
        raise ValueError(f"{key} = {text!r}: need a trial id (decimal integer)")
    return int(text)


@dataclass(frozen=True)
class TrialStatus:
    """The identity fields of one /trial/status."""

    trial_id: int
    state: str  # READY | RUNNING | ENDED
    request_id: str  # '' when no client asked for the trial by id
    trial_start_ns: int  # sim time of the trial's first state
    pending: tuple[str, ...]  # parameters changed since the trial was set up
    published: Mapping[str, int]

    @classmethod
    def from_values(cls, values: Mapping[str, str]) -> TrialStatus:
        """ValueError when a field is missing or malformed."""
        state = values.get(STATE, "")
        if state not in (READY, RUNNING, ENDED):
            raise ValueError(f"{STATE} = {state!r}: need ready, running or ended")
        return cls(
            trial_id=_trial_id(values, TRIAL_ID),
            state=state,
            request_id=values.get(REQUEST_ID, ""),
            trial_start_ns=int(values.get(TRIAL_START_NS, "0")),
            pending=tuple(p for p in values.get(PENDING, "").split(",") if p),
            published=published_counts(values),
        )


@dataclass(frozen=True)
class GraspPhase:
    """The identity fields of one /grasp/phase: the controller's state, the trial it
    grasps (0: none yet) and the sim trial it saw last."""

    state: str  # idle | grasping | finishing | opening
    trial_id: int
    sim_trial_id: int | None
    sim_request_id: str

    @classmethod
    def from_values(cls, values: Mapping[str, str]) -> GraspPhase:
        sim = values.get(SIM_TRIAL_ID, "")
        return cls(
            state=values.get(STATE, ""),
            trial_id=_trial_id(values, TRIAL_ID),
            sim_trial_id=_trial_id(values, SIM_TRIAL_ID) if sim else None,
            sim_request_id=values.get(SIM_REQUEST_ID, ""),
        )


@dataclass(frozen=True)
class GraspOutcome:
    """The outcome of one grasp, as /grasp/outcome reports it (SI units, frame `palm`)."""

    trial_id: int
    outcome: str  # enveloping | non_enveloping | failed
    reason: str
    termination: str  # motors_off | left_workspace | time_cap | reset
    start: tuple[float, float]  # m
    final: tuple[float, float, float]  # x, y (m), theta (rad)
    time: float  # s of sim time
    steps: int
    contacts: tuple[str, ...]
    request_id: str = ""  # the sim trial's request id ('' if none)

    @classmethod
    def from_values(cls, v: Mapping[str, str]) -> GraspOutcome:
        """KeyError / ValueError when a field is missing or malformed."""
        return cls(
            trial_id=_trial_id(v, TRIAL_ID),
            outcome=v["outcome"],
            reason=v["reason"],
            termination=v["termination"],
            start=(float(v["start_x"]), float(v["start_y"])),
            final=(float(v["final_x"]), float(v["final_y"]), float(v["final_theta"])),
            time=float(v["time"]),
            steps=int(v["steps"]),
            contacts=tuple(c for c in v["contacts"].split(",") if c),
            request_id=v.get(REQUEST_ID, ""),
        )

    def values(self) -> dict[str, str]:
        """The key/values of this outcome (the inverse of `from_values`)."""
        return {
            "outcome": self.outcome,
            "reason": self.reason,
            "termination": self.termination,
            TRIAL_ID: encode(self.trial_id),
            REQUEST_ID: self.request_id,
            "start_x": encode(self.start[0]),
            "start_y": encode(self.start[1]),
            "final_x": encode(self.final[0]),
            "final_y": encode(self.final[1]),
            "final_theta": encode(self.final[2]),
            "time": encode(self.time),
            "steps": encode(self.steps),
            "contacts": ",".join(self.contacts),
        }

    def starts_at(self, start: Sequence[float]) -> bool:
        """The grasp started at `start` (m), exactly (the sim reports the floats it used)."""
        return len(start) == 2 and all(
            math.isfinite(a) and a == b for a, b in zip(self.start, start, strict=True)
        )
