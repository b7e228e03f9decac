"""Bags open in Foxglove with nothing to configure: read back with mcap + mcap-ros2-support.

The README's ROS example as real processes in a private domain (sim_node in lockstep,
grasp_controller, recorder with one bag per trial, GraspClient in the test process)
grasps at (0, 0.12) and (0.05, 0.08). Every bag must then have `ros2msg` schemas that
define every type they use, messages that all decode, frame ids that resolve to `palm`
through the recorded /tf at their stamps, and hand markers whose geometry is the hand's:
link and disk shapes from the parameters, placed by /tf exactly where the engine's
geometry puts the bodies.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import pytest
from foxglove_checks import (
    DISPLAY,
    Bag,
    FrameTree,
    ns_of,
    read_bag,
    stamped_frames,
    undefined_types,
)
from ros_helpers.graph import REPO, TIMEOUT, NodeProcs, Probe, domain

from gripper_sim.core.geometry import body_segments
from gripper_sim.core.layout import BODY_A, BODY_B, BODY_C, BODY_D
from gripper_sim.model.engine import pack_params
from gripper_sim.model.params import GraspInputs
from gripper_sim.protocol.parameters import inputs_from_values
from gripper_sim.ros.client import GraspClient

pytestmark = [pytest.mark.ros, pytest.mark.slow]

STARTS = [(0.0, 0.12), (0.05, 0.08)]
LAYOUT = REPO / "config" / "gripper_sim.foxglove-layout.json"


@dataclass
class Recorded:
    bags: list[Bag]
    outcomes: list[str]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Recorded]:
    tmp = tmp_path_factory.mktemp("foxglove")
    dom = domain(61)
    procs = NodeProcs(tmp, dom)
    probe = Probe(dom, "foxglove_probe")
    out = tmp / "bags"
    try:
        procs.node("sim_node", "mode:=lockstep")
        procs.node("grasp_controller")
        recorder = procs.node(
            "recorder", f"output:={out}", "bag_name:=grasps", "split:=trial", params_file=False
        )
        probe.spin_until(
            lambda: (
                probe.node.count_publishers("/joint_states") > 0
                and probe.node.count_publishers("/grasp/outcome") > 0
                and probe.node.count_subscribers("/joint_states") >= 2
            ),
            TIMEOUT,
            "sim_node, grasp_controller and the recorder",
        )
        probe.spin_for(2.0)  # the recorder discovers topics every 0.5 s
        client = GraspClient(probe.node, executor=probe.executor)
        outcomes = [client.grasp_at(x, y, timeout=TIMEOUT).outcome for x, y in STARTS]
        probe.spin_for(3.0)  # the last messages reach the recorder
        assert procs.stop(recorder) == 0, procs.output(recorder)
        dirs = sorted(p for p in out.iterdir() if (p / "metadata.yaml").is_file())
        bags = [read_bag(d) for d in dirs]
        trial_bags = [b for b in bags if b.messages.get("/grasp/outcome")]
        assert len(trial_bags) == len(STARTS), [d.name for d in dirs]
        yield Recorded(trial_bags, outcomes)
    finally:
        procs.close()
        probe.close()


def _inputs(bag: Bag) -> GraspInputs:
    status = bag.messages["/trial/status"][-1]
    return inputs_from_values({kv.key: kv.value for kv in status.values})


def test_every_schema_is_ros2msg_and_self_contained(recorded: Recorded) -> None:
    for bag in recorded.bags:
        assert {"/tf", "/hand/markers", "/contact/markers", "/joint_states"} <= set(bag.schemas)
        for topic, (name, encoding, text) in bag.schemas.items():
            assert encoding == "ros2msg", (topic, encoding)
            assert bag.encodings[topic] == "cdr", topic
            assert not undefined_types(name, text), (topic, undefined_types(name, text))
        assert bag.schemas["/tf"][0] == "tf2_msgs/msg/TFMessage"


def test_every_message_decodes(recorded: Recorded) -> None:
    for bag in recorded.bags:  # read_bag decoded every message the summary counts
        assert {t: len(bag.messages.get(t, [])) for t in bag.schemas} == bag.counts
        assert sum(bag.counts.values()) > 1000
        assert len(bag.messages["/tf"]) >= len(bag.messages["/joint_states"])


def test_every_frame_resolves_to_palm_at_its_stamp(recorded: Recorded) -> None:
    for bag in recorded.bags:
        tree = FrameTree(bag.messages["/tf"])
        assert tree.frames() == {DISPLAY, "link_A", "link_B", "link_C", "link_D", "object"}
        unresolved = [
            (topic, frame, t)
            for topic, frame, t in stamped_frames(bag)
            if tree.chain(frame, t) is None
        ]
        assert not unresolved, unresolved[:5]


def test_hand_markers_have_the_hands_shapes(recorded: Recorded) -> None:
    for bag in recorded.bags:
        inputs = _inputs(bag)
        (array,) = bag.messages["/hand/markers"]  # latched, once per trial
        markers = {(m.ns, m.id): m for m in array.markers}
        for ns, length, radius in (
            ("link_A", inputs.L_L, inputs.E_1),
            ("link_C", inputs.L_U, inputs.E_1),
            ("link_B", inputs.L_L, inputs.E_2),
            ("link_D", inputs.L_U, inputs.E_2),
        ):
            box, end_0, end_1 = (markers[(ns, k)] for k in range(3))
            assert (box.scale.x, box.scale.y, box.scale.z) == pytest.approx(
                (length, 2 * radius, inputs.H)
            )
            assert box.pose.position.x == pytest.approx(0.5 * length)
            assert (end_0.pose.position.x, end_1.pose.position.x) == pytest.approx((0, length))
            assert end_0.scale.x == pytest.approx(2 * radius)
        palm = markers[("palm", 0)]
        assert (palm.scale.x, palm.scale.y) == pytest.approx((inputs.P, 2 * inputs.P_O))
        disk = markers[("object", 0)]
        assert (disk.scale.x, disk.scale.z) == pytest.approx((2 * inputs.R, inputs.H))
        outline = markers[("workspace", 0)].points
        radii = [math.hypot(p.x, p.y) for p in outline[:-1]]
        assert radii == pytest.approx([inputs.workspace_radius] * len(radii))


def test_tf_places_the_links_where_the_engine_does(recorded: Recorded) -> None:
    """Each link's end (L, 0) in its own frame, through /tf, equals the engine's segment
    end at the recorded joint angles; the object frame sits at /object/pose."""
    for bag in recorded.bags:
        inputs = _inputs(bag)
        prm = pack_params(inputs)
        tree = FrameTree(bag.messages["/tf"])
        states = bag.messages["/joint_states"]
        seg = np.zeros((5, 5))
        for js in states[:: max(1, len(states) // 50)]:
            t = ns_of(js.header.stamp)
            body_segments(prm, np.asarray(js.position, dtype=np.float64), seg)
            for frame, body, length in (
                ("link_A", BODY_A, inputs.L_L),
                ("link_B", BODY_B, inputs.L_L),
                ("link_C", BODY_C, inputs.L_U),
                ("link_D", BODY_D, inputs.L_U),
            ):
                start = tree.to_display(frame, t, 0.0, 0.0)
                end = tree.to_display(frame, t, length, 0.0)
                assert start == pytest.approx((seg[body, 0], seg[body, 1]), abs=1e-12)
                assert end == pytest.approx((seg[body, 2], seg[body, 3]), abs=1e-12)
        for pose in bag.messages["/object/pose"][::50]:
            t = ns_of(pose.header.stamp)
            origin = tree.to_display("object", t, 0.0, 0.0)
            assert origin == pytest.approx((pose.pose.position.x, pose.pose.position.y), abs=1e-12)


def test_contact_markers_show_forces_and_phase(recorded: Recorded) -> None:
    for bag in recorded.bags:
        arrays = bag.messages["/contact/markers"]
        arrows = [m for a in arrays for m in a.markers if m.ns == "force" and m.action == 0]
        assert arrows, "no force arrow in a whole grasp"
        texts = {m.text for a in arrays for m in a.markers if m.ns == "phase"}
        assert any("finger 1:" in t and "CONTACT" in t for t in texts), texts


def test_joint_limits_carry_the_thresholds(recorded: Recorded) -> None:
    for bag in recorded.bags:
        inputs = _inputs(bag)
        limits = bag.messages["/joint_limits"]
        assert len(limits) >= 2, "a line in the torque plot needs several points"
        for msg in limits:
            assert list(msg.effort) == pytest.approx(inputs.torque_limits)
            assert list(msg.position) == pytest.approx(inputs.q_max)


def test_layout_file_opens_the_scene_and_the_plots() -> None:
    layout = json.loads(LAYOUT.read_text())
    panels = layout["configById"]
    three_d = [c for k, c in panels.items() if k.startswith("3D!")]
    assert three_d and three_d[0]["followTf"] == DISPLAY
    assert {"/hand/markers", "/contact/markers"} <= set(three_d[0]["topics"])
    paths = [p["value"] for k, c in panels.items() if k.startswith("Plot!") for p in c["paths"]]
    assert any(".position[" in p for p in paths) and any(".effort[" in p for p in paths)
    transitions = [c for k, c in panels.items() if k.startswith("StateTransitions!")]
    assert any(p["value"].startswith("/contact/state") for c in transitions for p in c["paths"])

    def ids(node: object) -> set[str]:
        if isinstance(node, str):
            return {node}
        assert isinstance(node, dict)
        return ids(node["first"]) | ids(node["second"])

    assert ids(layout["layout"]) == set(panels), "every configured panel is in the layout"


def test_outcomes_are_recorded(recorded: Recorded) -> None:
    got = [b.messages["/grasp/outcome"][-1].message for b in recorded.bags]
    assert sorted(got) == sorted(recorded.outcomes)
