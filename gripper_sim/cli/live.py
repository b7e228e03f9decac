"""`gripper-sim live`: run grasps paced in real time and serve them live to Foxglove.

The trial is a `TrialSession` ticked under the `Drive` that grasp_controller runs (the one
copy of the trial's end rules, `core.trial.trial_tick`, that simulate() runs too), so it
ends exactly as `gripper-sim simulate` with the same inputs. Every tick is paced to
dt / --real-time-factor of wall time and its messages (the ones sim_node publishes, plus
/tf) go to a Foxglove WebSocket server on loopback (gripper_sim.live.server); the scene
(/tf, /hand/markers, /contact/markers, /joint_limits) and /trial_id are latched, so a
client that connects after a trial draws its last state; the final state's
/contact/markers are always sent. /grasp/phase, /grasp/outcome and /trial/status are
sim_node's and grasp_controller's topics and are neither sent nor advertised here. By
default the first trial waits for a client to subscribe (to its /trial_id, /tf or
/hand/markers, sent before the wait), so that Foxglove shows it from the start.

stdout: the ws:// URL and how to open it, then one line per trial (`--json`: one JSON
object per line: first `url`, `host`, `port`, then per trial `trial_id`, `outcome`,
`reason`, `termination`, `time`, `steps`, `final`, `contacts`, `wall_time`). Bad input:
exit 2, one line naming the field. Ctrl-C: exit 130.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ..errors import InputError
from . import emit
from . import simulate as _simulate

if TYPE_CHECKING:
    from ..live.server import LiveView
    from ..model.params import GraspInputs

NAME = "live"
HELP = "Run grasps in real time and serve them live to Foxglove (WebSocket on loopback)."

__all__ = ["NAME", "HELP", "add_arguments", "run", "LiveTrial", "announce_trial", "serve_trial"]

#: Behind by more than this many periods, the pacing stops catching up (as sim_node).
_RESYNC_PERIODS = 5
#: Wall seconds between two trials (the last state stays on screen).
_TRIAL_GAP_S = 1.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The flags of `gripper-sim live`: simulate's inputs plus the server and pacing."""
    _simulate.add_input_arguments(parser)
    parser.epilog = (
        "Inputs: the reference (Table 2) < --config < flags, as for `simulate`. Open the "
        "printed ws:// URL in Foxglove: Open connection -> Foxglove WebSocket."
    )
    live = parser.add_argument_group("live view")
    live.add_argument("--host", default="127.0.0.1", help="loopback address (127.0.0.1)")
    live.add_argument(
        "--port", type=int, default=8765, help="WebSocket port (8765; 0: any free port)"
    )
    live.add_argument(
        "--real-time-factor",
        dest="real_time_factor",
        type=float,
        default=1.0,
        metavar="F",
        help="sim seconds per wall second, 0.01..100 (1)",
    )
    live.add_argument(
        "--marker-rate",
        dest="marker_rate",
        type=float,
        default=30.0,
        metavar="HZ",
        help="/contact/markers rate in Hz of sim time, 0..1000 (30; 0: off)",
    )
    live.add_argument(
        "--trials", type=int, default=1, help="grasps to run, one after another (1; 0: forever)"
    )
    live.add_argument(
        "--hold",
        type=float,
        default=None,
        metavar="S",
        help="keep serving S wall seconds after the last trial (default: until Ctrl-C)",
    )
    live.add_argument(
        "--no-wait",
        dest="wait",
        action="store_false",
        help="start at once instead of waiting for a client to subscribe",
    )


def _check(args: argparse.Namespace) -> None:
    rtf = args.real_time_factor
    if not (math.isfinite(rtf) and 0.01 <= rtf <= 100.0):
        raise InputError("--real-time-factor", rtf, "must be 0.01..100")
    rate = args.marker_rate
    if not (math.isfinite(rate) and 0.0 <= rate <= 1000.0):
        raise InputError("--marker-rate", rate, "must be 0..1000 Hz (0: off)")
    if args.trials < 0:
        raise InputError("--trials", args.trials, "must be >= 0 (0: until Ctrl-C)")
    if args.hold is not None and not (math.isfinite(args.hold) and args.hold >= 0.0):
        raise InputError("--hold", args.hold, "must be >= 0 s")


@dataclass(frozen=True)
class LiveTrial:
    """The result of one served trial and the sim time (ns) of its last state."""

    trial_id: int
    outcome: str
    reason: str
    termination: str
    time: float
    steps: int
    final: tuple[float, float, float]
    contacts: list[str]
    end_ns: int
    wall_time: float

    def summary(self) -> dict[str, Any]:
        x, y, theta = self.final
        return {
            "trial_id": self.trial_id,
            "outcome": self.outcome,
            "reason": self.reason,
            "termination": self.termination,
            "time": self.time,
            "steps": self.steps,
            "final": {"x": x, "y": y, "theta": theta},
            "contacts": self.contacts,
            "wall_time": self.wall_time,
        }

    def line(self) -> str:
        x, y, theta = self.final
        reason = f" ({self.reason})" if self.reason else ""
        contacts = "+".join(self.contacts) or "none"
        return (
            f"trial {self.trial_id}: {self.outcome}{reason} at t = {self.time:.3f} s, final "
            f"(x, y, theta) = ({x * 1e3:.1f} mm, {y * 1e3:.1f} mm, {math.degrees(theta):.1f} "
            f"deg), contacts {contacts} ({self.wall_time:.2f} s wall)"
        )


def announce_trial(view: LiveView, inputs: GraspInputs, trial_id: int, start_ns: int) -> None:
    """Serve the latched messages of a new trial: /trial_id, the hand's frames
    (/robot_description, /tf_static), then the scene of its first state (/tf, then
    /hand/markers), all at sim time `start_ns`."""
    from ..protocol import messages as m
    from ..protocol import ticks as live

    t0 = m.split_ns(start_ns)
    view.log(m.TRIAL_ID, live.TYPES[m.TRIAL_ID], live.trial_id_cdr(trial_id), start_ns)
    for topic, typename, data in [
        *live.frame_messages(inputs, t0),
        *live.trial_messages(inputs, t0),
    ]:
        view.log(topic, typename, data, start_ns)


def serve_trial(
    view: LiveView,
    inputs: GraspInputs,
    trial_id: int,
    start_ns: int,
    *,
    real_time_factor: float = 1.0,
    marker_rate: float = 30.0,
    announce: bool = True,
) -> LiveTrial:
    """Run one grasp from `inputs`, its first state stamped `start_ns` (sim time), one
    tick every dt / real_time_factor of wall time, every state served on `view` (after
    `announce_trial`, unless `announce` is False: the caller did it)."""
    from ..live.pacing import sleep_until
    from ..model.engine import Drive
    from ..model.params import BODY_NAMES
    from ..model.session import ENDED, TrialSession
    from ..protocol import messages as m
    from ..protocol import scene
    from ..protocol import ticks as live

    session = TrialSession(inputs, first_id=trial_id)  # the one trial loop (its tick)
    engine = session.engine
    drive = Drive(inputs)
    dt_ns = round(inputs.dt * 1e9)
    period = max(1, round(dt_ns / real_time_factor))
    marker_ns = round(1e9 / marker_rate) if marker_rate > 0.0 else 0
    if announce:
        announce_trial(view, inputs, trial_id, start_ns)

    ns = start_ns
    next_marker = start_ns
    last_mask = 0
    wall0 = time.perf_counter_ns()
    deadline = wall0
    while True:
        t = m.split_ns(ns)
        mask = engine.contact
        shown = mask | last_mask  # sim_node's contact_topics 'touching'
        bodies = [b for b in range(len(BODY_NAMES)) if shown >> b & 1]
        text = None
        if marker_ns and ns >= next_marker:
            text = live.contact_text(live.phase_text(*drive.phases), mask)
            next_marker = ns + marker_ns
        for topic, typename, data in live.tick_messages(
            engine, inputs, t, bodies=bodies, markers_text=text
        ):
            view.log(topic, typename, data, ns)
        last_mask = mask
        if session.state == ENDED:  # after a last step out of the workspace: served
            break
        cmd = drive.update(engine.q, engine.effort)
        deadline += period
        now = time.perf_counter_ns()
        if now - deadline > _RESYNC_PERIODS * period:
            deadline = now
        sleep_until(deadline)
        if not session.tick(cmd.tolist()):
            break  # motors off or the time cap: no step, the state served is the last
        ns += dt_ns
    if marker_ns and text is None:  # the final state's arrows and phases, for late joiners
        text = live.contact_text(live.phase_text(*drive.phases), engine.contact)
        for topic, typename, data in live.tick_messages(
            engine, inputs, m.split_ns(ns), joint_states=False, tf=False, markers_text=text
        ):
            if topic in (scene.CONTACT_MARKERS, m.JOINT_LIMITS):
                view.log(topic, typename, data, ns)
    outcome, reason, contacts = session.result()
    termination, k = session.termination, session.steps
    return LiveTrial(
        trial_id=trial_id,
        outcome=outcome,
        reason=reason,
        termination=termination,
        time=engine.t,
        steps=k,
        final=engine.pose,
        contacts=contacts,
        end_ns=ns,
        wall_time=(time.perf_counter_ns() - wall0) * 1e-9,
    )


def run(args: argparse.Namespace) -> int:
    from ..live.server import open_live_view
    from ..model.engine import check_start

    _simulate.refuse_output_flags(args, "live", "it writes nothing; --json prints the results")
    inputs = _simulate.build_inputs(args)
    check_start(inputs)
    _check(args)
    try:
        view = open_live_view(args.host, args.port)
    except InputError as exc:
        raise InputError(f"--{exc.field}", exc.value, exc.allowed) from None
    try:
        if args.json:
            emit([json.dumps({"url": view.url, "host": view.host, "port": view.port})])
        else:
            emit(
                [
                    f"serving {view.url}",
                    "open it in Foxglove: Open connection -> Foxglove WebSocket -> "
                    f"{view.url} (3D panel, display frame palm; Ctrl-C stops)",
                ]
            )
        dt_ns = round(inputs.dt * 1e9)
        clock_ns = 0
        trial_id = 0
        while args.trials == 0 or trial_id < args.trials:
            if trial_id:
                time.sleep(_TRIAL_GAP_S)
            trial_id += 1
            announce_trial(view, inputs, trial_id, clock_ns + dt_ns)
            if trial_id == 1 and args.wait:
                if not args.json:
                    emit(["waiting for a client to subscribe (--no-wait: start at once)"])
                while not view.subscribed:
                    time.sleep(0.02)
            result = serve_trial(
                view,
                inputs,
                trial_id,
                clock_ns + dt_ns,
                real_time_factor=args.real_time_factor,
                marker_rate=args.marker_rate,
                announce=False,
            )
            clock_ns = result.end_ns
            emit([json.dumps(result.summary()) if args.json else result.line()])
        if args.hold is None:
            while True:
                time.sleep(3600.0)
        time.sleep(args.hold)
    finally:
        view.close()
    return 0
