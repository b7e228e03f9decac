"""sim_node's own bags (`record_output`): complete, filed by trial, Foxglove-ready.

First the filing rules of SimRecording without ROS (late controller messages go to their
own trial's bag, existing bags are refused), then a real sim_node in lockstep with the
controller in its process writing one bag per trial: every tick of each grasp is in its
trial's bag and equals `simulate()` bit for bit, each command answering a tick is there,
the outcome is in the right bag, every frame resolves to palm (docs/FOXGLOVE.md), and
every bag starts with the latched URDF and fingertip frames of its trial's hand (the
third trial's hand differs; the second's were published at the first trial).
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from foxglove_checks import Bag, FrameTree, ns_of, read_bag, stamped_frames
from ros_helpers.bag_clock import stamp_mismatches
from ros_helpers.graph import TIMEOUT, NodeProcs, Probe, domain
from ros_helpers.load import StandardLoad

from gripper_sim.bags.recording import SimRecording, trial_bag_path
from gripper_sim.errors import InputError
from gripper_sim.model.engine import simulate
from gripper_sim.model.params import GraspInputs
from gripper_sim.protocol import messages as m
from gripper_sim.protocol.scene import ROBOT_DESCRIPTION_TOPIC
from gripper_sim.protocol.urdf import TIP_FRAMES, description_cdr, robot_description
from gripper_sim.ros import msgs as rm
from gripper_sim.ros.client import GraspClient, GraspResult

#: (x_i, y_i, hand changes) of each trial: the third has longer upper links.
STARTS: list[tuple[float, float, dict[str, float]]] = [
    (0.0, 0.12, {}),
    (0.05, 0.08, {}),
    (0.09, 0.06, {"L_U": 0.045}),
]
SIM = "/gripper_sim"
UINT32 = "std_msgs/msg/UInt32"
STATUS = "diagnostic_msgs/msg/DiagnosticStatus"


# ---------------------------------------------------------------------- no ROS
def _uint32(value: int) -> bytes:
    return b"\x00\x01\x00\x00" + value.to_bytes(4, "little")


def _status(key: str, trial: int) -> bytes:
    from rclpy.serialization import serialize_message

    return bytes(serialize_message(rm.status("test", "x", {key: trial})))


def test_late_controller_messages_go_to_their_own_trial(tmp_path: Path) -> None:
    rec = SimRecording(tmp_path, "run", "trial")
    js = "sensor_msgs/msg/JointState"
    rec.log(m.TRIAL_ID, UINT32, _uint32(1), 1_000)
    rec.log(m.JOINT_STATES, js, m.joint_command_cdr((0, 1_000), [1.0] * 4), 1_000)
    rec.log(m.TRIAL_ID, UINT32, _uint32(2), 5_000)  # trial 1's outcome is not in yet
    rec.log(m.JOINT_COMMANDS, js, m.joint_command_cdr((0, 4_000), [0.0] * 4), 5_000)  # late
    rec.log(m.JOINT_COMMANDS, js, m.joint_command_cdr((0, 5_000), [1.0] * 4), 5_000)
    rec.log(m.GRASP_OUTCOME, STATUS, _status("trial_id", 1), 5_001)  # late: trial 1
    rec.log(m.GRASP_OUTCOME, STATUS, _status("trial_id", 2), 9_000)
    rec.log(m.TRIAL_ID, UINT32, _uint32(3), 10_000)
    written = dict(rec.close())
    one, two, three = (trial_bag_path(tmp_path, "run", k) for k in (1, 2, 3))
    assert set(written) == {one, two, three}
    assert written[one] == {
        m.TRIAL_ID: 1,
        m.JOINT_STATES: 1,
        m.JOINT_COMMANDS: 1,
        m.GRASP_OUTCOME: 1,
    }
    assert written[two] == {m.TRIAL_ID: 1, m.JOINT_COMMANDS: 1, m.GRASP_OUTCOME: 1}
    assert written[three] == {m.TRIAL_ID: 1}
    assert all((p / "metadata.yaml").is_file() for p in written)


def test_a_trials_bag_waits_for_its_outcome_however_many_trials_begin(tmp_path: Path) -> None:
    """No bag is closed before its outcome is in it (an outcome three trials late still
    lands in its own trial's bag); a bag whose outcome is in closes at once."""
    rec = SimRecording(tmp_path, "run", "trial")
    js = "sensor_msgs/msg/JointState"
    for k in (1, 2, 3, 4):
        rec.log(m.TRIAL_ID, UINT32, _uint32(k), k * 1_000)
        rec.log(m.JOINT_COMMANDS, js, m.joint_command_cdr((0, k * 1_000), [1.0] * 4), k * 1_000)
    rec.log(m.JOINT_COMMANDS, js, m.joint_command_cdr((0, 2_500), [1.0] * 4), 4_100)  # trial 2
    rec.log(m.GRASP_OUTCOME, STATUS, _status("trial_id", 1), 4_200)
    assert [p.name for p, _ in rec.written] == ["run_trial0001"]  # closed on its outcome
    rec.log(m.GRASP_OUTCOME, STATUS, _status("trial_id", 3), 4_300)
    written = dict(rec.close())
    one, two, three, four = (trial_bag_path(tmp_path, "run", k) for k in (1, 2, 3, 4))
    assert written[one][m.GRASP_OUTCOME] == 1 and written[three][m.GRASP_OUTCOME] == 1
    assert written[two] == {m.TRIAL_ID: 1, m.JOINT_COMMANDS: 2}
    assert m.GRASP_OUTCOME not in written[four]


def test_latched_frames_open_every_trial_bag_and_a_session_bag_once(tmp_path: Path) -> None:
    """A `once` topic handed over again at each trial start is written into each trial's
    bag (after its /trial_id), and into a session's bag only when it changed."""
    string = "std_msgs/msg/String"
    urdf_a, urdf_b = (description_cdr(f"<robot name='{n}'/>") for n in "ab")
    for split, bag_of in (
        ("trial", lambda k: trial_bag_path(tmp_path, "run", k)),
        ("session", None),
    ):
        rec = SimRecording(tmp_path, "run", split, once=[ROBOT_DESCRIPTION_TOPIC])
        for k, urdf in ((1, urdf_a), (2, urdf_a), (3, urdf_b)):
            rec.log(m.TRIAL_ID, UINT32, _uint32(k), k * 1_000)
            assert rec.log(ROBOT_DESCRIPTION_TOPIC, string, urdf, k * 1_000) is (
                split == "trial" or k != 2
            )
        written = dict(rec.close())
        if bag_of is None:
            assert written[tmp_path / "run"] == {m.TRIAL_ID: 3, ROBOT_DESCRIPTION_TOPIC: 2}
        else:
            for k in (1, 2, 3):
                assert written[bag_of(k)] == {m.TRIAL_ID: 1, ROBOT_DESCRIPTION_TOPIC: 1}


def test_existing_bags_are_refused_before_anything_is_written(tmp_path: Path) -> None:
    trial_bag_path(tmp_path, "run", 7).mkdir(parents=True)
    with pytest.raises(InputError, match=r"record_bag_name.*exists already"):
        SimRecording(tmp_path, "run", "trial")
    (tmp_path / "one").mkdir()
    with pytest.raises(InputError, match=r"record_output.*refusing to overwrite"):
        SimRecording(tmp_path, "one", "session")
    with pytest.raises(InputError, match="record_split"):
        SimRecording(tmp_path, "two", "hourly")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["one", "run_trial0007"]


# ---------------------------------------------------------------------- sim_node
@dataclass
class Recorded:
    results: list[GraspResult]
    bags: dict[int, Bag]
    log: str
    paths: dict[int, Path]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Recorded]:
    tmp = tmp_path_factory.mktemp("sim_recording")
    dom = domain(67)
    procs = NodeProcs(tmp, dom)
    probe = Probe(dom, "sim_recording_probe")
    out = tmp / "bags"
    load = StandardLoad().start()  # the recording must not depend on how busy it is
    try:
        sim = procs.node(
            "sim_node",
            "mode:=lockstep",
            "with_controller:=true",
            f"record_output:={out}",
            "record_bag_name:=own",
        )
        probe.spin_until(
            lambda: probe.node.count_publishers("/grasp/outcome") > 0, TIMEOUT, "sim_node"
        )
        probe.spin_for(1.0)
        client = GraspClient(probe.node, executor=probe.executor)
        results = []
        for x, y, hand in STARTS:
            if hand:
                assert all(ok for ok, _ in probe.set_params(SIM, hand))
            results.append(client.grasp_at(x, y, timeout=TIMEOUT))
        probe.spin_for(1.0)
        assert procs.stop(sim, signal.SIGTERM) == 0, procs.output(sim)
        paths = {r.trial_id: trial_bag_path(out, "own", r.trial_id) for r in results}
        bags = {trial: read_bag(path) for trial, path in paths.items()}
        yield Recorded(results, bags, procs.output(sim), paths)
    finally:
        load.stop()
        procs.close()
        probe.close()


@pytest.mark.ros
@pytest.mark.slow
def test_every_tick_of_each_grasp_is_in_its_bag(recorded: Recorded) -> None:
    for (x, y, hand), result in zip(STARTS, recorded.results, strict=True):
        bag = recorded.bags[result.trial_id]
        expected = simulate(GraspInputs(x_i=x, y_i=y, **hand))
        (ready,) = [
            {kv.key: kv.value for kv in s.values}
            for s in bag.messages["/trial/status"]
            if s.message == "ready"
        ][:1]
        start_ns = int(ready["trial_start_ns"])
        by_stamp: dict[int, Any] = {}
        for js in bag.messages["/joint_states"]:  # a state lockstep republished: identical
            ns = ns_of(js.header.stamp)
            first = by_stamp.setdefault(ns, js)
            same = (list(first.position), list(first.effort)) == (
                list(js.position),
                list(js.effort),
            )
            assert same, f"two different states stamped {ns}"
        states = [js for ns, js in sorted(by_stamp.items()) if ns >= start_ns]
        stamps = [ns_of(js.header.stamp) for js in states]
        n = expected.steps
        assert stamps[: n + 1] == [start_ns + k * 1_000_000 for k in range(n + 1)]
        q = np.array([js.position for js in states[: n + 1]])
        assert np.array_equal(q, expected.q), "the bag's trajectory is not simulate()'s"
        commands = {ns_of(c.header.stamp) for c in bag.messages["/joint_commands"]}
        assert set(stamps[:n]) <= commands, "a tick without the command that stepped it"
        (outcome,) = bag.messages["/grasp/outcome"]
        assert outcome.message == result.outcome == expected.outcome


@pytest.mark.ros
@pytest.mark.slow
def test_own_bags_are_foxglove_scenes(recorded: Recorded) -> None:
    for bag in recorded.bags.values():
        assert bag.schemas["/tf"][1] == "ros2msg"
        tree = FrameTree(bag.messages["/tf"])
        unresolved = [f for f in stamped_frames(bag) if tree.chain(f[1], f[2]) is None]
        assert not unresolved, unresolved[:3]
        assert len(bag.messages["/hand/markers"]) == 1
    assert "closed" in recorded.log


@pytest.mark.ros
@pytest.mark.slow
def test_own_bags_have_one_clock(recorded: Recorded) -> None:
    """Read with `mcap`: every stamped message's log time is its header stamp (the
    latched /tf_static too: sim_node stamps it anew at every trial's start)."""
    for path in recorded.paths.values():
        checked, wrong = stamp_mismatches(path)
        assert checked > 1_000 and not wrong, wrong[:5]


@pytest.mark.ros
@pytest.mark.slow
def test_every_trial_bag_starts_with_its_hands_frames(recorded: Recorded) -> None:
    """Each trial's bag holds one /robot_description, the URDF of that trial's hand, and
    one /tf_static, its fingertips, both logged at the trial's start with the /trial_id
    that opened the bag, also when sim_node published the URDF at an earlier trial."""
    for (x, y, hand), result in zip(STARTS, recorded.results, strict=True):
        inputs = GraspInputs(x_i=x, y_i=y, **hand)
        bag = recorded.bags[result.trial_id]
        (start,) = bag.log_times[m.TRIAL_ID]  # the trial's start: it opened the bag
        for topic in ("/robot_description", "/tf_static"):
            assert bag.log_times[topic] == [start], (result.trial_id, topic)
        assert bag.schemas["/robot_description"][:2] == ("std_msgs/msg/String", "ros2msg")
        assert bag.schemas["/tf_static"][:2] == ("tf2_msgs/msg/TFMessage", "ros2msg")
        (description,) = bag.messages["/robot_description"]
        assert description.data == robot_description(inputs), result.trial_id
        (static,) = bag.messages["/tf_static"]
        tips = {tr.child_frame_id: tr.transform.translation.x for tr in static.transforms}
        assert tips == dict.fromkeys(TIP_FRAMES, inputs.L_U), result.trial_id
        # published anew, stamped at this trial's start: one clock in every bag
        assert ns_of(static.transforms[0].header.stamp) == start, result.trial_id
