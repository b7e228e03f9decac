"""A grid of starts through ROS 2: one recorded trial bag per start, and a manifest.

`run_ros_sweep(inputs, bags)` starts sim_node (lockstep mode, so each trial equals
`simulate()` bit for bit) and grasp_controller as child processes in a private ROS domain
on loopback, both loading one params file written from `inputs`; the trial bags
(`sweep_trial<NNNN>` in `bags`) are written by sim_node itself (`recording="sim"`, its
`record_output`: lossless however fast lockstep runs) or by the recorder node
(`recording="node"`, `split:=trial`), which lockstep waits for (protocol/recorder_gate.py).
It then runs every non-interfering start of the SGR grid (`grid_starts`; starts whose
disk overlaps the hand are skipped, as `compute_sgr` counts them) with
`GraspClient.grasp_at`, waits until the bags' writer reports every outcome recorded (its
/diagnostics), stops the nodes with SIGINT (the writer closes every bag)
and writes `bags/manifest.json`: the inputs, the grid step, the starts and the bag of
each trial. `gripper_sim.bags.sgr` computes the SGR from those bags alone.

This module imports rclpy only inside `run_ros_sweep`: the grid and manifest helpers work
without ROS.
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import os
import random
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from types import FrameType
from typing import Any

import yaml

from ..bags.manifest import (
    BAG_NAME,
    PARAMS_NAME,
    RECORDINGS,
    SweepResult,
    SweepTrial,
    check_bags_dir,
    sweep_starts,
    trial_bag_name,
    write_manifest,
)
from ..errors import InputError, RosError
from ..model.params import GraspInputs
from ..protocol.messages import DIAGNOSTICS, GRASP_OUTCOME
from .publication import ENV as PUBLICATION_ENV
from .publication import publication_mode_for

__all__ = [
    "params_yaml",
    "free_domain_id",
    "run_ros_sweep",
]

LOG_DIR = "logs"
INITIAL_TRIAL = 1  # sim_node's trial at start-up: never grasped (the first grasp resets)
STARTUP_TIMEOUT = 180.0  # s: discovery and start-up (a cold numba cache compiles ~15 s)
STOP_TIMEOUT = 30.0  # s per node after SIGINT, then SIGKILL
#: Before the first trial: (topic, publishing node, subscribing nodes) that must be in the
#: graph (the lockstep loop, the controller's view of the trial, what every bag needs).
#: "recorder" stands for the node that writes the bags: the recorder node, or gripper_sim
#: itself with `recording="sim"` (which publishes the sim topics it writes).
GRAPH: tuple[tuple[str, str, tuple[str, ...]], ...] = (
    ("/joint_states", "gripper_sim", ("grasp_controller", "recorder")),
    ("/joint_commands", "grasp_controller", ("gripper_sim",)),
    ("/trial/status", "gripper_sim", ("grasp_controller", "recorder")),
    ("/trial_id", "gripper_sim", ("recorder",)),
    ("/grasp/outcome", "grasp_controller", ("recorder",)),
    ("/grasp/phase", "grasp_controller", ("recorder",)),
)
SERVICES = (
    "/gripper_sim/reset",
    "/gripper_sim/set_parameters_atomically",
    "/grasp_controller/start_grasp",
)
GRAPH_SETTLE_S = 1.0  # s after the graph is complete, before the first trial
NODES = ("recorder", "sim_node", "grasp_controller")


# --------------------------------------------------------------------------- files
def params_yaml(inputs: GraspInputs, **node_params: Any) -> str:
    """A ROS 2 params file (`/**: ros__parameters:`) with every GraspInputs field in SI
    (as config/gripper_sim.params.yaml; None is 0.0) and extra node parameters."""
    from ..protocol.parameters import FIELDS, to_ros

    values: dict[str, Any] = {name: to_ros(name, getattr(inputs, name)) for name in FIELDS}
    values.update(node_params)
    header = "# Written by gripper-sim ros-sweep: the inputs of sim_node and grasp_controller.\n"
    return header + yaml.safe_dump({"/**": {"ros__parameters": values}}, sort_keys=False)


def _port_free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind(("0.0.0.0", port))
        except OSError:
            return False
    return True


def free_domain_id(candidates: Sequence[int] = tuple(range(1, 100))) -> int:
    """A ROS_DOMAIN_ID in which no DDS participant of this machine is running: its
    discovery ports (RTPS: 7400 + 250 d, unicast 7410 + 250 d + 2 p) can be bound."""
    order = list(candidates)
    random.shuffle(order)
    for d in order:
        base = 7400 + 250 * d
        ports = [base, base + 1] + [base + 10 + 2 * p + k for p in range(8) for k in (0, 1)]
        if all(_port_free(port) for port in ports):
            return d
    raise RosError("no free ROS_DOMAIN_ID found; set ROS_DOMAIN_ID")


# --------------------------------------------------------------------------- processes
def _die_with_parent() -> None:  # pragma: no cover - runs in the child before exec
    """Linux: the child gets SIGINT when ros-sweep dies (even by SIGKILL)."""
    with contextlib.suppress(Exception):
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGINT)  # PR_SET_PDEATHSIG


class _Children:
    """The node processes: own session (a terminal's Ctrl-C reaches only ros-sweep, which
    stops them in order), logs in `<bags>/logs/`."""

    def __init__(self, env: Mapping[str, str], logs: Path) -> None:
        self.env = dict(env)
        self.logs = logs
        self.procs: dict[str, subprocess.Popen[bytes]] = {}

    def start(self, name: str, ros_args: Sequence[str]) -> None:
        """`python -m gripper_sim.ros.<name> --ros-args ...`, output to its log."""
        argv = [sys.executable, "-m", f"gripper_sim.ros.{name}", "--ros-args", *ros_args]
        with (self.logs / f"{name}.log").open("wb") as out:
            self.procs[name] = subprocess.Popen(
                argv,
                env=self.env,
                stdin=subprocess.DEVNULL,
                stdout=out,
                stderr=subprocess.STDOUT,
                start_new_session=True,
                preexec_fn=_die_with_parent if sys.platform == "linux" else None,
            )

    def last_line(self, name: str) -> str:
        try:
            lines = (self.logs / f"{name}.log").read_text(errors="replace").strip().splitlines()
        except OSError:
            return ""
        return lines[-1].strip() if lines else ""

    def check(self) -> None:
        """RosError if a node process has exited."""
        for name, proc in self.procs.items():
            rc = proc.poll()
            if rc is not None:
                how = f"was killed by signal {-rc}" if rc < 0 else f"exited with status {rc}"
                last = "" if rc < 0 else f": {self.last_line(name) or '(no output)'}"
                raise RosError(f"{name} {how}{last} (log: {self.logs / (name + '.log')})")

    def stop(self, names: Sequence[str]) -> dict[str, int]:
        """SIGINT to `names` together, wait; SIGKILL after STOP_TIMEOUT. Exit statuses."""
        for name in names:
            proc = self.procs.get(name)
            if proc is not None and proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    proc.send_signal(signal.SIGINT)
        out: dict[str, int] = {}
        deadline = time.monotonic() + STOP_TIMEOUT
        for name in names:
            proc = self.procs.get(name)
            if proc is None:
                continue
            try:
                out[name] = proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.kill()
                out[name] = proc.wait()
        return out


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM (and SIGHUP) raise KeyboardInterrupt, like Ctrl-C (main thread only)."""

    def handler(signum: int, frame: FrameType | None) -> None:
        raise KeyboardInterrupt

    old: dict[int, Any] = {}
    try:
        for sig in (signal.SIGTERM, signal.SIGHUP):
            old[sig] = signal.signal(sig, handler)
    except ValueError:  # not the main thread: leave the handlers alone
        old = {}
    try:
        yield
    finally:
        for signum, h in old.items():
            signal.signal(signum, h)


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """SIGINT, SIGTERM and SIGHUP ignored meanwhile (main thread only)."""
    old: dict[int, Any] = {}
    with contextlib.suppress(ValueError):  # not the main thread
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            old[sig] = signal.signal(sig, signal.SIG_IGN)
    try:
        yield
    finally:
        for signum, h in old.items():
            signal.signal(signum, h)


def _ros_env(domain_id: int) -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)
    root = str(Path(__file__).resolve().parents[1])  # the children import this gripper_sim
    env["PYTHONPATH"] = os.pathsep.join([root, env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env["PYTHONUNBUFFERED"] = "1"
    env["RCUTILS_COLORIZED_OUTPUT"] = "0"
    # the nodes run in lockstep: synchronous publication suits it (ros/publication.py)
    env.setdefault(PUBLICATION_ENV, publication_mode_for("lockstep"))
    return env


def _domain_from_env() -> int | None:
    text = os.environ.get("ROS_DOMAIN_ID", "").strip()
    if not text:
        return None
    try:
        value = int(text)
    except ValueError:
        raise InputError("ROS_DOMAIN_ID", text, "must be an integer in 0..232") from None
    if not 0 <= value <= 232:
        raise InputError("ROS_DOMAIN_ID", text, "must be an integer in 0..232")
    return value


# --------------------------------------------------------------------------- the sweep
def run_ros_sweep(
    inputs: GraspInputs,
    bags: str | Path,
    step: float | None = None,
    *,
    timeout: float = 60.0,
    progress: bool = True,
    startup_timeout: float = STARTUP_TIMEOUT,
    recording: str = "sim",
) -> SweepResult:
    """Run every non-interfering start of the grid through ROS and record one bag each.

    Bad input (InputError) is raised before anything is started or written. Ctrl-C
    (KeyboardInterrupt, also SIGTERM) stops the nodes, keeps the bags recorded so far and
    returns with status "interrupted"; a failed trial or a node that dies stops the nodes,
    writes the manifest and raises RosError. ROS_DOMAIN_ID: the environment's, else a free
    one; discovery stays on loopback.
    """
    if not (math.isfinite(timeout) and timeout > 0.0):
        raise InputError("--timeout", timeout, "must be a positive number of seconds")
    if recording not in RECORDINGS:
        raise InputError("--recording", recording, "must be 'sim' or 'node'")
    out = Path(bags)
    check_bags_dir(out)
    starts = sweep_starts(inputs, step)
    if starts.n == 0:
        raise InputError(
            "grid_step",
            starts.grid.step,
            f"every one of the {starts.grid.n} starts overlaps the hand",
        )
    env_domain = _domain_from_env()
    domain_id = env_domain if env_domain is not None else free_domain_id()

    out.mkdir(parents=True, exist_ok=True)
    logs = out / LOG_DIR
    logs.mkdir()
    first = inputs.replace(x_i=starts.x[0], y_i=starts.y[0])  # a start the sim accepts
    params = out / PARAMS_NAME
    params.write_text(params_yaml(first, mode="lockstep"), encoding="utf-8")
    own: list[str] = []  # sim_node writes the trial bags itself, named as the recorder's
    if recording == "sim":
        own = ["-p", f"record_output:={out.resolve()}", "-p", f"record_bag_name:={BAG_NAME}"]

    result = SweepResult(
        inputs=inputs, starts=starts, bags=out, domain_id=domain_id, recording=recording
    )
    env = _ros_env(domain_id)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"  # this process's participant
    children = _Children(env, logs)
    failure: RosError | None = None
    with _sigterm_as_interrupt():
        try:
            if recording == "node":
                children.start(
                    "recorder",
                    ["-p", f"output:={out.resolve()}", "-p", "split:=trial",
                     "-p", f"bag_name:={BAG_NAME}"],
                )  # fmt: skip
            for name in ("sim_node", "grasp_controller"):
                extra = own if name == "sim_node" else []
                children.start(name, ["--params-file", str(params.resolve()), *extra])
            writer = "gripper_sim" if recording == "sim" else "recorder"
            _drive(result, children, domain_id, timeout, progress, startup_timeout, writer)
            result.status = "complete"
        except KeyboardInterrupt:
            result.status = "interrupted"
        except RosError as exc:
            result.status, result.error, failure = "failed", str(exc), exc
        except BaseException as exc:
            result.status, result.error = "failed", f"{type(exc).__name__}: {exc}"
            raise
        finally:
            with _signals_held():  # the recorder must close its bags: no second Ctrl-C
                _finish(result, children)
    if failure is not None:
        raise RosError(
            f"{failure} (bags and manifest of the {len(result.trials)} trials run so "
            f"far kept in {out})"
        )
    return result


def _finish(result: SweepResult, children: _Children) -> None:
    """Stop the nodes (sim and controller first, then the recorder), list the bags, write
    the manifest."""
    status = children.stop(("sim_node", "grasp_controller"))
    status.update(children.stop(("recorder",)))
    result.exit_status = status
    if status.get("recorder", 0) != 0 and result.status == "complete":
        result.status = "failed"
        result.error = (
            f"recorder exited with status {status['recorder']}: {children.last_line('recorder')}"
        )
    _list_bags(result)
    write_manifest(result)


def _list_bags(result: SweepResult) -> None:
    """Sort the closed trial bags: the sim's initial trial (1, never grasped) is idle, a
    bag of a trial that did not finish is unfinished; note trials whose bag is missing."""
    used = {t.bag for t in result.trials}
    found = sorted(
        p.name for p in result.bags.glob(f"{BAG_NAME}_trial*") if (p / "metadata.yaml").is_file()
    )
    idle = trial_bag_name(INITIAL_TRIAL)
    result.idle_bags = [b for b in found if b == idle and b not in used]
    result.unfinished_bags = [b for b in found if b != idle and b not in used]
    result.missing_bags = [t.bag for t in result.trials if t.bag not in found]


def _drive(
    result: SweepResult,
    children: _Children,
    domain_id: int,
    timeout: float,
    progress: bool,
    startup_timeout: float,
    writer: str = "recorder",
) -> None:
    """The ROS side: a node in a private context, wait for the graph, run the grasps."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions
    from tqdm import tqdm

    from .client import GraspClient

    context = Context()
    rclpy.init(context=context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
    node = Node("ros_sweep", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    client = GraspClient(node, executor=executor)  # its endpoints match while we wait
    try:
        node.create_timer(0.5, children.check)  # a node that dies ends any wait at once
        t0 = time.monotonic()
        _wait_for_graph(node, executor, children, startup_timeout, writer)
        result.startup_time = time.monotonic() - t0
        with tqdm(
            total=result.starts.n,
            unit="trial",
            file=sys.stderr,
            disable=not progress,
            dynamic_ncols=True,
            desc="ros-sweep",
        ) as bar:
            previous = INITIAL_TRIAL
            for k, (a, b) in enumerate(zip(result.starts.x, result.starts.y, strict=True)):
                where = f"start {k + 1} of {result.starts.n} at ({a!r}, {b!r}) m"
                t1 = time.monotonic()
                try:
                    r = client.grasp_at(a, b, timeout=timeout)
                except RosError as exc:
                    raise RosError(f"{where}: {exc}") from None
                finally:
                    result.wall_time += time.monotonic() - t1
                _check_trial(where, r, previous + 1, client.latest_sim_trial)
                previous = r.trial_id
                result.trials.append(
                    SweepTrial(
                        x=a,
                        y=b,
                        trial_id=r.trial_id,
                        bag=trial_bag_name(r.trial_id),
                        outcome=r.outcome,
                        reason=r.reason,
                        termination=r.termination,
                        time=r.time,
                        steps=r.steps,
                        wall_time=time.monotonic() - t1,
                    )
                )
                c = result.counts
                bar.set_postfix_str(
                    f"env {c['enveloping']} non-env {c['non_enveloping']} fail {c['failed']}",
                    refresh=False,
                )
                bar.update(1)
        _wait_for_outcomes(node, executor, children, len(result.trials), timeout, writer)
    finally:
        client.close()
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def _check_trial(where: str, result: Any, expected: int, latest: int) -> None:
    """RosError unless the grasp of `where` ran in trial `expected` (the sim's next trial
    after the previous start's: no trial opened in between) and no later trial replaced it
    (`latest`, the newest trial the sim has reported): the outcome is then that of
    exactly this start, as `gripper-sim sgr` computes it."""
    if result.trial_id != expected or latest != result.trial_id:
        raise RosError(
            f"{where}: its outcome came from trial {result.trial_id}, expected trial "
            f"{expected} (the sim reports trial {latest}): a trial was replaced or opened by "
            "someone else, so the sweep's outcomes would not be this grid's"
        )


def _key_values(msg: Any) -> Iterator[tuple[str, str]]:
    """(key, value) of every status of a /diagnostics DiagnosticArray."""
    for status in msg.status:
        for kv in status.values:
            yield str(kv.key), str(kv.value)


def _wait_for_outcomes(
    node: Any, executor: Any, children: _Children, n: int, timeout: float, writer: str
) -> None:
    """Until the bags' writer says (`recorded:/grasp/outcome` in its /diagnostics, 1 Hz)
    that it has written the outcome of each of the `n` grasps: only then may the nodes
    stop, whatever the load (a grace period could stop them with the last outcome still
    on its way). RosError if it has not said so `timeout` s after the last grasp: a
    failure bound, never a reason to go on."""
    from diagnostic_msgs.msg import DiagnosticArray

    key = f"recorded:{GRASP_OUTCOME}"
    seen = [0]

    def heard(msg: Any) -> None:
        for name, value in _key_values(msg):
            if name == key and value.isdigit():
                seen[0] = max(seen[0], int(value))

    sub = node.create_subscription(DiagnosticArray, DIAGNOSTICS, heard, 10)
    try:
        deadline = time.monotonic() + timeout
        while seen[0] < n:
            children.check()
            if time.monotonic() > deadline:
                raise RosError(
                    f"{writer} has recorded {seen[0]} of the {n} outcomes {timeout:g} s "
                    "after the last grasp: its bags would lack outcomes"
                )
            executor.spin_once(timeout_sec=0.1)
    finally:
        node.destroy_subscription(sub)


def _wait_for_graph(
    node: Any, executor: Any, children: _Children, timeout: float, writer: str = "recorder"
) -> None:
    """Until every endpoint of GRAPH and the services exist and, with the recorder node,
    the sim waits for it (its /diagnostics name the recorder: lockstep flow control is on,
    protocol/recorder_gate.py); then GRAPH_SETTLE_S more (the nodes match each other's
    endpoints about when this node sees them; a lockstep state sent before the controller
    matched is sent again, REPUBLISH_S). RosError on timeout or when a node exits."""
    from diagnostic_msgs.msg import DiagnosticArray

    gated = [writer != "recorder"]

    def heard(msg: Any) -> None:
        for name, value in _key_values(msg):
            if name == "recorders" and "/recorder" in value.split(","):
                gated[0] = True

    sub = node.create_subscription(DiagnosticArray, DIAGNOSTICS, heard, 10)

    def missing() -> list[str]:
        have = {name for name, _ in node.get_service_names_and_types()}
        out = [s for s in SERVICES if s not in have]
        if not gated[0]:
            out.append("gripper_sim waiting for the recorder (/diagnostics 'recorders')")
        for topic, publisher, wanted in GRAPH:
            subscribers = [writer if s == "recorder" else s for s in wanted]
            if publisher in subscribers:  # the sim writes what it publishes itself
                subscribers.remove(publisher)
            pubs = {i.node_name for i in node.get_publishers_info_by_topic(topic)}
            subs = {i.node_name for i in node.get_subscriptions_info_by_topic(topic)}
            if publisher not in pubs:
                out.append(f"{publisher} publishing {topic}")
            out += [f"{s} subscribed to {topic}" for s in subscribers if s not in subs]
        return out

    deadline = time.monotonic() + timeout
    while left := missing():
        children.check()
        if time.monotonic() > deadline:
            raise RosError(f"timed out after {timeout:g} s waiting for {', '.join(left)}")
        executor.spin_once(timeout_sec=0.1)
    node.destroy_subscription(sub)
    settled = time.monotonic() + GRAPH_SETTLE_S
    while (left_s := settled - time.monotonic()) > 0:
        executor.spin_once(timeout_sec=min(0.1, left_s))
    children.check()
