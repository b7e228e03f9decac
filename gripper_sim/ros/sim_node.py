"""`sim_node` (node `gripper_sim`): steps the grasp's TrialSession and publishes the hand
and the disk.

Modes (parameter `mode`): `realtime` steps every dt of wall time (divided by
`real_time_factor`) in a deadline-paced thread (ros.realtime), applying the latest joint
command; `lockstep` steps a tick only when the command answering that tick's
/joint_states has arrived, so a trial equals `simulate()` bit for bit. Topics, services
and parameters (ros.sim_parameters) are in docs/ROS.md ("sim_node", "Topics and
services"). With `foxglove_port` set, the same messages (and /tf) also go to a Foxglove
WebSocket server (docs/FOXGLOVE.md, "Live view").
"""

from __future__ import annotations

import copy
import os
import sys
import threading
import time
from collections.abc import Sequence
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from ..errors import InputError
from ..model.params import GraspInputs
from ..model.session import ENDED, READY, RUNNING, TrialSession
from ..protocol import messages as m
from ..protocol import ticks as live
from ..protocol.parameters import FIELDS, differing, inputs_to_values
from ..protocol.recorder_gate import PROGRESS_TOPIC, RecorderGate
from . import msgs as rm
from .parameters import coerce_numbers, declare_grasp_parameters, grasp_inputs, refusal
from .publication import ENV as PUBLICATION_ENV
from .publication import choose_publication_mode
from .realtime import RealtimeLoop, mode_priorities
from .sim_parameters import (
    DEFAULT_MODE,
    NODE_PARAMETERS,
    TRIAL_REQUEST,
    check_changes,
    publication_note,
    trial_refusal,
    value_error,
)
from .sim_services import TrialServices
from .sim_sinks import SimSinks
from .sim_streams import BAD_COMMAND, SimStreams, parse_command, warm_up
from .spin import declare_executor_parameter, declare_typed, run_nodes
from .tf_publisher import TfPublisher

__all__ = ["SimNode", "READY", "RUNNING", "ENDED", "main"]

#: lockstep: a state not answered within this time (wall) is published again, same stamp.
REPUBLISH_S = 0.5
STATUS_NAME = "gripper_sim: trial"
LOOP_NAME = "gripper_sim: real-time loop"


class SimNode(Node):
    """The simulator: one TrialSession, its publishers and services."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("gripper_sim", **kwargs)
        declare_grasp_parameters(self)
        declare_executor_parameter(self)
        for name, default, descriptor in NODE_PARAMETERS:  # rclpy writes into descriptors
            declare_typed(self, name, default, copy.deepcopy(descriptor))
        self._inputs = grasp_inputs(self)  # the parameters' values (InputError: exit 2)
        for name in ("mode", "contact_topics", "recorder_window"):
            reason = value_error(name, self._param(name))
            if reason is not None:
                raise InputError(name, self._param(name), reason)

        self._lock = threading.RLock()
        self._mode = str(self._param("mode"))
        self._rtf = float(self._param("real_time_factor"))
        self._recorder_window = int(self._param("recorder_window"))
        request = str(self._param(TRIAL_REQUEST))
        self._session = TrialSession(self._inputs, request=request)  # InputError: exit 2
        warm_up(self._inputs)  # before gc.freeze() in run_nodes
        self._clock_ns = self._trial_start_ns = self._end_ns = 0  # sim time, ns
        self._dt_ns = 1
        self._cmd: list[float] | None = None  # the latest command, its stamp, whether used
        self._cmd_ns, self._cmd_used = -1, True
        self._published_ns, self._published_wall = -1, 0.0  # the latest state: stamp, wall s
        self._status_due = False
        self._bad_commands = self._lockstep_ticks = 0
        self._recorders = RecorderGate()
        self._controller_opening = False  # its /grasp/phase says it opens the hand

        #: Where the messages go besides the publishers: the live view, the own bags.
        self._sinks = SimSinks(self)
        self._streams = SimStreams(self, self._sinks, int(self._param("publish_every")))
        self._streams.contact_topics = str(self._param("contact_topics"))
        self._streams.frames = TfPublisher(self, self._inputs)  # /tf, /tf_static, URDF
        self._streams.set_marker_rate(float(self._param("marker_rate")), 0)
        self._status_pub = self.create_publisher(
            DiagnosticStatus, m.TRIAL_STATUS, rm.latched_qos(10)
        )
        self._diag_pub = self.create_publisher(DiagnosticArray, m.DIAGNOSTICS, 10)
        qos = rm.DATA_QOS
        self.create_subscription(JointState, m.JOINT_COMMANDS, self._on_command, qos, raw=True)
        self.create_subscription(KeyValue, PROGRESS_TOPIC, self._on_recorder_progress, 100)
        self.create_subscription(
            DiagnosticStatus, m.GRASP_PHASE, self._on_phase, rm.latched_qos(10)
        )
        if self._sinks:
            self.create_subscription(
                DiagnosticStatus, m.GRASP_OUTCOME, self._on_outcome, rm.latched_qos(10), raw=True
            )

        self._trial_services = TrialServices(  # ~/reset, ~/pause, ~/resume, ~/step
            self,
            self._lock,
            self._session,
            reset=lambda: self._start_trial(self._inputs),
            changed=self._publish_status,
            wake=self._wake_loops,
            step_count=lambda: int(self._param("step_count")),
        )
        self.create_timer(1.0, self._diagnostics_timer)
        self.create_timer(0.25, self._republish_if_unanswered)

        self.add_pre_set_parameters_callback(coerce_numbers)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self._loop = RealtimeLoop(
            self._lock,
            self.get_logger(),
            int(self._param("realtime_priority")),
            self._realtime_period,
            self._realtime_tick,
            self._publish_diagnostics,
        )
        with self._lock:
            try:
                self._start_trial(self._inputs, request, first=True)
            except BaseException:
                self._sinks.close()
                raise
        self._loop.start()
        inputs = self._session.inputs
        self.get_logger().info(
            f"mode {self._mode}, dt {inputs.dt} s, trial {self._session.trial_id} ready "
            f"at ({inputs.x_i}, {inputs.y_i}); "
            f"{PUBLICATION_ENV}={os.environ.get(PUBLICATION_ENV, '(unset)')}"
        )
        self._check_publication_mode()

    def _check_publication_mode(self) -> None:
        if (note := publication_note(self._mode)) is not None:
            self.get_logger().info(note)

    # ------------------------------------------------------------------ parameters
    def _param(self, name: str) -> Any:
        return self.get_parameter(name).value

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Validate a change (refused as a whole), then apply it; a new `trial_request`
        opens a trial for it (lock held)."""
        with self._lock:
            running = self._session.state == RUNNING
            inputs, values, why = check_changes(
                params, self._inputs, running, self._session.trial_id
            )
            request = str(values.pop(TRIAL_REQUEST, "") or "")
            if why is None and request and request != self._session.request_id:
                why = trial_refusal(self._session, request)  # the current's: answered
                if why is None:
                    previous, self._inputs = self._inputs, inputs
                    try:
                        self._start_trial(inputs, request=request)
                    except InputError as exc:
                        self._inputs = previous
                        why = refusal(exc).reason
            if why is not None:
                return SetParametersResult(successful=False, reason=why)
            self._inputs = inputs
            self._apply_node_parameters(values)
            if any(p.name in FIELDS for p in params):
                self._publish_status()
        return SetParametersResult(successful=True)

    def _apply_node_parameters(self, values: dict[str, Any]) -> None:
        if "real_time_factor" in values:
            self._rtf = float(values["real_time_factor"])
        if "marker_rate" in values:
            self._streams.set_marker_rate(float(values["marker_rate"]), self._clock_ns)
        if "contact_topics" in values:
            self._streams.contact_topics = str(values["contact_topics"])
        if "publish_every" in values:
            self._streams.publish_every = int(values["publish_every"])
        if "recorder_window" in values:
            self._recorder_window = int(values["recorder_window"])
            if self._mode == "lockstep":
                self._lockstep_try()
        if "mode" in values and values["mode"] != self._mode:
            self._mode = str(values["mode"])
            # this callback runs in the executor's thread
            mode_priorities(
                self.get_logger(), int(self._param("realtime_priority")), self._mode == "realtime"
            )
            self._loop.ticks.gap()
            self.get_logger().info(f"mode {self._mode}")
            self._check_publication_mode()
            self._publish_status()
            self._wake_loops()

    # ------------------------------------------------------------------ trials
    def _start_trial(self, inputs: GraspInputs, request: str = "", *, first: bool = False) -> None:
        """Open hand, disk at (x_i, y_i): a new trial, READY, opened for the client's
        `request` id; InputError (nothing changed) for a start that overlaps the hand.
        The previous trial's counts are reported first if it published more since its
        last status (lock held)."""
        if not first:
            if self._streams.unreported:
                self._publish_status()  # the previous trial's final counts
            self._session.new_trial(inputs, request)  # InputError: the current trial stays
        self._dt_ns = round(inputs.dt * 1e9)
        self._end_ns = 0
        self._trial_start_ns = self._clock_ns + self._dt_ns
        self._streams.new_trial(self._session, self._trial_start_ns)
        self._publish_status()
        if self._mode == "lockstep":
            self._clock_ns = self._trial_start_ns
            self._publish_state()

    def _advance(self, cmd: list[float]) -> bool:
        """One tick of the session under `cmd`; True if the engine stepped (lock held)."""
        session = self._session
        was = session.state
        stepped = session.tick(cmd)
        if was == READY and session.state == RUNNING:
            self._publish_status()
        if was != ENDED and session.state == ENDED:
            self._end_ns = self._clock_ns + (self._dt_ns if session.stepped_last else 0)
            self._status_due = True
        return stepped

    # ------------------------------------------------------------------ publishing
    def _publish_state(self) -> None:
        """Publish the session's state stamped with the current clock (lock held)."""
        self._streams.publish_tick(self._session, self._clock_ns, self._status_due)
        self._published_ns = self._clock_ns
        self._published_wall = time.monotonic()
        if self._status_due:
            self._publish_status()

    def _publish_status(self) -> None:
        """/trial/status: the trial's identity, state and counts so far (lock held)."""
        self._status_due = False
        session = self._session
        values = session.status_values()
        values.update(
            mode=self._mode,
            stamp_ns=self._published_ns,
            trial_start_ns=self._trial_start_ns,
            end_ns=self._end_ns,
            pending=",".join(differing(self._inputs, session.inputs)),
        )
        values.update(inputs_to_values(session.inputs))
        values.update(self._streams.report())
        status = rm.status(STATUS_NAME, session.state, values)
        self._status_pub.publish(status)
        if self._sinks:
            self._sink_log(m.TRIAL_STATUS, serialize_message(status))

    def _diagnostics_timer(self) -> None:
        """/diagnostics at 1 Hz; while the real-time loop ticks, it publishes them itself
        (between two ticks, so that their cost never delays a tick)."""
        with self._lock:
            looping = self._mode == "realtime" and not self._session.paused
        if not looping:
            self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        """/diagnostics of the real-time loop, stamped in sim time like every message."""
        with self._lock:
            gate = self._recorders
            values: dict[str, Any] = {
                "mode": self._mode,
                "trial_id": self._session.trial_id,
                "lockstep_ticks": self._lockstep_ticks,
                "bad_commands": self._bad_commands,
                "recorders": ",".join(gate.recorders),
                "recorder_waits": gate.waits,
                **self._sinks.recorded_values(),
            }
            stamp_ns, period_ns = max(self._clock_ns, 0), self._period_ns()
            warn = self._mode == "realtime"
        self._diag_pub.publish(self._loop.diagnostics(LOOP_NAME, values, period_ns, warn, stamp_ns))

    # ------------------------------------------------------------------ commands
    def _on_command(self, data: bytes) -> None:
        ns, cmd = parse_command(data)
        with self._lock:
            if cmd is None:
                self._bad_commands += 1
                self.get_logger().warning(BAD_COMMAND, throttle_duration_sec=5.0)
                return
            if self._sinks:
                self._sink_log(m.JOINT_COMMANDS, data, ns)
            self._cmd, self._cmd_ns, self._cmd_used = cmd, ns, False
            if self._mode == "lockstep":
                self._lockstep_try()

    def _applicable(self) -> list[float] | None:
        """The latest command if it belongs to the current trial (lock held)."""
        if self._cmd is None or self._cmd_ns < self._trial_start_ns:
            return None
        return self._cmd

    def _lockstep_try(self) -> None:
        """Step once if the latest command answers the last published state and no recorder
        node lags too far behind (lock held)."""
        cmd = self._applicable()
        if cmd is None or self._cmd_used or self._cmd_ns != self._published_ns:
            return
        window_ns = self._recorder_window * self._dt_ns
        if not self._recorders.may_step(self._clock_ns + self._dt_ns, window_ns):
            return
        if not self._session.take_tick():
            return
        self._cmd_used = True
        if self._advance(cmd):
            self._clock_ns += self._dt_ns
            self._lockstep_ticks += 1
            self._publish_state()
        elif self._status_due:
            self._publish_status()

    def _on_recorder_progress(self, msg: KeyValue) -> None:
        """A recorder node has taken every /joint_states up to the sim time it announces."""
        try:
            taken_ns = int(msg.value)
        except ValueError:
            return
        with self._lock:
            self._recorders.heard(str(msg.key), taken_ns)
            if self._mode == "lockstep":
                self._lockstep_try()

    def _recorders_present(self) -> None:
        """Tell the recorder gate which recorders publish progress now (lock held)."""
        names = {
            f"{i.node_namespace.rstrip('/')}/{i.node_name}"
            for i in self.get_publishers_info_by_topic(PROGRESS_TOPIC)
        }
        for name in self._recorders.present(names):
            self.get_logger().warning(
                f"recorder {name} left the ROS graph: lockstep no longer waits for it"
            )

    def _republish_if_unanswered(self) -> None:
        with self._lock:
            if self._mode == "lockstep":
                self._recorders_present()
                self._lockstep_try()  # a recorder it waited for may have left the graph
            # After a trial, lockstep steps only while the controller opens the hand; its
            # first opening command answers the trial's last state, which the command that
            # ended the trial answered already without a step: that state waits again.
            ended = self._session.state == ENDED
            opening = ended and self._controller_opening
            if opening and self.count_publishers(m.JOINT_COMMANDS) == 0:
                opening = False  # the controller is gone: no one to answer
            waiting = self._mode == "lockstep" and not self._session.paused
            waiting = waiting and (not ended or opening)
            unanswered = self._cmd_ns != self._published_ns or (opening and self._cmd_used)
            if waiting and unanswered and time.monotonic() - self._published_wall > REPUBLISH_S:
                self._publish_state()

    # ------------------------------------------------------------------ real time
    def _period_ns(self) -> int:
        return max(1, round(self._session.inputs.dt * 1e9 / self._rtf))

    def _realtime_period(self) -> int:
        """The real-time loop's period (ns) while it should tick, else 0 (lock held)."""
        active = self._mode == "realtime" and self._session.may_tick
        return self._period_ns() if active else 0

    def on_spin_thread(self) -> None:
        """Called in the executor's thread when it starts spinning."""
        priority = int(self._param("realtime_priority"))
        mode_priorities(self.get_logger(), priority, self._mode == "realtime")

    def _realtime_tick(self) -> None:
        """One tick of the real-time loop (lock held)."""
        if not self._session.take_tick():
            return
        cmd = self._applicable()
        if cmd is not None:
            self._advance(cmd)
        self._clock_ns += self._dt_ns
        self._publish_state()

    # ------------------------------------------------------------------ services
    def _wake_loops(self) -> None:
        """Tick now if ticks may run again (lock held)."""
        if self._mode == "lockstep":
            self._lockstep_try()
        self._loop.wake()

    # ------------------------------------------------------------------ controller
    def _on_phase(self, msg: DiagnosticStatus) -> None:
        """The controller's drive phases, shown in /contact/markers (and the live view)."""
        values = rm.values_of(msg)
        f1, f2 = values.get("finger_1", "?"), values.get("finger_2", "?")
        with self._lock:
            self._streams.phase_text = live.phase_text(f1, f2)
            self._controller_opening = values.get("state") == "opening"
            if self._sinks:
                self._sink_log(m.GRASP_PHASE, serialize_message(msg))

    def _on_outcome(self, data: bytes) -> None:
        """The controller's /grasp/outcome, to the sinks."""
        with self._lock:
            if self._sinks:  # empty once closed
                self._sink_log(m.GRASP_OUTCOME, data)

    def _sink_log(self, topic: str, data: bytes, log_ns: int | None = None) -> None:
        """One message to every sink, logged at sim time `log_ns` (default: the last
        published stamp)."""
        ns = max(self._published_ns, self._clock_ns) if log_ns is None else log_ns
        self._sinks.log(topic, data, ns)

    # ------------------------------------------------------------------ shutdown
    def close(self) -> None:
        """Stop the real-time thread and write the timing log if one was asked for."""
        self._loop.stop()
        with self._lock:
            self._sinks.close()
        path = str(self._param("timing_log"))
        if path:
            with self._lock:
                self._loop.ticks.save(path)
            self.get_logger().info(f"tick times written to {path}")


def _nodes() -> list[Node]:
    """SimNode, and GraspController too when `with_controller` is true."""
    sim = SimNode()
    if not sim.get_parameter("with_controller").value:
        return [sim]
    from .grasp_controller import GraspController

    try:
        return [sim, GraspController()]
    except BaseException:
        sim.close()
        sim.destroy_node()
        raise


def main(args: Sequence[str] | None = None) -> int:
    """Run `gripper_sim` until SIGINT/SIGTERM; the exit status."""
    sys.setswitchinterval(1e-4)  # the real-time thread gets the GIL within 0.1 ms
    choose_publication_mode(args, "gripper_sim", DEFAULT_MODE)  # before the first node
    return run_nodes([_nodes], "gripper_sim", args)


if __name__ == "__main__":
    sys.exit(main())
