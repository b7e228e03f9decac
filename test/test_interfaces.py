"""The interface packages of interfaces/ as scripts/setup.sh builds them into the venv:
they import, their fields are upstream Jazzy's, and their RIHS01 type hashes are those of
the definitions (for tf2_msgs: those of rosbags' Jazzy typestore, i.e. upstream's), so the
types interoperate with a Jazzy install's nodes."""

from __future__ import annotations

import importlib
import json
import sys
from pathlib import Path
from typing import Any

import pytest
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

REPO = Path(__file__).resolve().parents[1]
INTERFACES = REPO / "interfaces"
SHARE = Path(sys.prefix) / "share"

tf2_msgs = pytest.importorskip("tf2_msgs.msg")
control_msgs = pytest.importorskip("control_msgs.action")

# Upstream Jazzy field lists (tf2_msgs 0.36.4, control_msgs 5.8.0), as rclpy reports them.
UPSTREAM_FIELDS = {
    "tf2_msgs.msg.TFMessage": {"transforms": "sequence<geometry_msgs/TransformStamped>"},
    "tf2_msgs.msg.TF2Error": {"error": "uint8", "error_string": "string"},
    "control_msgs.msg.GripperCommand": {"position": "double", "max_effort": "double"},
    "control_msgs.action.GripperCommand.Goal": {"command": "control_msgs/GripperCommand"},
    "control_msgs.action.GripperCommand.Result": {
        "position": "double",
        "effort": "double",
        "stalled": "boolean",
        "reached_goal": "boolean",
    },
    "control_msgs.action.GripperCommand.Feedback": {
        "position": "double",
        "effort": "double",
        "stalled": "boolean",
        "reached_goal": "boolean",
    },
    "control_msgs.action.ParallelGripperCommand.Goal": {"command": "sensor_msgs/JointState"},
    "control_msgs.action.ParallelGripperCommand.Result": {
        "state": "sensor_msgs/JointState",
        "stalled": "boolean",
        "reached_goal": "boolean",
    },
    "control_msgs.action.ParallelGripperCommand.Feedback": {"state": "sensor_msgs/JointState"},
}


def _resolve(dotted: str) -> Any:
    """`tf2_msgs.msg.TFMessage` or `control_msgs.action.GripperCommand.Goal`."""
    package, kind, *names = dotted.split(".")
    obj = importlib.import_module(f"{package}.{kind}")
    for name in names:
        obj = getattr(obj, name)
    return obj


@pytest.mark.parametrize("name", sorted(UPSTREAM_FIELDS))
def test_fields_are_upstreams(name: str) -> None:
    interface = _resolve(name)
    assert interface.get_fields_and_field_types() == UPSTREAM_FIELDS[name]


def _built_hash(package: str, kind: str, name: str) -> str:
    path = SHARE / package / kind / f"{name}.json"
    if not path.is_file():
        pytest.skip(f"{path.name} not in this environment (a Jazzy install's own package)")
    data = json.loads(path.read_text())
    wanted = f"{package}/{kind}/{name}"
    return next(h["hash_string"] for h in data["type_hashes"] if h["type_name"] == wanted)


@pytest.mark.parametrize("name", ["TFMessage", "TF2Error"])
def test_tf2_msgs_hashes_equal_upstream_jazzy(name: str) -> None:
    store = get_typestore(Stores.ROS2_JAZZY)  # upstream Jazzy's definitions
    assert _built_hash("tf2_msgs", "msg", name) == store.hash_rihs01(f"tf2_msgs/msg/{name}")


def test_control_msgs_hash_equals_its_definition() -> None:
    """The built GripperCommand message hashes as its definition does (rosbags computes
    RIHS01 independently of rosidl), and that definition's fields are upstream's."""
    store = get_typestore(Stores.ROS2_JAZZY)
    text = (INTERFACES / "control_msgs" / "msg" / "GripperCommand.msg").read_text()
    store.register(get_types_from_msg(text, "control_msgs/msg/GripperCommand"))
    want = store.hash_rihs01("control_msgs/msg/GripperCommand")
    assert _built_hash("control_msgs", "msg", "GripperCommand") == want


def test_interfaces_are_colcon_ignored() -> None:
    """On a standard Jazzy install tf2_msgs and control_msgs come from the distribution:
    colcon must not build these copies when the repository sits in a workspace."""
    assert (INTERFACES / "COLCON_IGNORE").is_file()
    manifest = (REPO / "package.xml").read_text()
    for package in ("tf2_msgs", "control_msgs"):
        assert f"<exec_depend>{package}</exec_depend>" in manifest
