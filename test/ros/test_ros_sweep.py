"""`gripper-sim ros-sweep` then `gripper-sim sgr-from-bags` equals `compute_sgr`.

One sweep on a coarse grid (Delta = 0.05 m at the reference hand: 26 cells, 18 starts clear
of the hand) runs sim_node (lockstep, writing the trial bags itself) and grasp_controller
as real processes in a private ROS domain on loopback; every bag holds every tick of its
grasp and a resolvable Foxglove scene, and the SGR, the counts and every start's row of
sgr_starts.csv (outcome, reason, time, final pose, contacts) computed from the bags alone
must equal the grid engine's. The same grid recorded by the recorder node (`--recording
node`, lockstep waiting for it) must be as complete. Then the one-line refusals (exit
status 2) of both commands.
Every wait has a generous timeout; nothing asserts on wall-clock speed.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from foxglove_checks import FrameTree, ns_of, read_bag, stamped_frames
from ros_helpers.graph import domain, node_env

from gripper_sim.analysis.sgr import compute_sgr
from gripper_sim.bags.manifest import MANIFEST_NAME, trial_bag_name
from gripper_sim.model.params import GraspInputs

pytestmark = [pytest.mark.ros, pytest.mark.slow]

STEP = 0.05  # m
SWEEP_TIMEOUT = 900.0  # s: start-up (a cold numba cache compiles for ~15 s per process) + 18 trials
CLI = "import sys; from gripper_sim.cli import main; sys.exit(main())"


def _cli(
    *args: str, env: dict[str, str], timeout: float = 900.0
) -> subprocess.CompletedProcess[str]:
    """A bound on failure only: under the standard load beside a machine at load 20,
    sgr-from-bags with its plots took over 300 s."""
    return subprocess.run(
        [sys.executable, "-c", CLI, *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


@dataclass
class Sweep:
    bags: Path
    manifest: dict[str, Any]
    summary: dict[str, Any]
    env: dict[str, str]
    tmp: Path


def _run_sweep(tmp: Path, domain_id: int, *extra: str) -> Sweep:
    env = node_env(domain_id)
    bags = tmp / "bags"
    done = _cli(
        "ros-sweep", "--grid-step", str(STEP), "--bags", str(bags), "--json", *extra,
        env=env, timeout=SWEEP_TIMEOUT,
    )  # fmt: skip
    logs = "\n".join(
        f"--- {p.name}\n{p.read_text(errors='replace')[-3000:]}"
        for p in sorted((bags / "logs").glob("*.log"))
    )
    assert done.returncode == 0, f"{done.stdout}\n{done.stderr}\n{logs}"
    manifest = json.loads((bags / MANIFEST_NAME).read_text())
    return Sweep(bags, manifest, json.loads(done.stdout), env, tmp)


@pytest.fixture(scope="module")
def sweep(tmp_path_factory: pytest.TempPathFactory) -> Sweep:
    """The default sweep: sim_node writes the trial bags."""
    return _run_sweep(tmp_path_factory.mktemp("ros_sweep"), domain(53))


@pytest.fixture(scope="module")
def node_sweep(tmp_path_factory: pytest.TempPathFactory) -> Sweep:
    """`--recording node`: the recorder node writes them, lockstep waiting for it."""
    return _run_sweep(tmp_path_factory.mktemp("ros_sweep_node"), domain(54), "--recording", "node")


def test_sweep_ran_every_start_and_stopped_the_nodes(sweep: Sweep) -> None:
    m = sweep.manifest
    assert m["status"] == "complete", m["error"]
    assert m["exit_status"] == {"sim_node": 0, "grasp_controller": 0}  # sim_node records
    assert m["recording"] == "sim"
    assert m["n_run"] == m["n_starts"] == 18 and m["n_grid"] == 26
    assert m["grid_step"] == STEP
    assert GraspInputs.from_mapping(m["inputs"]) == GraspInputs()
    assert m["idle_bags"] == [trial_bag_name(1)]  # the sim's start-up trial, never grasped
    assert m["unfinished_bags"] == []
    trials = [t["trial_id"] for t in m["starts"]]
    assert trials == list(range(2, 2 + m["n_run"]))
    for t in m["starts"]:
        closed = (sweep.bags / t["bag"] / "metadata.yaml").is_file()
        assert closed != (t["bag"] in m["missing_bags"]), t
    assert sweep.summary["counts"] == m["counts"]


def test_sgr_from_bags_equals_compute_sgr(sweep: Sweep) -> None:
    _check_sgr_from_bags(sweep)


def _check_sgr_from_bags(sweep: Sweep) -> None:
    out = sweep.tmp / "sgr_from_bags"
    done = _cli("sgr-from-bags", str(sweep.bags), "--out", str(out), "--json", env=sweep.env)
    assert done.returncode == 0, done.stderr
    got = json.loads(done.stdout)
    ref = compute_sgr(GraspInputs(), STEP)
    assert got["sgr"] == ref.sgr
    assert got["counts"] == ref.counts
    assert got["grid_step"] == STEP
    assert got["n_starts"] == ref.grid.n == 26
    assert got["n_bags"] == 18
    assert got["mean_grasp_time"] == pytest.approx(ref.mean_grasp_time, rel=1e-12)
    # every start: outcome, reason, time, final pose and contacts, as the grid engine
    ref_csv = sweep.tmp / "ref.csv"
    ref.write_csv(ref_csv)
    assert (out / "sgr_starts.csv").read_text() == ref_csv.read_text()
    assert (out / "sgr_map.png").stat().st_size > 0
    assert json.loads((out / "summary.json").read_text())["sgr"] == ref.sgr
    # the same from explicit bag directories (manifest found beside them)
    bags = [str(sweep.bags / t["bag"]) for t in sweep.manifest["starts"]]
    bags = [b for b in bags if Path(b).is_dir()]
    done = _cli("sgr-from-bags", *bags, "--out", str(out), "--json", "--no-plots", env=sweep.env)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["counts"] == ref.counts


def test_every_trial_bag_carries_a_resolvable_scene(sweep: Sweep) -> None:
    """Per-trial bags from the sweep are complete (every tick of the grasp, in order) and
    open in Foxglove: each has /tf, its own hand markers and every frame id resolving to
    palm at its stamp (docs/FOXGLOVE.md)."""
    _check_bags(sweep)


def test_a_sweep_recorded_by_the_recorder_node_is_as_complete(node_sweep: Sweep) -> None:
    """The same grid recorded by the recorder node (from DDS, not in sim_node): every
    tick of every grasp in its bag, and the SGR from the bags equals compute_sgr."""
    m = node_sweep.manifest
    assert m["status"] == "complete", m["error"]
    assert m["recording"] == "node"
    assert set(m["exit_status"].values()) == {0}, m["exit_status"]
    assert m["n_run"] == 18 and m["missing_bags"] == [] and m["unfinished_bags"] == []
    _check_bags(node_sweep)
    _check_sgr_from_bags(node_sweep)


def _check_bags(sweep: Sweep) -> None:
    for t in sweep.manifest["starts"]:
        bag = read_bag(sweep.bags / t["bag"])
        assert len(bag.messages["/hand/markers"]) == 1, t["bag"]
        start = ns_of(bag.messages["/hand/markers"][0].markers[0].header.stamp)
        stamps = sorted({ns_of(js.header.stamp) for js in bag.messages["/joint_states"]})
        want = [start + k * 1_000_000 for k in range(t["steps"] + 1)]
        assert stamps[: len(want)] == want, f"{t['bag']}: a tick of the grasp is missing"
        tree = FrameTree(bag.messages["/tf"])
        unresolved = [f for f in stamped_frames(bag) if tree.chain(f[1], f[2]) is None]
        assert not unresolved, (t["bag"], unresolved[:3])


def _one_line_refusal(done: subprocess.CompletedProcess[str], *words: str) -> str:
    assert done.returncode == 2, (done.stdout, done.stderr)
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


def test_ros_sweep_refuses_an_existing_bags_dir(sweep: Sweep) -> None:
    done = _cli("ros-sweep", "--grid-step", str(STEP), "--bags", str(sweep.bags), env=sweep.env)
    _one_line_refusal(done, "--bags", "not empty")
    assert json.loads((sweep.bags / MANIFEST_NAME).read_text()) == sweep.manifest


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--grid-step", "-1"], ["--grid-step"]),
        (["--timeout", "0"], ["--timeout"]),
        (["--grid-step", "0.5"], ["grid_step", "workspace radius"]),
        (["--set", "R=-1"], ["R"]),
    ],
)
def test_ros_sweep_refuses_bad_input(
    sweep: Sweep, tmp_path: Path, args: list[str], words: list[str]
) -> None:
    bags = tmp_path / "new"
    _one_line_refusal(_cli("ros-sweep", "--bags", str(bags), *args, env=sweep.env), *words)
    assert not bags.exists()


def test_sgr_from_bags_refuses_a_bag_without_outcome(sweep: Sweep) -> None:
    idle = sweep.bags / trial_bag_name(1)
    done = _cli("sgr-from-bags", str(idle), "--no-plots", env=sweep.env)
    _one_line_refusal(done, str(idle), "no /grasp/outcome of its trial 1")


def test_sgr_from_bags_refuses_an_incomplete_grid(sweep: Sweep) -> None:
    trials = sweep.manifest["starts"]
    # leave out the last trial whose bag holds only its own outcome
    own = [t for t in trials if (sweep.bags / t["bag"]).is_dir()]
    bags = [str(sweep.bags / t["bag"]) for t in own[:-1]]
    done = _cli("sgr-from-bags", *bags, "--no-plots", env=sweep.env)
    _one_line_refusal(done, "the grid is incomplete")


def test_sgr_from_bags_refuses_duplicate_starts(sweep: Sweep, tmp_path: Path) -> None:
    first = sweep.manifest["starts"][0]["bag"]
    copy = tmp_path / "again" / first
    shutil.copytree(sweep.bags / first, copy)
    done = _cli("sgr-from-bags", str(sweep.bags), str(copy), "--no-plots", env=sweep.env)
    _one_line_refusal(done, "give each start once")


def test_sgr_from_bags_refuses_starts_off_the_grid(sweep: Sweep) -> None:
    done = _cli(
        "sgr-from-bags", str(sweep.bags), "--grid-step", "0.04", "--no-plots", env=sweep.env
    )
    _one_line_refusal(done, "not a cell centre of the grid")


def test_sgr_from_bags_refuses_other_inputs(sweep: Sweep) -> None:
    done = _cli("sgr-from-bags", str(sweep.bags), "--R", "0.045", "--no-plots", env=sweep.env)
    _one_line_refusal(done, "was recorded with R = 0.04")
