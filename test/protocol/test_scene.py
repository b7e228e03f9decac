"""The Foxglove scene without ROS processes: frames, markers and the recorder's /tf.

The frame tree must put every link where the engine's geometry does (for any hand and any
joint angles), the packed messages must decode with rosbags' Jazzy typestore, and the
recorder's /tf synthesis must cover every /joint_states and /object/pose it sees, also
those that arrive before the first /trial/status.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rosbags.typesys import Stores, get_typestore

from gripper_sim.bags.tf_synth import TfSynthesizer
from gripper_sim.core.geometry import body_segments
from gripper_sim.model.engine import Engine, pack_params
from gripper_sim.model.params import GraspInputs
from gripper_sim.protocol import messages as m
from gripper_sim.protocol import scene
from gripper_sim.protocol.parameters import inputs_to_values
from gripper_sim.ros import msgs as rm

STORE = get_typestore(Stores.ROS2_JAZZY)
TF = "tf2_msgs/msg/TFMessage"
MARKERS = "visualization_msgs/msg/MarkerArray"


def _compose(frames: dict[str, tuple[str, float, float, float]], frame: str, x: float, y: float):
    """Point (x, y) of `frame` in palm through (parent, x, y, yaw) transforms."""
    while frame != scene.DISPLAY_FRAME:
        parent, tx, ty, yaw = frames[frame]
        c, s = math.cos(yaw), math.sin(yaw)
        x, y = tx + c * x - s * y, ty + s * x + c * y
        frame = parent
    return x, y


angles = st.floats(-math.pi, 2 * math.pi, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(
    q=st.tuples(angles, angles, angles, angles),
    P=st.floats(0.02, 0.2),
    L_L=st.floats(0.03, 0.3),
    L_U=st.floats(0.01, 0.1),
)
def test_link_frames_match_the_engine_geometry(
    q: tuple[float, float, float, float], P: float, L_L: float, L_U: float
) -> None:
    inputs = GraspInputs(
        P=P, L_L=L_L, L_U=L_U, P_O=min(0.008, 0.2 * P), E_1=0.005, E_2=0.005, y_i=0.04
    )
    msg = STORE.deserialize_cdr(scene.tf_links_cdr(P, L_L, q, (3, 4)), TF)
    frames = {}
    for ts in msg.transforms:
        rot = ts.transform.rotation
        assert (ts.header.stamp.sec, ts.header.stamp.nanosec) == (3, 4)
        assert math.isclose(rot.x**2 + rot.y**2 + rot.z**2 + rot.w**2, 1.0)
        yaw = 2.0 * math.atan2(rot.z, rot.w)
        tr = ts.transform.translation
        frames[ts.child_frame_id] = (ts.header.frame_id, tr.x, tr.y, yaw)
    assert {k: v[0] for k, v in frames.items()} == {
        k: v for k, v in scene.FRAME_PARENTS.items() if k != scene.OBJECT_FRAME
    }
    seg = np.zeros((5, 5))
    body_segments(pack_params(inputs), np.asarray(q, dtype=np.float64), seg)
    for body, (frame, length) in enumerate(
        (("link_A", L_L), ("link_B", L_L), ("link_C", L_U), ("link_D", L_U))
    ):
        assert _compose(frames, frame, 0.0, 0.0) == pytest.approx(seg[body, 0:2], abs=1e-12)
        assert _compose(frames, frame, length, 0.0) == pytest.approx(seg[body, 2:4], abs=1e-12)


def test_object_frame_is_the_disk_pose() -> None:
    msg = STORE.deserialize_cdr(scene.tf_object_cdr((0.01, 0.12, 2.5), (0, 7)), TF)
    (ts,) = msg.transforms
    assert (ts.header.frame_id, ts.child_frame_id) == ("palm", "object")
    assert (ts.transform.translation.x, ts.transform.translation.y) == (0.01, 0.12)
    assert 2.0 * math.atan2(ts.transform.rotation.z, ts.transform.rotation.w) == pytest.approx(2.5)


def test_hand_markers_decode_with_the_hands_sizes() -> None:
    inputs = GraspInputs(L_L=0.1, L_U=0.05, E_1=0.006, E_2=0.009, R=0.03)
    msg = STORE.deserialize_cdr(scene.hand_markers_cdr(inputs, (1, 2)), MARKERS)
    by = {(k.ns, k.id): k for k in msg.markers}
    assert len(by) == len(msg.markers) == len(scene.hand_marker_specs())
    assert by[("link_D", 0)].scale.x == pytest.approx(0.05)
    assert by[("link_D", 0)].scale.y == pytest.approx(0.018)
    assert by[("link_A", 2)].pose.position.x == pytest.approx(0.1)
    assert by[("object", 0)].scale.x == pytest.approx(0.06)
    assert by[("object", 1)].pose.position.x == pytest.approx(0.015)  # the radius mark
    assert all(k.frame_locked == (k.header.frame_id != "palm") for k in msg.markers)


def test_contact_arrows_follow_the_force_and_are_clamped() -> None:
    inputs = GraspInputs()
    forces = [[2.0, 0.5], [1e4, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]
    points = [[0.01, 0.09], [-0.02, 0.1], [0, 0], [0, 0], [0, 0]]
    normals = [[0.0, 1.0], [1.0, 0.0], [0, 1], [0, 1], [0, 1]]
    data = scene.contact_markers_cdr(inputs, (0, 1), 0b00011, forces, points, normals, "x")
    msg = STORE.deserialize_cdr(data, MARKERS)
    arrows = [k for k in msg.markers if k.ns == "force"]
    assert [k.action for k in arrows] == [0, 0, 2, 2, 2]  # touching bodies A and B only
    a = arrows[0].points
    k = scene.arrow_scale(inputs)
    # force on the object: fn n + ft t with t = (-n_y, n_x)
    assert (a[1].x - a[0].x, a[1].y - a[0].y) == pytest.approx((-0.5 * k, 2.0 * k))
    b = arrows[1].points
    assert math.hypot(b[1].x - b[0].x, b[1].y - b[0].y) == pytest.approx(
        scene.ARROW_MAX_R * inputs.R
    )
    (text,) = [k for k in msg.markers if k.ns == "phase"]
    assert text.text == "x"


def _status_cdr(inputs: GraspInputs) -> bytes:
    from diagnostic_msgs.msg import DiagnosticStatus
    from rclpy.serialization import serialize_message

    msg = rm.status("gripper_sim: trial", "ready", inputs_to_values(inputs))
    assert isinstance(msg, DiagnosticStatus)
    return bytes(serialize_message(msg))


def test_tf_synthesis_covers_every_state_even_before_the_first_status() -> None:
    inputs = GraspInputs(P=0.07, L_L=0.11)
    engine = Engine(inputs)
    engine.reset()
    synth = TfSynthesizer()
    out: list[tuple[int, bytes]] = []
    states = []
    for k in range(20):
        t = m.split_ns(1_000_000 * k)
        engine.step([1.0, 1.0, 0.0, 0.0])
        states.append((t, engine.q.tolist()))
        out += synth.feed(m.JOINT_STATES, m.joint_state_cdr(engine, t), k)
        out += synth.feed(m.OBJECT_POSE, m.object_cdr(engine, t)[0], k)
        if k == 4:  # the status arrives late: the first five states waited for it
            assert len(out) == 5  # only the object frames so far
            out += synth.feed(m.TRIAL_STATUS, _status_cdr(inputs), k)
    links = [(tag, STORE.deserialize_cdr(d, TF)) for tag, d in out]
    links = [(tag, msg) for tag, msg in links if msg.transforms[0].child_frame_id == "link_A"]
    assert sorted(tag for tag, _ in links) == list(range(20))
    for tag, msg in links:
        t, q = states[tag]
        a = msg.transforms[0]
        assert (a.header.stamp.sec, a.header.stamp.nanosec) == t
        assert a.transform.translation.x == pytest.approx(0.035)
        assert 2.0 * math.atan2(a.transform.rotation.z, a.transform.rotation.w) == pytest.approx(
            q[0]
        )
        assert msg.transforms[2].transform.translation.x == pytest.approx(0.11)
