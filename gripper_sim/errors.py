"""The package's exception hierarchy: every error gripper_sim raises on purpose."""

from __future__ import annotations

__all__ = [
    "GripperSimError",
    "InputError",
    "SimulationError",
    "BagError",
    "BagInputError",
    "RosError",
]


class GripperSimError(Exception):
    """Root of every error raised deliberately by gripper_sim."""


class InputError(GripperSimError, ValueError):
    """A user input (YAML, CLI flag, ROS parameter, service call) is invalid.

    The message names the field, the value given and what is allowed, in one line.
    """

    def __init__(self, field: str, value: object, allowed: str) -> None:
        self.field = field
        self.value = value
        self.allowed = allowed
        super().__init__(f"invalid input: {field} = {value!r}: {allowed}")


class SimulationError(GripperSimError, RuntimeError):
    """The engine reached a state it cannot continue from (a defect, reported clearly)."""


class BagError(GripperSimError, OSError):
    """A bag cannot be written, read or recovered."""


class BagInputError(BagError, InputError):
    """A bag the user named is missing, empty, truncated or not a bag: bad input (exit 2)."""

    def __init__(self, field: str, path: object, problem: str) -> None:
        InputError.__init__(self, field, str(path), problem)


class RosError(GripperSimError, RuntimeError):
    """A ROS 2 exchange failed: a node or service is missing, a call timed out or was refused."""
