"""Every `GraspInputs` field as a ROS 2 parameter value, without ROS: names, types, the
documentation of each field, and the exact text form the nodes' status messages carry.

ROS parameters cannot be null: for the two optional fields, 0.0 means unset
(`F_r = 0`: use T_A..T_D; `mass = 0`: rho pi R^2 H). The rclpy side (descriptors,
declaring, validating changes) is gripper_sim.ros.parameters.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from ..errors import InputError
from ..model.params import CHOICES, FIELD_UNITS, GraspInputs

__all__ = [
    "FIELDS",
    "START_FIELDS",
    "OPTIONAL_FIELDS",
    "STRING_FIELDS",
    "DOC",
    "unit",
    "exact_float",
    "to_ros",
    "from_ros",
    "inputs_to_values",
    "inputs_from_values",
    "differing",
]

#: Every GraspInputs field, in declaration order.
FIELDS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(GraspInputs))
#: Fields that may change while a trial runs (they take effect at the next reset).
START_FIELDS: frozenset[str] = frozenset({"x_i", "y_i"})
#: Fields whose `None` is written 0.0 on the ROS side.
OPTIONAL_FIELDS: frozenset[str] = frozenset({"F_r", "mass"})
#: Fields whose values are words (each with its choices in model.params.CHOICES).
STRING_FIELDS: frozenset[str] = frozenset(CHOICES)

_UNIT = {"length": "m", "angle": "rad"}

DOC: dict[str, tuple[str, str]] = {
    "P": ("palm width", "> 0"),
    "P_O": ("palm offset (palm face from the joint line)", ">= 0"),
    "L_L": ("lower link length", "> 0"),
    "L_U": ("upper link length", ">= 0"),
    "E_1": ("finger 1 half thickness (link offset)", ">= 0"),
    "E_2": ("finger 2 half thickness (link offset)", ">= 0"),
    "alpha_A_i": ("initial angle of link A from +x", "0 <= alpha_A_i <= q_max_lower"),
    "alpha_B_i": ("initial angle of link B from +x", "0 <= pi - alpha_B_i <= q_max_lower"),
    "alpha_C_i": ("initial angle of link C relative to A", "0 <= alpha_C_i <= q_max_upper"),
    "alpha_D_i": ("initial angle of link D relative to B", "0 <= alpha_D_i <= q_max_upper"),
    "q_max_lower": ("travel limit of the lower joints (closing coordinate)", "0 < q <= pi"),
    "q_max_upper": ("travel limit of the upper joints", "0 < q <= pi"),
    "omega_A": ("closing speed of joint A when driven", "> 0"),
    "omega_B": ("closing speed of joint B when driven", "> 0"),
    "omega_C": ("closing speed of joint C when driven", "> 0"),
    "omega_D": ("closing speed of joint D when driven", "> 0"),
    "F_r": ("torque limit factor, T = F_r m g S (Eq. 19); 0 = use T_A..T_D", "> 0, or 0"),
    "T_A": ("switch-over torque of joint A (only with F_r = 0)", "> 0"),
    "T_B": ("switch-over torque of joint B (only with F_r = 0)", "> 0"),
    "T_C": ("torque limit of joint C (only with F_r = 0)", "> 0"),
    "T_D": ("torque limit of joint D (only with F_r = 0)", "> 0"),
    "torque_reference": ("length in T = F_r m g (S or P)", "'S' or 'P'"),
    "R": ("object radius", "> 0"),
    "H": ("object height", "> 0"),
    "rho": ("object density", "> 0"),
    "mass": ("object mass; 0 = rho pi R^2 H", "> 0, or 0"),
    "x_i": ("initial object centre x (frame palm)", "y_i >= 0, |(x_i, y_i)| <= S/2, clear"),
    "y_i": ("initial object centre y (frame palm)", "y_i >= 0, |(x_i, y_i)| <= S/2, clear"),
    "mu_L": ("static friction object-link and object-palm", ">= 0"),
    "mu_S": ("static friction object-surface", ">= 0"),
    "dynamic_factor": ("dynamic friction = factor * static", "0 < factor <= 1"),
    "g": ("gravity", "> 0"),
    "dt": ("time step", "0 < dt <= 0.01, t_max/dt <= 5e6"),
    "t_max": ("time cap of one trial", "> 0"),
    "first_contact": ("first-contact velocity model", "'impulse' or 'paper'"),
    "end_shape_lower": ("end shape of the lower links A, B", "'round' or 'square'"),
    "end_shape_upper": ("end shape of the upper links C, D", "'round' or 'square' (L_U > 0)"),
    "finger_interference": ("links of the two fingers collide", "'off' or 'on'"),
}


def unit(name: str) -> str:
    kind = FIELD_UNITS[name]
    return _UNIT.get(kind, kind)


def exact_float(value: int) -> float | None:
    """`value` as a double if the double is exactly that integer, else None."""
    try:
        f = float(value)
    except OverflowError:
        return None
    return f if int(f) == value else None


def to_ros(name: str, value: Any) -> Any:
    """A GraspInputs field value as a ROS parameter value."""
    if value is None:
        return 0.0
    if name in STRING_FIELDS:
        return str(value)
    return float(value)


def from_ros(name: str, value: Any) -> Any:
    """A ROS parameter value as a GraspInputs field value (InputError if the type is wrong)."""
    if name in STRING_FIELDS:
        if not isinstance(value, str):
            raise InputError(name, value, f"must be a string: {DOC[name][1]}")
        return value
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(name, value, f"must be a number in {unit(name)}")
    if isinstance(value, int) and exact_float(value) is None:
        raise InputError(
            name, value, f"must be a number in {unit(name)} (this integer is no double)"
        )
    v = float(value)
    if name in OPTIONAL_FIELDS and v == 0.0:
        return None
    return v


def inputs_to_values(inputs: GraspInputs, prefix: str = "input.") -> dict[str, str]:
    """Every field as exact text (floats as repr, None as ''), for a status message."""
    out: dict[str, str] = {}
    for name in FIELDS:
        value = getattr(inputs, name)
        if value is None:
            out[prefix + name] = ""
        else:
            out[prefix + name] = repr(value) if isinstance(value, float) else str(value)
    return out


def inputs_from_values(values: Mapping[str, str], prefix: str = "input.") -> GraspInputs:
    """The inverse of `inputs_to_values` (InputError if a field is missing or invalid)."""
    data: dict[str, Any] = {}
    for name in FIELDS:
        text = values.get(prefix + name)
        if text is None:
            raise InputError(prefix + name, None, "missing from the status message")
        if name in STRING_FIELDS:
            data[name] = text
        elif text == "":
            data[name] = None
        else:
            try:
                data[name] = float(text)
            except ValueError:
                raise InputError(name, text, "must be a number") from None
    return GraspInputs.from_mapping(data, units="si")


def differing(a: GraspInputs, b: GraspInputs) -> list[str]:
    """Names of the fields whose values differ between `a` and `b`."""
    return [name for name in FIELDS if getattr(a, name) != getattr(b, name)]
