"""A lockstep trial through sim_node + grasp_controller equals `simulate()`.

Both nodes run as separate processes (and, second, in one process: sim_node's
`with_controller`) in a private ROS domain on loopback; the test
process records /joint_states and /object/pose (raw subscriptions, decoded afterwards)
and runs the grasps with `GraspClient`. For each start position the outcome, the reason,
the grasp time and every tick's joint positions, speeds, efforts and object pose must
equal the single-trial API's to 1e-9 (they are bit-identical in practice).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from ros_helpers.graph import TIMEOUT, NodeProcs, Probe, domain
from sensor_msgs.msg import JointState

from gripper_sim.model.engine import Trial, simulate
from gripper_sim.model.params import JOINT_NAMES, GraspInputs
from gripper_sim.ros.client import GraspClient, GraspResult
from gripper_sim.ros.msgs import latched_qos, nanoseconds, values_of

pytestmark = [pytest.mark.ros, pytest.mark.slow]

TOL = 1e-9
STARTS = [(0.0, 0.12), (0.05, 0.08)]


@dataclass
class Graph:
    procs: NodeProcs
    probe: Probe
    client: GraspClient


@pytest.fixture(scope="module", params=["two_processes", "with_controller"])
def graph(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[Graph]:
    """sim_node and grasp_controller as two processes, or in one (`with_controller`)."""
    in_process = request.param == "with_controller"
    dom = domain(37 + int(in_process))
    procs = NodeProcs(tmp_path_factory.mktemp("equivalence"), dom)
    probe = Probe(dom, "equivalence_probe")
    try:
        probe.record_raw(JointState, "/joint_states")
        probe.record_raw(PoseStamped, "/object/pose")
        probe.record(DiagnosticStatus, "/trial/status", latched_qos(10))
        if in_process:
            procs.node("sim_node", "mode:=lockstep", "with_controller:=true")
        else:
            procs.node("sim_node", "mode:=lockstep")
            procs.node("grasp_controller")
        probe.spin_until(
            lambda: (
                probe.node.count_publishers("/joint_states") > 0
                and probe.node.count_publishers("/grasp/outcome") > 0
            ),
            TIMEOUT,
            "sim_node and grasp_controller",
        )
        probe.spin_for(1.0)  # let the sim's writers match the probe's readers
        yield Graph(procs, probe, GraspClient(probe.node, executor=probe.executor))
    finally:
        procs.close()
        probe.close()
        for proc in procs.procs:
            assert proc.returncode == 0, procs.output(proc)


def _status(probe: Probe, trial: int, state: str) -> dict[str, str]:
    """The trial's /trial/status in `state` (it may arrive after the outcome)."""

    def find() -> dict[str, str] | None:
        for msg in probe.messages["/trial/status"]:
            v = values_of(msg)
            if int(v["trial_id"]) == trial and v["state"] == state:
                return v
        return None

    probe.spin_until(lambda: find() is not None, TIMEOUT, f"trial {trial} {state}")
    found = find()
    assert found is not None
    return found


def _per_tick(msgs: list[Any], first_ns: int, last_ns: int) -> dict[int, Any]:
    """The messages stamped within [first_ns, last_ns] by stamp (a republished state,
    same stamp, must be identical)."""
    out: dict[int, Any] = {}
    for msg in msgs:
        ns = nanoseconds(msg.header.stamp)
        if first_ns <= ns <= last_ns:
            if ns in out:
                assert out[ns] == msg, f"two different messages stamped {ns}"
            out[ns] = msg
    return out


def _pose(msg: Any) -> tuple[float, float, float]:
    p, o = msg.pose.position, msg.pose.orientation
    return p.x, p.y, 2.0 * math.atan2(o.z, o.w)


def _compare(graph: Graph, result: GraspResult, expected: Trial) -> None:
    probe = graph.probe
    ready = _status(probe, result.trial_id, "ready")
    ended = _status(probe, result.trial_id, "ended")
    start_ns = int(ready["trial_start_ns"])
    dt_ns = round(float(ready["input.dt"]) * 1e9)
    n = expected.steps
    last_ns = start_ns + n * dt_ns
    assert int(ended["tick"]) == n
    joints = _per_tick(probe.decoded("/joint_states"), start_ns, last_ns)
    poses = _per_tick(probe.decoded("/object/pose"), start_ns, last_ns)
    stamps = [start_ns + k * dt_ns for k in range(n + 1)]
    missing = [k for k, s in enumerate(stamps) if s not in joints or s not in poses]
    assert not missing, f"{len(missing)} of {n + 1} ticks not received, first {missing[:5]}"

    q = np.array([joints[s].position for s in stamps])
    qd = np.array([joints[s].velocity for s in stamps])
    eff = np.array([joints[s].effort for s in stamps])
    assert all(list(joints[s].name) == list(JOINT_NAMES) for s in stamps)
    pose = np.array([_pose(poses[s]) for s in stamps])
    want_pose = np.stack([expected.x, expected.y, expected.theta], axis=1)
    assert np.max(np.abs(q - expected.q)) <= TOL
    assert np.max(np.abs(qd - expected.qd)) <= TOL
    assert np.max(np.abs(eff - expected.effort)) <= TOL
    assert np.max(np.abs(pose - want_pose)) <= TOL
    assert np.array_equal(q, expected.q), "joint positions are not bit-identical"


@pytest.mark.parametrize(("x", "y"), STARTS)
def test_lockstep_trial_equals_simulate(graph: Graph, x: float, y: float) -> None:
    result = graph.client.grasp_at(x, y, timeout=TIMEOUT)
    expected = simulate(GraspInputs(x_i=x, y_i=y))
    assert result.outcome == expected.outcome
    assert result.reason == expected.reason
    assert result.termination == expected.termination
    assert result.steps == expected.steps
    assert result.time == expected.time
    assert result.start == (x, y)
    assert result.final == (expected.final["x"], expected.final["y"], expected.final["theta"])
    assert set(result.contacts) == set(expected.contacts)
    _compare(graph, result, expected)
