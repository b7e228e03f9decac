"""Helpers of the ROS node tests: node processes in a private domain, and an rclpy probe.

`domain(offset)` gives each test module a ROS_DOMAIN_ID of its own (derived from the one
conftest.py set for this test run), `NodeProcs` starts sim_node / grasp_controller /
scripts in that domain and stops them with a signal, `Probe` is an rclpy node in the
test process (its own Context in the same domain) that records topics and calls services
with call_async. Nothing here depends on wall-clock speed: every wait has a generous
timeout and ends as soon as its condition holds.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import rclpy
from rcl_interfaces.srv import (
    DescribeParameters,
    GetParameters,
    GetParameterTypes,
    ListParameters,
    SetParameters,
    SetParametersAtomically,
)
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from signals import default_sigint
from std_srvs.srv import Trigger

REPO = Path(__file__).resolve().parents[2]
PARAMS = REPO / "config" / "gripper_sim.params.yaml"
TIMEOUT = 600.0  # s: discovery, start-up (a cold numba cache compiles for ~15 s; at load 25 a
# node took over 120 s to import rclpy), a grasp: a bound on failure, never a wait
RESEND_S = 5.0  # s without an answer before a parameter request is sent again
#: Services whose request may be repeated (the same parameters set twice, read twice).
IDEMPOTENT = (
    GetParameters,
    GetParameterTypes,
    ListParameters,
    DescribeParameters,
    SetParameters,
    SetParametersAtomically,
)


def domain(offset: int) -> int:
    """A ROS_DOMAIN_ID in 100..199 for one test module, offset from the run's own; with
    GRIPPER_SIM_TEST_DOMAINS=<low>-<high> set (a range of ids reserved for this run on a
    shared machine), one in that range instead."""
    reserved = os.environ.get("GRIPPER_SIM_TEST_DOMAINS", "")
    if reserved:
        low, high = (int(part) for part in reserved.split("-"))
        return low + offset % (high - low + 1)
    base = int(os.environ.get("ROS_DOMAIN_ID", "100"))
    return 100 + (base - 100 + offset) % 100


def node_env(domain_id: int) -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env["PYTHONUNBUFFERED"] = "1"
    env["RCUTILS_COLORIZED_OUTPUT"] = "0"
    return env


class NodeProcs:
    """Child processes of a test (module); whatever still runs at close() is killed."""

    def __init__(self, tmp: Path, domain_id: int) -> None:
        self.tmp = tmp
        self.domain_id = domain_id
        self.procs: list[subprocess.Popen[bytes]] = []
        self._logs: dict[int, Path] = {}

    def start(self, name: str, argv: Sequence[str]) -> subprocess.Popen[bytes]:
        log = self.tmp / f"{name}.log"
        with log.open("wb") as out:
            proc = subprocess.Popen(
                list(argv),
                cwd=REPO,
                env=node_env(self.domain_id),
                stdout=out,
                stderr=subprocess.STDOUT,
                preexec_fn=default_sigint,  # Ctrl-C reaches it however pytest was started
            )
        self.procs.append(proc)
        self._logs[proc.pid] = log
        return proc

    def node(
        self, module: str, *params: str, name: str | None = None, params_file: bool = True
    ) -> subprocess.Popen[bytes]:
        """`python -m gripper_sim.ros.<module> --ros-args --params-file ... -p ...`.

        (A `-p` override that rcl would drop for its type ends the node, exit status 2.)"""
        argv = [sys.executable, "-m", f"gripper_sim.ros.{module}", "--ros-args"]
        if params_file:
            argv += ["--params-file", str(PARAMS)]
        for p in params:
            argv += ["-p", p]
        return self.start(name or module, argv)

    def output(self, proc: subprocess.Popen[bytes]) -> str:
        return self._logs[proc.pid].read_text(errors="replace")

    def wait(self, proc: subprocess.Popen[bytes], timeout: float = TIMEOUT) -> int:
        try:
            return proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)
            raise AssertionError(
                f"{proc.args!r} did not exit within {timeout} s:\n{self.output(proc)}"
            ) from None

    def stop(self, proc: subprocess.Popen[bytes], sig: int = signal.SIGINT) -> int:
        if proc.poll() is None:
            proc.send_signal(sig)
        return self.wait(proc, timeout=30.0)

    def close(self) -> None:
        for proc in self.procs:
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        for proc in self.procs:
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=10)


class Probe:
    """An rclpy node in the test process, in its own Context (the test's domain)."""

    def __init__(self, domain_id: int, name: str = "test_probe") -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = Node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.messages: dict[str, list[Any]] = {}
        self.raw: dict[str, list[bytes]] = {}
        self._types: dict[str, Any] = {}
        self._clients: dict[tuple[Any, str], Any] = {}

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    # ------------------------------------------------------------------ waiting
    def spin_until(
        self, done: Callable[[], bool], timeout: float = TIMEOUT, what: str = ""
    ) -> None:
        deadline = time.monotonic() + timeout
        while not done():
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError(f"timed out after {timeout} s waiting for {what or done}")
            self.executor.spin_once(timeout_sec=min(0.05, left))

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            self.executor.spin_once(timeout_sec=min(0.05, left))

    # ------------------------------------------------------------------ topics
    def record(self, msg_type: Any, topic: str, qos: QoSProfile | int = 1000) -> list[Any]:
        """Keep every message of `topic` in self.messages[topic] (returned)."""
        store: list[Any] = self.messages.setdefault(topic, [])
        self.node.create_subscription(msg_type, topic, store.append, qos)
        return store

    def record_raw(self, msg_type: Any, topic: str, depth: int = 1000) -> list[bytes]:
        """Keep the CDR bytes of every message of `topic` (self.raw[topic]); each callback
        drains the queue, so the probe keeps up with lockstep rates. Decode with `decoded`."""
        store: list[bytes] = self.raw.setdefault(topic, [])
        holder: dict[str, Any] = {}

        def take(data: bytes) -> None:
            store.append(data)
            sub = holder["sub"]
            with sub.handle:
                while (taken := sub.handle.take_message(msg_type, True)) is not None:
                    store.append(taken[0])

        holder["sub"] = self.node.create_subscription(msg_type, topic, take, depth, raw=True)
        self._types[topic] = msg_type
        return store

    def decoded(self, topic: str) -> list[Any]:
        msg_type = self._types[topic]
        return [deserialize_message(data, msg_type) for data in self.raw.get(topic, [])]

    # ------------------------------------------------------------------ services
    def _client(self, srv_type: Any, name: str) -> Any:
        key = (srv_type, name)
        if key not in self._clients:
            self._clients[key] = self.node.create_client(srv_type, name)
        return self._clients[key]

    def call(self, srv_type: Any, name: str, request: Any, timeout: float = TIMEOUT) -> Any:
        """The answer of service `name`. A parameter service's request is sent again every
        RESEND_S s without an answer: right after discovery a server can drop its response
        (its response writer has not matched our reader yet), and these requests are safe
        to repeat. Other requests (Trigger) are sent once."""
        client = self._client(srv_type, name)
        self.spin_until(client.service_is_ready, timeout, f"service {name}")
        futures = [client.call_async(request)]
        deadline = time.monotonic() + timeout
        resend = srv_type in IDEMPOTENT
        while not any(f.done() for f in futures):
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError(
                    f"timed out after {timeout} s waiting for the answer of {name} "
                    f"({len(futures)} requests)"
                )
            step = min(RESEND_S, left) if resend else left
            try:
                self.spin_until(lambda: any(f.done() for f in futures), step)
            except AssertionError:
                if resend:
                    futures.append(client.call_async(request))
        return next(f for f in futures if f.done()).result()

    def trigger(self, name: str, timeout: float = TIMEOUT) -> tuple[bool, str]:
        response = self.call(Trigger, name, Trigger.Request(), timeout)
        return bool(response.success), str(response.message)

    def set_params(self, node: str, values: dict[str, Any]) -> list[tuple[bool, str]]:
        """SetParameters on `node`: one result (successful, reason) per parameter."""
        request = SetParameters.Request()
        request.parameters = [Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
        response = self.call(SetParameters, f"{node}/set_parameters", request)
        return [(bool(r.successful), str(r.reason)) for r in response.results]

    def set_params_atomically(self, node: str, values: dict[str, Any]) -> tuple[bool, str]:
        request = SetParametersAtomically.Request()
        request.parameters = [Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
        response = self.call(SetParametersAtomically, f"{node}/set_parameters_atomically", request)
        return bool(response.result.successful), str(response.result.reason)
