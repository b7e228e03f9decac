"""/tf, /tf_static and /robot_description of a running sim_node, from a separate process:
a plain rclpy subscriber composes every frame of every /tf stamp to `palm` and finds the
links where core.geometry puts them at that stamp's /joint_states; a late subscriber
still gets the URDF, which is also the `robot_description` parameter and follows a
geometry change. Lockstep graph: nothing depends on wall-clock speed."""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest
from rcl_interfaces.srv import GetParameters
from rclpy.serialization import deserialize_message
from ros_helpers.graph import REPO, TIMEOUT, domain
from ros_helpers.interfaces_graph import CTL, SIM, Graph, lockstep_graph
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from gripper_sim.core.geometry import SEG_BX, SEG_BY, body_segments
from gripper_sim.core.layout import BODY_A, BODY_B, BODY_C, BODY_D
from gripper_sim.model.engine import pack_params
from gripper_sim.protocol import scene
from gripper_sim.protocol.parameters import inputs_from_values
from gripper_sim.protocol.urdf import TIP_FRAMES, robot_description
from gripper_sim.ros.msgs import nanoseconds
from gripper_sim.ros.tf_publisher import TF_STATIC_QOS

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def graph(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Graph]:
    with lockstep_graph(tmp_path_factory.mktemp("frames"), domain(44), "frames_probe") as g:
        yield g


@dataclass
class Closed:
    """One grasp (~/start_grasp) and its trial's first and last stamps."""

    status: dict[str, str]
    inputs: Any
    trial_end_ns: int


@pytest.fixture(scope="module")
def closed(graph: Graph) -> Closed:
    status = graph.ready_trial()
    graph.ok(f"{CTL}/start_grasp")
    ended = graph.wait_status(int(status["trial_id"]), "ended")
    end_ns = int(ended["stamp_ns"])

    def last_frames_in() -> bool:
        """/tf and /joint_states of the last state are in (each topic arrives in order,
        but the two apart: either can still be in flight when the other is taken)."""
        states = graph.probe.raw.get("/joint_states", [])
        if (
            not states
            or nanoseconds(deserialize_message(states[-1], JointState).header.stamp) < end_ns
        ):
            return False
        frames = {
            tf.child_frame_id
            for msg in graph.probe.decoded("/tf")
            for tf in msg.transforms
            if nanoseconds(tf.header.stamp) == end_ns
        }
        return frames == set(scene.FRAME_PARENTS)

    graph.probe.spin_until(last_frames_in, TIMEOUT, "/tf and /joint_states of the last state")
    return Closed(status, inputs_from_values(status), end_ns)


def _states_by_stamp(graph: Graph) -> dict[int, Any]:
    return {nanoseconds(s.header.stamp): s for s in graph.probe.decoded("/joint_states")}


def _palm_point(
    frames: dict[str, tuple[str, float, float, float]], frame: str, x: float
) -> tuple[float, float]:
    """The point (x, 0) of `frame` in `palm`, composed along the received transforms."""
    px, py = x, 0.0
    hops = 0
    while frame != scene.DISPLAY_FRAME:
        assert frame in frames, f"frame {frame} does not resolve to palm"
        parent, tx, ty, yaw = frames[frame]
        c, s = math.cos(yaw), math.sin(yaw)
        px, py = tx + c * px - s * py, ty + s * px + c * py
        frame = parent
        hops += 1
        assert hops < 10
    return px, py


def _planar(transform: Any) -> tuple[str, str, float, float, float]:
    t, r = transform.transform.translation, transform.transform.rotation
    assert t.z == 0.0 and r.x == 0.0 and r.y == 0.0
    return transform.child_frame_id, transform.header.frame_id, t.x, t.y, 2 * math.atan2(r.z, r.w)


def test_tf_composes_every_frame_to_palm(graph: Graph, closed: Closed) -> None:
    status, inputs = closed.status, closed.inputs
    statics = graph.probe.messages["/tf_static"]
    assert statics, "no /tf_static"
    static = {c: (p, x, y, yaw) for c, p, x, y, yaw in map(_planar, statics[-1].transforms)}
    assert set(static) == set(TIP_FRAMES)
    by_stamp: dict[int, dict[str, tuple[str, float, float, float]]] = {}
    for msg in graph.probe.decoded("/tf"):
        for tf in msg.transforms:
            child, parent, x, y, yaw = _planar(tf)
            assert scene.FRAME_PARENTS[child] == parent
            by_stamp.setdefault(nanoseconds(tf.header.stamp), {})[child] = (parent, x, y, yaw)
    states = _states_by_stamp(graph)
    prm = pack_params(inputs)
    seg = np.zeros((5, 5))
    checked = 0
    for ns, frames in by_stamp.items():
        assert set(frames) == set(scene.FRAME_PARENTS), f"stamp {ns}: {sorted(frames)}"
        state = states.get(ns)
        assert state is not None, f"/tf at {ns} without a /joint_states of that stamp"
        if not int(status["trial_start_ns"]) <= ns <= int(closed.trial_end_ns):
            continue  # another trial (other inputs)
        body_segments(prm, np.array(state.position, dtype=float), seg)
        everything = {**frames, **static}
        for frame, body, length in (
            ("link_A", BODY_A, inputs.L_L),
            ("link_B", BODY_B, inputs.L_L),
            ("link_C", BODY_C, inputs.L_U),
            ("link_D", BODY_D, inputs.L_U),
        ):
            tip = _palm_point(everything, frame, length)
            assert math.dist(tip, (seg[body, SEG_BX], seg[body, SEG_BY])) < 1e-12, frame
        for tip_frame, body in zip(TIP_FRAMES, (BODY_C, BODY_D), strict=True):
            tip = _palm_point(everything, tip_frame, 0.0)
            assert math.dist(tip, (seg[body, SEG_BX], seg[body, SEG_BY])) < 1e-12
        _palm_point(everything, scene.OBJECT_FRAME, 0.0)
        checked += 1
    assert checked > 10, f"only {checked} /tf stamps of the trial"


def test_robot_description_for_a_late_subscriber(graph: Graph) -> None:
    status = graph.statuses()[-1]
    want = robot_description(inputs_from_values(status))
    received: list[String] = []
    graph.probe.node.create_subscription(
        String, "/robot_description", received.append, TF_STATIC_QOS
    )
    graph.probe.spin_until(lambda: bool(received), TIMEOUT, "/robot_description")
    assert received[-1].data == want
    request = GetParameters.Request(names=["robot_description"])
    response = graph.probe.call(GetParameters, f"{SIM}/get_parameters", request)
    assert response.values[0].string_value == want
    # the sim refuses a description that is not its hand's
    results = graph.probe.set_params(SIM, {"robot_description": "<robot/>"})
    assert not results[0][0] and "robot_description" in results[0][1]


def test_a_geometry_change_publishes_a_new_description(graph: Graph) -> None:
    received: list[String] = []
    graph.probe.node.create_subscription(
        String, "/robot_description", received.append, TF_STATIC_QOS
    )
    graph.probe.spin_until(lambda: bool(received), TIMEOUT, "/robot_description")
    results = graph.probe.set_params(SIM, {"L_U": 0.045})
    assert all(ok for ok, _ in results), results
    status = graph.ready_trial()
    want = robot_description(inputs_from_values(status))
    graph.probe.spin_until(lambda: received[-1].data == want, TIMEOUT, "the new description")
    statics = graph.probe.messages["/tf_static"]
    graph.probe.spin_until(
        lambda: statics[-1].transforms[0].transform.translation.x == 0.045,
        TIMEOUT,
        "/tf_static of the new fingertips",
    )


def test_layout_urdf_layer_draws_the_published_description(graph: Graph) -> None:
    """The layout's URDF layer reads the topic sim_node publishes the URDF on, and every
    link of that URDF is a frame /tf or /tf_static carries (or the root `palm`)."""
    layout = json.loads((REPO / "config" / "gripper_sim.foxglove-layout.json").read_text())
    layers = [
        layer
        for key, panel in layout["configById"].items()
        if key.startswith("3D!")
        for layer in panel.get("layers", {}).values()
        if layer.get("layerId") == "foxglove.Urdf"
    ]
    assert [(x["sourceType"], x["topic"]) for x in layers] == [("topic", "/robot_description")]
    received: list[String] = []
    graph.probe.node.create_subscription(
        String, "/robot_description", received.append, TF_STATIC_QOS
    )
    graph.probe.spin_until(lambda: bool(received), TIMEOUT, "/robot_description")
    links = {e.attrib["name"] for e in ET.fromstring(received[-1].data).findall("link")}
    frames = {tf.child_frame_id for msg in graph.probe.decoded("/tf") for tf in msg.transforms}
    frames |= {
        tf.child_frame_id for msg in graph.probe.messages["/tf_static"] for tf in msg.transforms
    }
    assert links - {scene.DISPLAY_FRAME} == frames - {scene.OBJECT_FRAME}
