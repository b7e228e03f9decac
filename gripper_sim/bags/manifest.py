"""A ROS sweep's grid, results and manifest, without ROS.

`gripper-sim ros-sweep` (gripper_sim.ros.sweep) runs every non-interfering start of the SGR
grid through the nodes, one trial bag per start, and writes `<bags>/manifest.json` with
what this module describes: the inputs, the grid, the starts and the bag and outcome of
each trial. `gripper_sim.bags.sgr` reads the manifest and the bags back without rclpy.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..analysis.sgr import GridSpec, grid_starts
from ..errors import InputError
from ..model.engine import OUTCOMES
from ..model.params import GraspInputs

__all__ = [
    "MANIFEST_NAME",
    "MANIFEST_FORMAT",
    "PARAMS_NAME",
    "BAG_NAME",
    "RECORDINGS",
    "SweepStarts",
    "SweepTrial",
    "SweepResult",
    "sweep_starts",
    "trial_bag_name",
    "check_bags_dir",
    "write_manifest",
    "read_manifest",
]

MANIFEST_NAME = "manifest.json"
MANIFEST_FORMAT = "gripper_sim.ros_sweep/1"
PARAMS_NAME = "params.yaml"
#: The recorder's `bag_name`: trial bags are `<bags>/sweep_trial<NNNN>`.
BAG_NAME = "sweep"
#: Who writes the bags: "sim" (sim_node's own recording, `record_output`: lossless at any
#: lockstep rate) or "node" (the recorder node, which can lose messages when lockstep
#: outruns it; docs/ROS.md).
RECORDINGS = ("sim", "node")


# --------------------------------------------------------------------------- the grid
@dataclass(frozen=True)
class SweepStarts:
    """The SGR grid and its starts that do not overlap the hand (those are run)."""

    grid: GridSpec
    x: tuple[float, ...]  # m
    y: tuple[float, ...]  # m

    @property
    def n(self) -> int:
        return len(self.x)

    @property
    def n_interfering(self) -> int:
        return self.grid.n - self.n


def sweep_starts(inputs: GraspInputs, step: float | None = None) -> SweepStarts:
    """The cell centres of `grid_starts(inputs, step)` whose disk clears the hand, in grid
    order (the starts sim_node accepts; `compute_sgr` counts the others interfering)."""
    from ..core import layout as L
    from ..core.trial import initial_state, start_clearance
    from ..model.engine import pack_params

    grid = grid_starts(inputs, step)
    prm = pack_params(inputs)
    xs: list[float] = []
    ys: list[float] = []
    for a, b in zip(grid.x.tolist(), grid.y.tolist(), strict=True):
        p = prm.copy()
        p[L.P_X0] = a
        p[L.P_Y0] = b
        if start_clearance(p, initial_state(p)) >= 0.0:
            xs.append(float(a))
            ys.append(float(b))
    return SweepStarts(grid=grid, x=tuple(xs), y=tuple(ys))


def trial_bag_name(trial_id: int) -> str:
    """The recorder's directory name of a trial's bag (`split:=trial`)."""
    return f"{BAG_NAME}_trial{trial_id:04d}"


def check_bags_dir(path: Path) -> None:
    """Refuse a `--bags` path that is a file or a non-empty directory (InputError)."""
    if path.exists() and not path.is_dir():
        raise InputError("--bags", str(path), "exists and is not a directory")
    if path.is_dir() and any(path.iterdir()):
        raise InputError("--bags", str(path), "exists and is not empty; give a new directory")
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise InputError("--bags", str(path), f"{parent} is not a directory")
            if not os.access(parent, os.W_OK | os.X_OK):
                raise InputError("--bags", str(path), f"{parent} is not writable")
            break


# --------------------------------------------------------------------------- results
@dataclass(frozen=True)
class SweepTrial:
    """One start run through ROS: its trial, its bag and what /grasp/outcome said."""

    x: float  # m
    y: float  # m
    trial_id: int
    bag: str  # directory name inside the bags directory
    outcome: str
    reason: str
    termination: str
    time: float  # s of sim time
    steps: int
    wall_time: float  # s, the grasp_at call

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass
class SweepResult:
    """What `run_ros_sweep` ran; `manifest()` is the JSON written next to the bags."""

    inputs: GraspInputs
    starts: SweepStarts
    bags: Path
    domain_id: int
    trials: list[SweepTrial] = field(default_factory=list)
    status: str = "running"  # complete | interrupted | failed
    error: str | None = None
    wall_time: float = 0.0  # s, the trials only (start-up excluded)
    startup_time: float = 0.0  # s, child processes started until all were ready
    idle_bags: list[str] = field(default_factory=list)
    unfinished_bags: list[str] = field(default_factory=list)
    missing_bags: list[str] = field(default_factory=list)
    exit_status: dict[str, int] = field(default_factory=dict)  # of each node process
    recording: str = "sim"  # who wrote the bags (RECORDINGS)

    @property
    def counts(self) -> dict[str, int]:
        """Outcomes of the trials run, and the interfering starts skipped."""
        out = dict.fromkeys(OUTCOMES.values(), 0)
        for t in self.trials:
            out[t.outcome] = out.get(t.outcome, 0) + 1
        out["interfering"] = self.starts.n_interfering
        return out

    @property
    def time_per_trial(self) -> float | None:
        """Mean wall time of one grasp through ROS, s."""
        return self.wall_time / len(self.trials) if self.trials else None

    def manifest(self) -> dict[str, Any]:
        steps = sum(t.steps for t in self.trials)
        return {
            "format": MANIFEST_FORMAT,
            "status": self.status,
            "error": self.error,
            "inputs": self.inputs.as_dict("si"),
            "grid_step": self.starts.grid.step,
            "n_grid": self.starts.grid.n,
            "n_interfering": self.starts.n_interfering,
            "n_starts": self.starts.n,
            "n_run": len(self.trials),
            "counts": self.counts,
            "ros_domain_id": self.domain_id,
            "mode": "lockstep",
            "recording": self.recording,
            "params_file": PARAMS_NAME,
            "startup_time": self.startup_time,
            "wall_time": self.wall_time,
            "time_per_trial": self.time_per_trial,
            "ticks_per_s": steps / self.wall_time if self.wall_time > 0 else None,
            "idle_bags": list(self.idle_bags),
            "unfinished_bags": list(self.unfinished_bags),
            "missing_bags": list(self.missing_bags),
            "exit_status": dict(self.exit_status),
            "starts": [t.as_dict() for t in self.trials],
            "not_run": [
                {"x": a, "y": b}
                for a, b in list(zip(self.starts.x, self.starts.y, strict=True))[len(self.trials) :]
            ],
        }

    def summary(self) -> dict[str, Any]:
        """The JSON-ready result of `gripper-sim ros-sweep --json`."""
        return {
            "status": self.status,
            "error": self.error,
            "bags": str(self.bags),
            "manifest": str(self.bags / MANIFEST_NAME),
            "grid_step": self.starts.grid.step,
            "n_grid": self.starts.grid.n,
            "n_starts": self.starts.n,
            "n_run": len(self.trials),
            "counts": self.counts,
            "wall_time": self.wall_time,
            "startup_time": self.startup_time,
            "time_per_trial": self.time_per_trial,
            "ros_domain_id": self.domain_id,
            "missing_bags": list(self.missing_bags),
        }


def write_manifest(result: SweepResult) -> Path:
    """Write `<bags>/manifest.json` (atomically: a temporary file, then rename)."""
    path = result.bags / MANIFEST_NAME
    tmp = path.with_name(f".{MANIFEST_NAME}.tmp-{os.getpid()}")
    tmp.write_text(json.dumps(result.manifest(), indent=2) + "\n", encoding="utf-8")
    os.replace(tmp, path)
    return path


def read_manifest(path: Path) -> dict[str, Any]:
    """A ros-sweep manifest (InputError naming the file if it is not one)."""
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError("manifest", str(path), f"cannot be read ({exc.strerror})") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError("manifest", str(path), f"is not JSON ({exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != MANIFEST_FORMAT:
        raise InputError("manifest", str(path), f"is not a {MANIFEST_FORMAT} manifest")
    return doc
