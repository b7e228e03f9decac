"""sim_node's own parameters (besides the GraspInputs fields of ros.parameters): the table
of names, defaults and descriptors, and the checks of the values a parameter change may
bring. docs/ROS.md ("sim_node") has the same table."""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.parameter import Parameter

from ..errors import InputError
from ..model.params import GraspInputs
from ..model.session import RUNNING, TrialSession
from ..protocol.parameters import FIELDS, START_FIELDS
from ..protocol.recorder_gate import window_error
from .parameters import apply_changes, refusal
from .publication import ENV as PUBLICATION_ENV
from .publication import publication_mode_for

__all__ = [
    "MODES",
    "DEFAULT_MODE",
    "CONTACT_TOPICS",
    "NODE_PARAMETERS",
    "TRIAL_REQUEST",
    "value_error",
    "check_changes",
    "trial_refusal",
    "publication_note",
]

MODES = ("realtime", "lockstep")
DEFAULT_MODE = "realtime"
CONTACT_TOPICS = ("touching", "all", "none")
TRIAL_REQUEST = "trial_request"


def value_error(name: str, value: Any) -> str | None:
    """Why `value` is not allowed for sim_node parameter `name` beyond its descriptor's
    range (None: allowed): the text of an InputError or a refused parameter change."""
    if name == "mode" and value not in MODES:
        return "must be 'realtime' or 'lockstep'"
    if name == "contact_topics" and value not in CONTACT_TOPICS:
        return "must be 'touching', 'all' or 'none'"
    if name == "recorder_window":
        return window_error(int(value))
    return None


def check_changes(
    params: Sequence[Parameter], inputs: GraspInputs, running: bool, trial_id: int
) -> tuple[GraspInputs, dict[str, Any], str | None]:
    """A parameter change to sim_node, checked as a whole: the GraspInputs after it, the
    new values by name, and why it is refused (None: it is not). While trial `trial_id`
    is `running`, only the start and the node's own parameters may change."""
    grasp = [p for p in params if p.name in FIELDS]
    moving = [p.name for p in grasp if p.name not in START_FIELDS]
    if moving and running:
        return (
            inputs,
            {},
            (
                f"{moving[0]} cannot change while trial {trial_id} is running (only x_i, y_i, "
                "mode and rates can); change it after the trial has ended, then call ~/reset"
            ),
        )
    if grasp:
        try:
            inputs = apply_changes(inputs, grasp)
        except InputError as exc:
            return inputs, {}, refusal(exc).reason
    for p in params:
        reason = value_error(p.name, p.value)
        if reason is not None:
            return inputs, {}, f"{p.name} = {p.value!r}: {reason}"
    return inputs, {p.name: p.value for p in params}, None


def trial_refusal(session: TrialSession, request: str = "") -> str | None:
    """Why a new trial (for the client's `request` id, not the current trial's) is not
    opened now (None: it is): an earlier trial was opened for that request, or the
    current trial runs (it ends first, or ~/pause aborts it)."""
    served = session.served(request) if request else None
    if served is not None:
        return (
            f"{TRIAL_REQUEST} = {request!r}: trial {served} was opened for it already (now "
            f"trial {session.trial_id}); use a new request id"
        )
    if session.state == RUNNING and not session.paused:
        return (
            f"trial {session.trial_id} is running: it ends when both motors are off "
            "(grasp_controller ~/stop) or the object leaves the workspace; ~/pause first "
            "to abort it"
        )
    return None


def publication_note(mode: str) -> str | None:
    """What to say when the publication mode (fixed when the process started) does not
    suit `mode` (a mode change, or a variable set by the user); None when it does."""
    suits = publication_mode_for(mode)
    current = os.environ.get(PUBLICATION_ENV) or "SYNCHRONOUS"  # Jazzy's default
    if current == suits:
        return None
    return (
        f"publishing is {current} (fixed at start-up); mode {mode} runs best with "
        f"{PUBLICATION_ENV}={suits}: start sim_node with that variable set (docs/ROS.md, "
        "publication mode)"
    )


def _float_range(low: float, high: float) -> list[FloatingPointRange]:
    return [FloatingPointRange(from_value=low, to_value=high)]


def _int_range(low: int, high: int) -> list[IntegerRange]:
    return [IntegerRange(from_value=low, to_value=high)]


#: sim_node's own parameters (the GraspInputs fields come from ros.parameters): name,
#: default, descriptor. docs/ROS.md ("sim_node") has the same table.
NODE_PARAMETERS: tuple[tuple[str, Any, ParameterDescriptor], ...] = (
    (
        "with_controller",
        False,
        ParameterDescriptor(
            description="also run grasp_controller in this process, in the same executor",
            read_only=True,
        ),
    ),
    ("mode", DEFAULT_MODE, ParameterDescriptor(description="'realtime' or 'lockstep'")),
    (
        "real_time_factor",
        1.0,
        ParameterDescriptor(
            description="realtime mode: sim seconds per wall second",
            floating_point_range=_float_range(0.01, 100.0),
        ),
    ),
    (
        "marker_rate",
        30.0,
        ParameterDescriptor(
            description="MarkerArray rate on /contact/markers, Hz of sim time and at most that "
            "in wall time (0: off)",
            floating_point_range=_float_range(0.0, 1000.0),
        ),
    ),
    (
        "step_count",
        1,
        ParameterDescriptor(
            description="ticks that one ~/step call runs while paused",
            integer_range=_int_range(1, 1_000_000),
        ),
    ),
    (
        "contact_topics",
        "touching",
        ParameterDescriptor(
            description="/contact/<body>/wrench and /point: 'touching' (on the ticks the body "
            "touches the object, and once more when it lets go), 'all' (every tick) or 'none'"
        ),
    ),
    (
        "publish_every",
        1,
        ParameterDescriptor(
            description="publish /clock, /object/*, /contact/* and markers on every N-th tick "
            "only (and on a trial's first and last); /joint_states goes out every tick",
            integer_range=_int_range(1, 1000),
        ),
    ),
    (
        "realtime_priority",
        50,
        ParameterDescriptor(
            description="SCHED_FIFO priority of the real-time thread (1-99; 0: normal "
            "scheduling), the executor thread one below in realtime mode; needs CAP_SYS_NICE "
            "or an rtprio limit, else a warning; read at start-up",
            integer_range=_int_range(0, 99),
            read_only=True,
        ),
    ),
    (
        "recorder_window",
        250,
        ParameterDescriptor(
            description="lockstep: step at most this many ticks ahead of the slowest "
            "recorder node (it announces what it has taken on /_recorder_progress), so "
            "its DDS queues (qos_depth, 1000) never overflow; 0: never wait, else at "
            "least 20",
            integer_range=_int_range(0, 100_000),
        ),
    ),
    (
        "timing_log",
        "",
        ParameterDescriptor(
            description="file (.npz) that receives the real-time tick start times at exit"
        ),
    ),
    (
        "foxglove_port",
        0,
        ParameterDescriptor(
            description="serve the topics and /tf live to Foxglove on this WebSocket port "
            "(1-65535; 0: off); read at start-up",
            integer_range=_int_range(0, 65535),
            read_only=True,
        ),
    ),
    (
        "foxglove_host",
        "127.0.0.1",
        ParameterDescriptor(
            description="loopback address of the Foxglove WebSocket server (127.0.0.1, ::1 "
            "or localhost); read at start-up",
            read_only=True,
        ),
    ),
    (
        "record_output",
        "",
        ParameterDescriptor(
            description="write bags in this process into this directory ('': off): every "
            "message the simulator publishes or receives, lossless at any lockstep rate "
            "(docs/ROS.md, 'Recording in sim_node'); read at start-up",
            read_only=True,
        ),
    ),
    (
        "record_split",
        "trial",
        ParameterDescriptor(
            description="record_output: 'trial' (one bag per trial, <name>_trial<NNNN>) or "
            "'session' (one bag)",
            read_only=True,
        ),
    ),
    (
        "trial_request",
        "",
        ParameterDescriptor(
            description="identity of the trial a client asks for: a new value (alone or "
            "with x_i, y_i in one atomic call) opens a new trial tagged with it, as ~/reset "
            "does; the value of the current trial again is answered without a new trial, "
            "the value of an earlier trial is refused ('': none)"
        ),
    ),
    (
        "record_bag_name",
        "",
        ParameterDescriptor(
            description="record_output: bag name ('': grasp_YYYYmmdd_HHMMSS at start-up)",
            read_only=True,
        ),
    ),
)
