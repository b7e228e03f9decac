"""Robustness of the nodes against what the middleware and rcl do: command-line overrides.

`spin.rcl_value` types a `-p` value the way rcl does (the nodes compare it with what rcl
kept to find overrides that rcl dropped for their type); checked here against rcl itself,
in this process, in a private domain on loopback.
"""

from __future__ import annotations

import math
from typing import Any

import pytest
import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.context import Context
from rclpy.node import Node
from ros_helpers.graph import domain

from gripper_sim.nodes.spin import command_line_overrides, rcl_value

pytestmark = pytest.mark.ros

#: Spellings whose type is easy to get wrong: octal and hex integers, a leading 0 that is
#: no octal (a double), YAML's and C's infinities, out-of-range numbers (strings in rcl),
#: YAML 1.1 booleans, quoted scalars, sequences, comments.
SPELLINGS = [
    "0", "-3", "+7", "010", "08", "0x10", "-0x1F", "0x", "1.5", ".5", "5.", "1e-2", "1E5",
    "0x1.8p3", "inf", "-inf", "nan", ".inf", "-.Inf", ".NaN", "infinity", "1e999", "1e-400",
    "5e-324", "0e0", "true", "yes", "y", "N", "off", "abc", "'5'", '"true"', "a b", "~",
    "1_000", "0b101", "1e", "9223372036854775807", "9223372036854775808", "12 # note",
    "[1, 2]", "[a, b]", "[true, false]", "[0.5, 1e3]",
]  # fmt: skip


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if type(a) is not type(b):
        return False
    return bool(a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b)))


def test_rcl_value_types_like_rcl() -> None:
    args = ["prog", "--ros-args"]
    for i, text in enumerate(SPELLINGS):
        args += ["-p", f"p{i}:={text}"]
    context = Context()
    rclpy.init(args=args, context=context, domain_id=domain(81))
    try:
        node = Node("typing", context=context)
        for i, text in enumerate(SPELLINGS):
            loose = ParameterDescriptor(dynamic_typing=True)
            kept = node.declare_parameter(f"p{i}", None, loose).value
            kept = list(kept) if isinstance(kept, list | tuple) or hasattr(kept, "tolist") else kept
            assert _same(rcl_value(text), kept), (text, rcl_value(text), kept)
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def test_command_line_overrides_inside_ros_args_only() -> None:
    args = ["prog", "-p", "x:=1", "--ros-args", "-r", "-p:=/a", "-p", "gripper_sim:y:=2.5"]
    args += ["--params-file", "f.yaml", "--param", "z:=[a]", "--", "-p", "w:=3"]
    found = [(o.node, o.name, o.value) for o in command_line_overrides(args)]
    assert found == [("gripper_sim", "y", 2.5), (None, "z", ["a"])]
