"""Every `GraspInputs` field as a ROS 2 parameter: descriptors, reading, validation.

Both nodes declare the same parameters (one name per field, SI units, loaded from
config/gripper_sim.params.yaml) and validate every change with `GraspInputs` itself, so a
refusal names the field, the value and what is allowed.

ROS parameters cannot be null: for the two optional fields, 0.0 means unset
(`F_r = 0`: use T_A..T_D; `mass = 0`: rho pi R^2 H). Numeric fields accept integers
(`L_L:=1`) and store them as doubles (an integer no double equals exactly is refused). An
override of a name no node of the process declares is an InputError (spin.check_overrides).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from ..errors import InputError
from ..model.engine import check_start
from ..model.params import GraspInputs
from ..protocol.parameters import (
    DOC,
    FIELDS,
    STRING_FIELDS,
    exact_float,
    from_ros,
    to_ros,
    unit,
)
from .spin import check_overrides

__all__ = [
    "descriptor",
    "declare_grasp_parameters",
    "grasp_inputs",
    "apply_changes",
    "coerce_numbers",
    "refusal",
]


def descriptor(name: str) -> ParameterDescriptor:
    """The descriptor of field `name`: description with unit, constraints as text."""
    what, allowed = DOC[name]
    kind = "string" if name in STRING_FIELDS else f"double, {unit(name)}"
    return ParameterDescriptor(
        description=f"{what} [{kind}] (GraspInputs.{name})",
        additional_constraints=allowed,
        dynamic_typing=True,  # integers are accepted and stored as doubles
    )


def declare_grasp_parameters(node: Node, defaults: GraspInputs | None = None) -> None:
    """Declare every GraspInputs field on `node` (overrides from --params-file / -p win)."""
    base = defaults if defaults is not None else GraspInputs()
    ints = []
    for name in FIELDS:
        value = node.declare_parameter(
            name, to_ros(name, getattr(base, name)), descriptor(name)
        ).value
        # integer overrides (-p L_L:=1) are stored as doubles from the start
        numeric = name not in STRING_FIELDS
        if numeric and isinstance(value, int) and not isinstance(value, bool):
            exact = exact_float(value)
            if exact is not None:
                ints.append(Parameter(name, Parameter.Type.DOUBLE, exact))
    if ints:
        node.set_parameters(ints)


def grasp_inputs(node: Node) -> GraspInputs:
    """The node's parameters as GraspInputs, start checked (InputError names the field).

    Called once the node has declared all its parameters, it first checks that every
    override rcl found names a declared parameter (spin.check_overrides)."""
    check_overrides(node)
    values = {name: node.get_parameter(name).value for name in FIELDS}
    inputs = _build(values)
    check_start(inputs)
    return inputs


def _build(values: Mapping[str, Any]) -> GraspInputs:
    return GraspInputs.from_mapping({k: from_ros(k, v) for k, v in values.items()}, units="si")


def apply_changes(current: GraspInputs, params: Iterable[Parameter]) -> GraspInputs:
    """`current` with the GraspInputs fields among `params` changed, validated as a whole
    (InputError naming the field); parameters that are not fields are ignored."""
    changes: dict[str, Any] = {}
    for p in params:
        if p.name not in FIELDS:
            continue
        if p.type_ == Parameter.Type.NOT_SET:
            raise InputError(p.name, None, "cannot be undeclared")
        changes[p.name] = from_ros(p.name, p.value)
    if not changes:
        return current
    try:
        updated = current.replace(**changes)
        check_start(updated)
    except InputError as exc:
        if set(exc.field.split(", ")) & changes.keys():
            raise
        # a relation with a field that did not change: name the changed field(s) too
        raise InputError(
            ", ".join(changes),
            tuple(changes.values()) if len(changes) > 1 else next(iter(changes.values())),
            f"conflicts with {exc.field} = {exc.value!r}: {exc.allowed}",
        ) from None
    return updated


def coerce_numbers(params: list[Parameter]) -> list[Parameter]:
    """Pre-set callback: integer values of numeric fields become doubles (when exact; an
    inexact one stays an integer and is refused by `from_ros`)."""
    out = []
    for p in params:
        exact = exact_float(p.value) if p.type_ == Parameter.Type.INTEGER else None
        if p.name in FIELDS and p.name not in STRING_FIELDS and exact is not None:
            out.append(Parameter(p.name, Parameter.Type.DOUBLE, exact))
        else:
            out.append(p)
    return out


def refusal(exc: InputError) -> SetParametersResult:
    """A failed SetParametersResult whose reason is the InputError's one line."""
    return SetParametersResult(
        successful=False, reason=f"{exc.field} = {exc.value!r}: {exc.allowed}"
    )
