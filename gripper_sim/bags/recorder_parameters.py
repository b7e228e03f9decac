"""The recorder node's parameters and what each may be: ROS-free (ros/recorder.py declares
them from `declarations()`; docs/ROS.md, "Recorder", has the full table).

- `output` (string, `bags`): directory that receives the bags.
- `bag_name` (string, `grasp_YYYYmmdd_HHMMSS` at start-up): name of the bag directory.
- `split` (`session` | `trial`): one bag for the whole run, or one bag
  `<output>/<bag_name>_trial<NNNN>` per trial of the simulator (bags/router.py); then
  `<output>/<bag_name>_journal` also holds every message as taken, so that a killed
  recorder loses no more than in a session bag (removed after a clean exit).
- `topics` (string array, empty): topics to record; empty records every topic in the graph
  except /rosout and /parameter_events (and hidden topics), re-discovered every 0.5 s.
- `qos_depth` (integer, 10000): KEEP_LAST depth of every subscription.
- `realtime_priority` (integer, 40): SCHED_FIFO priority of the taking thread and of the
  middleware's threads, the writer thread then SCHED_FIFO 1 (0: normal scheduling).
- `tf` (bool, true): write /tf (tf2_msgs/TFMessage) into every bag, computed from the
  recorded /joint_states, /object/pose and /trial/status (bags/tf_synth.py).

`validate_parameter` judges a value at start-up and at run time; `change_refusal` adds
the rule that the parameters a recording is made of cannot change while it runs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .recording import default_bag_name

__all__ = [
    "PARAMETERS",
    "declarations",
    "FIXED_PARAMETERS",
    "SPLIT_MODES",
    "MAX_QOS_DEPTH",
    "QOS_DEPTH",
    "REALTIME_PRIORITY",
    "validate_parameter",
    "change_refusal",
]

#: The recorder's parameters (validated by `validate_parameter`).
PARAMETERS = ("output", "bag_name", "split", "qos_depth", "realtime_priority", "tf", "topics")
#: Fixed while recording: a change needs a restart of the recorder.
FIXED_PARAMETERS = ("output", "bag_name", "split", "tf", "realtime_priority")
SPLIT_MODES = ("session", "trial")
MAX_QOS_DEPTH = 1_000_000
#: Default KEEP_LAST depth: the reader's queue rides out a 10 s stall of the recorder at
#: 1 kHz (1000 lost 50 of 10,000 states under the standard load, docs/PERFORMANCE.md).
QOS_DEPTH = 10_000
REALTIME_PRIORITY = 40


def declarations() -> list[tuple[str, Any, str]]:
    """(name, default, description) of each parameter but `topics` (a string array,
    declared apart: its default, [], has no type in rclpy); `bag_name` from the time now."""
    return [
        ("output", "bags", "directory that receives the bags"),
        ("bag_name", default_bag_name(), "bag directory name (under output)"),
        ("split", "session", "'session': one bag; 'trial': one per trial"),
        (
            "qos_depth",
            QOS_DEPTH,
            "KEEP_LAST depth of every (reliable) subscription (10000: 10 s at 1 kHz)",
        ),
        (
            "realtime_priority",
            REALTIME_PRIORITY,
            "SCHED_FIFO priority of the thread that takes messages and of the middleware's "
            "threads (0: normal scheduling); below sim_node's (50), above every normal "
            "process, so a busy machine cannot starve the taking",
        ),
        (
            "tf",
            True,
            "write /tf computed from /joint_states, /object/pose and /trial/status (the "
            "frame tree Foxglove needs, docs/FOXGLOVE.md); the graph's own /tf is then not "
            "recorded",
        ),
    ]


def validate_parameter(name: str, value: Any) -> str | None:
    """Why `value` is not allowed for parameter `name`, or None if it is fine."""
    if name == "output":
        if not isinstance(value, str) or not value.strip():
            return "must be a non-empty directory path"
        out = Path(value)
        if out.exists() and not out.is_dir():
            return "is a file; must be a directory that receives the bags"
        if out.is_dir() and ((out / "metadata.yaml").exists() or any(out.glob("*.mcap"))):
            return "is itself a bag; give the directory that should receive the new bags"
    elif name == "bag_name":
        if not isinstance(value, str) or not value.strip():
            return "must be a non-empty directory name"
        if "/" in value or value in (".", ".."):
            return "must be a plain directory name (no '/'); put the directory in 'output'"
    elif name == "tf":
        if not isinstance(value, bool):
            return "must be true or false"
    elif name == "split":
        if value not in SPLIT_MODES:
            return "must be 'session' or 'trial'"
    elif name == "qos_depth":
        if isinstance(value, bool) or not isinstance(value, int):
            return "must be an integer"
        if not 1 <= value <= MAX_QOS_DEPTH:
            return f"must be an integer in [1, {MAX_QOS_DEPTH}]"
    elif name == "realtime_priority":
        if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 98:
            return "must be an integer in [0, 98] (0: normal scheduling)"
    elif name == "topics":
        if not isinstance(value, list | tuple) or not all(isinstance(t, str) for t in value):
            return "must be a list of topic names"
        for topic in value:
            if not topic.startswith("/") or topic.endswith("/") or "//" in topic:
                return f"{topic!r} is not an absolute topic name such as '/joint_states'"
    return None


def change_refusal(name: str, value: Any, current: Any) -> str | None:
    """Why the recorder refuses to set `name` from `current` to `value` while recording
    (the reason a set_parameters answer gives), or None if it may."""
    reason = validate_parameter(name, value)
    if reason is not None:
        return f"{name} = {value!r}: {reason}"
    if name in FIXED_PARAMETERS and value != current:
        return f"{name} is fixed while recording; restart the recorder to change it"
    return None
