"""Robustness of the nodes against what rcl and the middleware do.

- The recorder's split=trial: messages of trials that follow each other fast go into their
  own trial's bags whatever order the middleware delivers them in (a scripted stand-in,
  test/ros_helpers/trial_sim.py, and the real nodes in lockstep).
- Lockstep with lost commands: grasp_controller answers a republished state again with the
  same command, and the trial still equals simulate().

Processes run in a private ROS domain on loopback; every wait has a generous timeout and
nothing depends on wall-clock speed.
"""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.serialization import deserialize_message
from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden
from ros_helpers.graph import PARAMS, TIMEOUT, NodeProcs, Probe, domain
from ros_helpers.load import StandardLoad
from sensor_msgs.msg import JointState

from gripper_sim.bags.tools import read_bag_messages
from gripper_sim.model.engine import simulate
from gripper_sim.model.params import GraspInputs
from gripper_sim.ros.client import GraspClient
from gripper_sim.ros.msgs import latched_qos, nanoseconds, values_of

pytestmark = pytest.mark.ros

HELPERS = Path(__file__).resolve().parents[1] / "ros_helpers"


# ---------------------------------------------------------------------- recorder, split=trial
@pytest.fixture
def procs(tmp_path: Path) -> Iterator[NodeProcs]:
    procs = NodeProcs(tmp_path, domain(82))
    try:
        yield procs
    finally:
        procs.close()


def _recorder(procs: NodeProcs, out: Path, *params: str) -> subprocess.Popen[bytes]:
    argv = [sys.executable, "-m", "gripper_sim.ros.recorder", "--ros-args"]
    for p in (f"output:={out}", "bag_name:=run", "split:=trial", *params):
        argv += ["-p", p]
    return procs.start("recorder", argv)


def _values(msg: Any) -> dict[str, str]:
    return {kv.key: kv.value for kv in msg.values}


def test_fast_trials_land_in_their_own_bags(procs: NodeProcs, tmp_path: Path) -> None:
    """Trials 25 ms apart, with what the middleware does under load: lost /trial_id (3, 8),
    states delivered before their trial's announcement (5, 6, 12) whose /trial/status comes
    0.3 s after their /trial_id (a CI run under load once filed such states by publish time
    into the trial before), every outcome three trials late. Each trial's bag holds exactly
    its own messages."""
    n, ticks = 30, 25
    skip = {3, 8}
    out = tmp_path / "bags"
    rec = _recorder(procs, out, "qos_depth:=100000")
    argv = [sys.executable, str(HELPERS / "trial_sim.py"), "--trials", str(n)]
    argv += ["--ticks", str(ticks), "--late", "3", "--skip-ids", "3,8", "--early", "5,6,12"]
    argv += ["--status-delay", "0.3"]
    sim = procs.start("trial_sim", argv)
    assert procs.wait(sim) == 0, procs.output(sim)
    report = json.loads(procs.output(sim).strip().splitlines()[-1])
    assert report["acked"] and report["ids"] == [k for k in range(1, n + 1) if k not in skip]
    assert procs.stop(rec) == 0, procs.output(rec)

    assert sorted(p.name for p in out.iterdir()) == [f"run_trial{k:04d}" for k in range(1, n + 1)]
    for trial in range(1, n + 1):
        by_topic: dict[str, list[Any]] = {}
        for topic, _, _, msg in read_bag_messages(out / f"run_trial{trial:04d}"):
            by_topic.setdefault(topic, []).append(msg)
        where = f"trial {trial}: {sorted((t, len(m)) for t, m in by_topic.items())}"
        assert set(by_topic) <= {
            "/trial_id", "/trial/status", "/grasp/outcome", "/joint_states", "/contact/state",
            "/recorder/status",
        }, where  # fmt: skip
        states = by_topic.get("/joint_states", [])
        assert [int(m.position[0]) for m in states] == list(range(ticks)), where  # in order
        assert {m.velocity[0] for m in states} == {float(trial)}, where
        assert [m.data for m in by_topic.get("/contact/state", [])] == [trial] * ticks, where
        statuses = [_values(m) for m in by_topic.get("/trial/status", [])]
        assert [(s["trial_id"], s["state"]) for s in statuses] == [
            (str(trial), "ready"),
            (str(trial), "ended"),
        ], where
        outcomes = [_values(m)["trial_id"] for m in by_topic.get("/grasp/outcome", [])]
        assert outcomes == [str(trial)], where
        ids = [m.data for m in by_topic.get("/trial_id", [])]
        # a depth-1 writer may lose an id for real: then the status announces the trial
        assert ids == [] if trial in skip else ids in ([trial], []), where
    assert "WARN" not in procs.output(rec), procs.output(rec)


SHALLOW = 100  # the recorder's qos_depth in the lockstep test
WINDOW = 30  # sim_node's recorder_window there (ticks)
#: The nodes' topics (the recorder records them all).
TOPICS = ("/joint", "/object", "/contact", "/clock", "/trial", "/grasp", "/hand")


def _stamp_of(topic: str, msg: Any) -> int | None:
    """The sim-time stamp of a message of the simulator's stamped topics."""
    if topic == "/clock":
        return int(nanoseconds(msg.clock))
    if topic.endswith("/markers"):
        return int(nanoseconds(msg.markers[0].header.stamp)) if msg.markers else None
    if topic == "/diagnostics":  # stamped in wall time
        return None
    header = getattr(msg, "header", None)
    return int(nanoseconds(header.stamp)) if header is not None else None


def test_lockstep_trials_through_the_nodes_land_in_their_own_bags(
    procs: NodeProcs, tmp_path: Path, standard_load: StandardLoad
) -> None:
    """sim_node (lockstep), grasp_controller and the recorder, grasps back to back: every
    message that says which trial it is of (trial id, sim-time stamp) is in that trial's
    bag, and every trial has a bag. The recorder's queues hold only 100 messages a topic,
    far less than lockstep gets ahead of it: it loses nothing because the sim waits for it
    (recorder_window 30 ticks, protocol/recorder_gate.py)."""
    out = tmp_path / "bags"
    rec = _recorder(procs, out, f"qos_depth:={SHALLOW}")
    probe = Probe(procs.domain_id, "robustness_probe")
    try:
        probe.record(DiagnosticStatus, "/grasp/outcome", latched_qos(10))
        diagnostics = probe.record(DiagnosticArray, "/diagnostics", 10)
        probe.spin_until(lambda: "recorder" in probe.node.get_node_names(), TIMEOUT, "recorder")
        procs.node("sim_node", "mode:=lockstep", f"recorder_window:={WINDOW}")
        procs.node("grasp_controller")

        def recorded() -> bool:  # the recorder subscribes to every topic the nodes publish
            node = probe.node
            topics = [  # hidden ones (the action's /grasp_controller/.../_action/...) not
                t  # recorded by default, as in rosbag2
                for t, _ in node.get_topic_names_and_types()
                if t.startswith(TOPICS) and not topic_or_service_is_hidden(t)
            ]
            return len(topics) >= 15 and all(
                "recorder" in {i.node_name for i in node.get_subscriptions_info_by_topic(t)}
                for t in topics
                if node.count_publishers(t) > 0
            )

        probe.spin_until(recorded, TIMEOUT, "the nodes and the recorder's subscriptions")
        probe.spin_for(1.0)  # let every endpoint match
        client = GraspClient(probe.node, executor=probe.executor)
        starts = [(0.0, 0.12), (0.09, 0.06), (0.05, 0.08), (-0.08, 0.1)] * 2
        results = [client.grasp_at(x, y, timeout=TIMEOUT) for x, y in starts]
        probe.spin_until(lambda: len(probe.messages["/grasp/outcome"]) >= len(starts), TIMEOUT)
        probe.spin_until(  # the sim's 1 Hz diagnostics name the recorder it waits for
            lambda: any(
                values_of(d.status[0]).get("recorders") == "/recorder" for d in diagnostics
            ),
            TIMEOUT,
            "/diagnostics naming the recorder",
        )
    finally:
        probe.close()
    for proc in procs.procs[1:]:
        assert procs.stop(proc) == 0, procs.output(proc)
    assert procs.stop(rec) == 0, procs.output(rec)

    trials = [r.trial_id for r in results]
    bags = {int(p.name.rsplit("_trial", 1)[1]): p for p in out.iterdir()}
    assert set(trials) <= set(bags) and set(bags) == set(range(1, max(trials) + 1)), bags
    content = {trial: list(read_bag_messages(bag)) for trial, bag in bags.items()}
    starts_ns: dict[int, int] = {}
    for messages in content.values():
        for topic, _, _, msg in messages:
            if topic == "/trial/status":
                v = _values(msg)
                starts_ns[int(v["trial_id"])] = int(v["trial_start_ns"])
    assert set(starts_ns) == set(bags)

    def trial_of(topic: str, msg: Any) -> int | None:
        if topic == "/trial_id":
            return int(msg.data)
        if topic in ("/trial/status", "/grasp/outcome"):
            return int(_values(msg)["trial_id"])
        if topic == "/grasp/phase":
            sim_trial = _values(msg)["sim_trial_id"]
            return int(sim_trial) if sim_trial else None
        stamp = _stamp_of(topic, msg)
        if stamp is None:
            return None
        return max((t for t, s in starts_ns.items() if s <= stamp), default=min(starts_ns))

    for trial, messages in content.items():  # lossless, and the bag says so
        reports = [_values(m) for t, _, _, m in messages if t == "/recorder/status"]
        assert reports, f"bag of trial {trial} has no /recorder/status"
        lost = {k: v for k, v in reports[-1].items() if k.startswith("lost") and v != "0"}
        counts = {k: v for k, v in reports[-1].items() if not k.startswith("lost")}
        assert reports[-1]["complete"] == "true", (trial, lost, counts)
    checked = 0
    for trial, messages in content.items():
        wrong = [
            (t, trial_of(t, m)) for t, _, _, m in messages if trial_of(t, m) not in (None, trial)
        ]
        assert not wrong, f"bag of trial {trial} holds messages of other trials: {wrong[:5]}"
        checked += sum(trial_of(t, m) is not None for t, _, _, m in messages)
    for result in results:  # the grasp's own trial: its outcome and every state
        ticks = [m for t, _, _, m in content[result.trial_id] if t == "/joint_states"]
        outcomes = [_values(m) for t, _, _, m in content[result.trial_id] if t == "/grasp/outcome"]
        assert [o["trial_id"] for o in outcomes] == [str(result.trial_id)]
        assert len({nanoseconds(m.header.stamp) for m in ticks}) == result.steps + 1
    assert checked > 10_000, checked


# ---------------------------------------------------------------------- lost commands
RELAY = "/joint_commands_relay"


class Relay:
    """Forwards the controller's commands (remapped to RELAY) to /joint_commands; once
    `armed`, it drops the commands whose index among the distinct commands (stamp, bytes)
    seen since then is in `drop`: lost on the way, the sim never gets them."""

    def __init__(self, probe: Probe) -> None:
        self.sent: dict[int, list[bytes]] = {}  # stamp -> commands the controller sent
        self.dropped: list[tuple[int, bytes]] = []
        self.armed = False
        self.drop: set[int] = set()
        self.seen = 0
        self._distinct: set[tuple[int, bytes]] = set()
        self._out = probe.node.create_publisher(JointState, "/joint_commands", 1000)
        self._sub = probe.node.create_subscription(JointState, RELAY, self._forward, 1000, raw=True)

    def _forward(self, data: bytes) -> None:
        batch = [data]
        with self._sub.handle:
            while (taken := self._sub.handle.take_message(JointState, True)) is not None:
                batch.append(taken[0])
        for raw in batch:
            ns = int(nanoseconds(deserialize_message(raw, JointState).header.stamp))
            self.sent.setdefault(ns, []).append(raw)
            if self.armed and (ns, raw) not in self._distinct:
                self._distinct.add((ns, raw))
                self.seen += 1
                if self.seen - 1 in self.drop:
                    self.dropped.append((ns, raw))
                    continue
            self._out.publish(raw)


def _relayed_nodes(procs: NodeProcs, probe: Probe) -> Relay:
    """sim_node in lockstep and grasp_controller, whose commands go through a Relay."""
    relay = Relay(probe)
    procs.node("sim_node", "mode:=lockstep")
    argv = [sys.executable, "-m", "gripper_sim.ros.grasp_controller", "--ros-args"]
    argv += ["--params-file", str(PARAMS), "-r", f"/joint_commands:={RELAY}"]
    procs.start("grasp_controller", argv)
    probe.spin_until(
        lambda: (
            probe.node.count_subscribers("/joint_commands") > 0
            and probe.node.count_publishers(RELAY) > 0
            and probe.node.count_publishers("/grasp/outcome") > 0
        ),
        TIMEOUT,
        "sim_node and grasp_controller",
    )
    probe.spin_for(1.0)  # let every endpoint match
    return relay


def test_lost_commands_are_sent_again_and_the_trial_equals_simulate(
    procs: NodeProcs, tmp_path: Path
) -> None:
    """In lockstep a command lost on the way (here: dropped by a relay between the
    controller and the sim, the trial's first one and the one of tick 100) leaves the sim
    waiting; it republishes the state after 0.5 s and the controller answers it with the
    same command, without stepping its drive again: the trial equals simulate() bit for bit."""
    x, y = 0.05, 0.08
    probe = Probe(procs.domain_id, "relay_probe")
    try:
        states = probe.record_raw(JointState, "/joint_states")
        probe.record(DiagnosticStatus, "/trial/status", latched_qos(10))
        relay = _relayed_nodes(procs, probe)
        relay.drop = {0, 100}
        client = GraspClient(probe.node, executor=probe.executor)
        client.open_trial(x, y, timeout=TIMEOUT)  # the services answer before the relay drops
        relay.armed = True
        result = client.grasp_at(x, y, timeout=TIMEOUT)
        probe.spin_until(
            lambda: any(
                s["trial_id"] == str(result.trial_id) and s["state"] == "ended"
                for s in (values_of(m) for m in probe.messages["/trial/status"])
            ),
            TIMEOUT,
            "the trial's end",
        )
        statuses = [values_of(m) for m in probe.messages["/trial/status"]]
    finally:
        probe.close()
    for proc in procs.procs:
        assert procs.stop(proc) == 0, procs.output(proc)

    expected = simulate(GraspInputs(x_i=x, y_i=y))
    assert (result.outcome, result.steps, result.time) == (
        expected.outcome,
        expected.steps,
        expected.time,
    )
    assert result.final == (expected.final["x"], expected.final["y"], expected.final["theta"])
    ready = next(
        s for s in statuses if s["trial_id"] == str(result.trial_id) and s["state"] == "ready"
    )
    start_ns = int(ready["trial_start_ns"])
    assert [ns for ns, _ in relay.dropped] == [start_ns, start_ns + 100 * 1_000_000]
    for ns, _ in relay.dropped:  # answered again, with the very same command
        copies = relay.sent[ns]
        assert len(copies) >= 2 and len(set(copies)) == 1, (ns, len(copies))
    assert all(len(set(copies)) == 1 for copies in relay.sent.values())
    by_stamp: dict[int, Any] = {}
    for raw in states:
        msg = deserialize_message(raw, JointState)
        by_stamp.setdefault(int(nanoseconds(msg.header.stamp)), msg)
    q = np.array([by_stamp[start_ns + k * 1_000_000].position for k in range(expected.steps + 1)])
    assert np.array_equal(q, expected.q), "joint positions are not bit-identical to simulate()"


def test_a_lost_first_opening_command_is_sent_again(procs: NodeProcs, tmp_path: Path) -> None:
    """After a lockstep grasp, ~/open's first command answers the trial's last state,
    which the command that ended the trial had answered already. If it is lost, the sim
    republishes that state while /grasp/phase says the controller opens, the controller
    answers it with the same opening command, and the hand opens."""
    x, y = 0.0, 0.12
    probe = Probe(procs.domain_id, "open_probe")
    try:
        phases = probe.record(DiagnosticStatus, "/grasp/phase", latched_qos(10))
        states = probe.record_raw(JointState, "/joint_states")
        relay = _relayed_nodes(procs, probe)
        result = GraspClient(probe.node, executor=probe.executor).grasp_at(x, y, timeout=TIMEOUT)
        probe.spin_for(1.0)  # the trial's last state and its ending command are through
        last_ns = max(
            int(nanoseconds(deserialize_message(r, JointState).header.stamp)) for r in states
        )
        relay.drop, relay.armed = {0}, True  # the next new command: the first opening one
        ok, why = probe.trigger("/grasp_controller/open")
        assert ok, why
        probe.spin_until(
            lambda: any(
                p.message == "open/open" and values_of(p)["state"] == "idle" for p in phases
            ),
            TIMEOUT,
            "the hand to open",
        )
        probe.spin_for(0.5)  # the last state may come after the controller's phase
    finally:
        probe.close()
    for proc in procs.procs:
        assert procs.stop(proc) == 0, procs.output(proc)
    assert result.outcome == "enveloping"
    ((ns, command),) = relay.dropped
    assert ns == last_ns
    opening = deserialize_message(command, JointState)
    assert min(opening.velocity) < 0.0 and max(opening.velocity) <= 0.0
    assert relay.sent[ns].count(command) >= 2, "the opening command was not sent again"
    final = max(
        (deserialize_message(r, JointState) for r in states),
        key=lambda msg: int(nanoseconds(msg.header.stamp)),
    )
    q0 = GraspInputs(x_i=x, y_i=y).q_initial
    assert max(abs(q - q_0) for q, q_0 in zip(final.position, q0, strict=True)) < 1e-6
