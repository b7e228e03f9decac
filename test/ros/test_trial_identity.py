"""sim_node's trial identity and counts, under the standard load (2 x nproc busy
processes): a repeated trial request opens no second trial, every /trial/status says how
many messages the trial has published per topic and the last one of a trial is final,
/diagnostics are stamped in sim time, /clock reaches a late joiner.

Lockstep, with a recorder stand-in (this test's probe announces on /_recorder_progress
what it has taken, as the recorder node does), so nothing depends on how busy the
machine is: every wait ends on its condition, with a generous timeout."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, PoseStamped, TwistStamped, WrenchStamped
from ros_helpers.graph import TIMEOUT, NodeProcs, Probe, domain
from ros_helpers.load import StandardLoad
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import UInt8, UInt32
from visualization_msgs.msg import MarkerArray

from gripper_sim.model.params import BODY_NAMES
from gripper_sim.protocol import messages as m
from gripper_sim.protocol.recorder_gate import PROGRESS_TOPIC
from gripper_sim.protocol.status import TrialStatus
from gripper_sim.ros.client import GraspClient
from gripper_sim.ros.msgs import DATA_QOS, latched_qos, nanoseconds, values_of
from gripper_sim.ros.sim_streams import PER_TRIAL_TOPICS

pytestmark = pytest.mark.ros

SIM = "/gripper_sim"
#: The stamped per-trial topics and their types (the probe files them by stamp).
STAMPED: dict[str, Any] = {
    m.JOINT_STATES: JointState,
    m.CLOCK: Clock,
    m.OBJECT_POSE: PoseStamped,
    m.OBJECT_TWIST: TwistStamped,
    m.JOINT_LIMITS: JointState,
    **{m.contact_wrench_topic(b): WrenchStamped for b in BODY_NAMES},
    **{m.contact_point_topic(b): PointStamped for b in BODY_NAMES},
}

#: Counted exactly by a reliable reader: /clock too (transient-local for late joiners,
#: with the data topics' depth so that a reader that falls behind misses none).
EXACT = tuple(STAMPED)


@dataclass
class Graph:
    procs: NodeProcs
    probe: Probe
    client: GraspClient

    def statuses(self, trial: int) -> list[TrialStatus]:
        out = []
        for msg in self.probe.messages[m.TRIAL_STATUS]:
            status = TrialStatus.from_values(values_of(msg))
            if status.trial_id == trial:
                out.append(status)
        return out

    def stamps(self, topic: str) -> list[int]:
        msgs = self.probe.messages[topic]
        if topic == m.CLOCK:
            return [nanoseconds(c.clock) for c in msgs]
        return [nanoseconds(x.header.stamp) for x in msgs]


@pytest.fixture(scope="module")
def graph(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Graph]:
    dom = domain(75)
    procs = NodeProcs(tmp_path_factory.mktemp("identity"), dom)
    probe = Probe(dom, "identity_probe")
    progress = probe.node.create_publisher(KeyValue, PROGRESS_TOPIC, 100)

    def taken(msg: JointState) -> None:  # as the recorder node: lockstep waits for it
        probe.messages[m.JOINT_STATES].append(msg)
        progress.publish(KeyValue(key="identity_probe", value=str(nanoseconds(msg.header.stamp))))

    with StandardLoad():
        try:
            probe.messages[m.JOINT_STATES] = []
            probe.node.create_subscription(JointState, m.JOINT_STATES, taken, DATA_QOS)
            for topic, kind in STAMPED.items():
                if topic not in (m.JOINT_STATES, m.CLOCK):
                    probe.record(kind, topic, DATA_QOS)
            probe.record(Clock, m.CLOCK, DATA_QOS)
            probe.record(UInt8, m.CONTACT_STATE, DATA_QOS)
            probe.record(MarkerArray, "/contact/markers", DATA_QOS)
            probe.record(DiagnosticStatus, m.TRIAL_STATUS, latched_qos(10))
            probe.record(DiagnosticStatus, m.GRASP_OUTCOME, latched_qos(10))
            probe.record(DiagnosticStatus, m.GRASP_PHASE, latched_qos(10))
            probe.record(UInt32, m.TRIAL_ID, latched_qos(1))
            probe.record(MarkerArray, m.MARKERS, latched_qos(1))
            probe.record(DiagnosticArray, m.DIAGNOSTICS, 10)
            procs.node("sim_node", "mode:=lockstep", "recorder_window:=50")
            procs.node("grasp_controller")
            probe.spin_until(
                lambda: (
                    bool(probe.messages[m.TRIAL_STATUS])
                    and probe.node.count_publishers(m.GRASP_OUTCOME) > 0
                    and probe.node.count_subscribers(PROGRESS_TOPIC) > 0
                ),
                TIMEOUT,
                "sim_node and grasp_controller",
            )
            client = GraspClient(probe.node, executor=probe.executor)
            yield Graph(procs, probe, client)
        finally:
            procs.close()
            probe.close()
    for proc in procs.procs:
        assert proc.returncode == 0, f"exit status {proc.returncode}:\n{procs.output(proc)}"


def test_a_repeated_trial_request_opens_no_second_trial(graph: Graph) -> None:
    probe = graph.probe
    ok, reason = probe.set_params_atomically(
        SIM, {"x_i": 0.0, "y_i": 0.12, "trial_request": "identity-1"}
    )
    assert ok, reason
    probe.spin_until(lambda: any(s.request_id == "identity-1" for s in _all(graph)), TIMEOUT)
    first = next(s for s in _all(graph) if s.request_id == "identity-1")
    assert first.state == "ready" and not first.pending
    ok, reason = probe.set_params_atomically(  # the same request again: answered
        SIM, {"x_i": 0.0, "y_i": 0.12, "trial_request": "identity-1"}
    )
    assert ok, reason
    ok, reason = probe.set_params_atomically(SIM, {"trial_request": "identity-2"})
    assert ok, reason
    probe.spin_until(lambda: any(s.request_id == "identity-2" for s in _all(graph)), TIMEOUT)
    second = next(s for s in _all(graph) if s.request_id == "identity-2")
    assert second.trial_id == first.trial_id + 1  # the repeat opened none in between
    ok, reason = probe.set_params_atomically(SIM, {"trial_request": "identity-1"})
    assert not ok and f"trial {first.trial_id} was opened for it" in reason, reason


def _all(graph: Graph) -> list[TrialStatus]:
    return [TrialStatus.from_values(values_of(x)) for x in graph.probe.messages[m.TRIAL_STATUS]]


def test_counts_in_the_final_status_equal_what_was_published(graph: Graph) -> None:
    result = graph.client.grasp_at(0.0, 0.12, timeout=TIMEOUT)
    trial = result.trial_id
    assert result.outcome == "enveloping"
    probe = graph.probe
    probe.spin_until(lambda: any(s.state == "ended" for s in graph.statuses(trial)), TIMEOUT)
    ended = next(s for s in graph.statuses(trial) if s.state == "ended")
    start_ns = ended.trial_start_ns
    assert set(ended.published) == set(PER_TRIAL_TOPICS)
    assert ended.published[m.JOINT_STATES] >= result.steps + 1
    assert ended.published[m.TRIAL_ID] == 1 and ended.published[m.MARKERS] == 1

    def received(topic: str) -> int:
        return sum(start_ns <= ns for ns in graph.stamps(topic))

    def missing() -> dict[str, tuple[int, int]]:
        return {
            t: (received(t), ended.published[t]) for t in EXACT if received(t) < ended.published[t]
        }

    try:
        probe.spin_until(lambda: not missing(), TIMEOUT, "every message the status counts")
    except AssertionError as exc:
        raise AssertionError(f"{exc}: (received, published) {missing()}") from None
    # the next trial: nothing more of this one came after its final status
    following = graph.client.reset(timeout=TIMEOUT)
    probe.spin_until(lambda: bool(graph.statuses(following)), TIMEOUT)
    assert graph.statuses(trial)[-1].published == ended.published
    for topic in EXACT:
        later = graph.statuses(following)[0].trial_start_ns
        got = sum(start_ns <= ns < later for ns in graph.stamps(topic))
        assert got == ended.published[topic], topic
    # counts grow with the trial: each status counts what came before it (the first one:
    # the trial's /trial_id and scene, before its first state)
    statuses = graph.statuses(trial)
    counts = [s.published[m.JOINT_STATES] for s in statuses]
    assert counts == sorted(counts) and counts[-1] == ended.published[m.JOINT_STATES]
    assert statuses[0].published[m.TRIAL_ID] == statuses[0].published[m.MARKERS] == 1


def test_diagnostics_in_sim_time_and_clock_for_late_joiners(graph: Graph) -> None:
    """A late transient-local joiner of /clock gets the writer's history up to the newest
    sim time (the sim is idle: the probe's own reader ends on the same clock, whenever it
    has taken it), and /diagnostics are stamped in sim time, never past it."""
    probe = graph.probe
    probe.spin_until(lambda: len(probe.messages[m.DIAGNOSTICS]) >= 2, TIMEOUT, "/diagnostics")
    late: list[Clock] = []
    probe.node.create_subscription(Clock, m.CLOCK, late.append, latched_qos(1))
    probe.spin_until(
        lambda: bool(late) and nanoseconds(late[-1].clock) == max(graph.stamps(m.CLOCK)),
        TIMEOUT,
        "/clock for a late joiner, and the probe's own /clock, at the same newest time",
    )
    last_clock = max(graph.stamps(m.CLOCK))
    assert all(nanoseconds(c.clock) <= last_clock for c in late)
    for msg in probe.messages[m.DIAGNOSTICS]:
        assert nanoseconds(msg.header.stamp) <= last_clock  # sim time, not wall time
