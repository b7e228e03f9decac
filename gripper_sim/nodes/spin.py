"""Process life cycle shared by the nodes: init, spin until SIGINT/SIGTERM, clean exit.

The executor spins in a thread of its own (`spin_once` with a 1 s timeout, in a loop:
the events executor's `spin()` does not run callbacks in this rclpy), so that the main
thread can wait for signals. rclpy's own signal handlers are off: SIGINT and SIGTERM stop
that loop
(or, while the nodes are still being built, e.g. during the first numba compilation,
abort the build), the nodes are destroyed in order and the process exits with status 0.
An invalid parameter ends the process with one log line and status 2, no traceback; an
exception escaping a callback (single executor) ends it with status 1.
"""

from __future__ import annotations

import gc
import signal
import threading
from collections.abc import Callable, Sequence
from types import FrameType
from typing import Any

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.logging import get_logger
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from ..errors import GripperSimError, InputError

__all__ = [
    "EXIT_OK",
    "EXIT_ERROR",
    "EXIT_BAD_INPUT",
    "EXECUTORS",
    "declare_executor_parameter",
    "executor_kind",
    "make_executor",
    "run_nodes",
]

EXIT_OK = 0
EXIT_ERROR = 1
EXIT_BAD_INPUT = 2
SPIN_TIMEOUT_S = 1.0  # longest wait of one spin_once (a stop waits at most this long)
EXECUTORS = ("events", "single")


class _Stop:
    """SIGINT/SIGTERM: stop the spin loop, or abort the start-up while nodes are built."""

    def __init__(self) -> None:
        self.requested = threading.Event()
        self.graceful = False  # False while the nodes are built: a signal aborts that
        self._old: dict[int, Any] = {}

    def __enter__(self) -> _Stop:
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._old[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, handler in self._old.items():
            signal.signal(sig, handler)

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        self.requested.set()
        if not self.graceful:
            raise KeyboardInterrupt


def declare_executor_parameter(node: Node) -> None:
    """The `executor` parameter: which rclpy executor spins the process's nodes."""
    node.declare_parameter(
        "executor",
        "events",
        ParameterDescriptor(
            description=(
                "rclpy executor of this process: 'events' (rclpy.experimental."
                "EventsExecutor, C++, about twice the lockstep rate) or 'single' "
                "(SingleThreadedExecutor); read at start-up"
            ),
            read_only=True,
        ),
    )


def executor_kind(nodes: Sequence[Node]) -> str:
    """The `executor` parameter of the first node that has one (InputError if invalid)."""
    for node in nodes:
        if node.has_parameter("executor"):
            kind = node.get_parameter("executor").value
            if kind not in EXECUTORS:
                raise InputError("executor", kind, "must be 'events' or 'single'")
            return str(kind)
    return "single"


def make_executor(kind: str) -> Executor:
    """A new executor of `kind` ('events' or 'single')."""
    if kind == "events":
        executor: Executor = EventsExecutor()
        return executor
    return SingleThreadedExecutor()


def _spin(
    ex: Executor, nodes: Sequence[Node], stop: threading.Event, failure: list[BaseException]
) -> None:
    """The executor thread: node hooks first (e.g. its scheduling priority), then spin."""
    for node in nodes:
        hook = getattr(node, "on_spin_thread", None)
        if hook is not None:
            hook()
    try:
        while not stop.is_set() and rclpy.ok():
            ex.spin_once(timeout_sec=SPIN_TIMEOUT_S)
    except ExternalShutdownException:
        pass
    except BaseException as exc:  # reported by the main thread, exit status 1
        failure.append(exc)
    finally:
        stop.set()


def run_nodes(
    factories: Sequence[Callable[[], Node | Sequence[Node]]],
    name: str,
    args: Sequence[str] | None = None,
) -> int:
    """Build the nodes, spin them in one executor until SIGINT/SIGTERM; the exit status.

    A factory may return several nodes (e.g. sim_node with `with_controller`)."""
    logger = get_logger(name)
    try:
        rclpy.init(
            args=list(args) if args is not None else None,
            signal_handler_options=SignalHandlerOptions.NO,
        )
    except Exception as exc:  # malformed --ros-args: rcl says why
        print(f"{name}: error: {' '.join(str(exc).split())}", flush=True)
        return EXIT_BAD_INPUT
    nodes: list[Node] = []
    ex: Executor | None = None
    status = EXIT_OK
    with _Stop() as stop:
        try:
            for make in factories:
                made = make()
                nodes.extend([made] if isinstance(made, Node) else made)
            ex = make_executor(executor_kind(nodes))
            for node in nodes:
                ex.add_node(node)
            gc.collect()
            gc.freeze()  # start-up objects never need collecting: shorter GC pauses
            stop.graceful = True
            failure: list[BaseException] = []
            spinner = threading.Thread(
                target=_spin, args=(ex, nodes, stop.requested, failure), name="executor"
            )
            spinner.daemon = True
            spinner.start()
            # no timeout: a thread that wakes up now and then would hold the GIL at times
            # the real-time thread needs it; a signal or the spinner's end sets the event
            stop.requested.wait()
            ex.wake()  # spin_once returns now, not at its timeout
            spinner.join(timeout=2 * SPIN_TIMEOUT_S + 1.0)
            if failure:
                logger.fatal(f"a callback raised {failure[0]!r}")
                status = EXIT_ERROR
        except KeyboardInterrupt:
            pass
        except InputError as exc:
            logger.fatal(f"invalid parameter {exc.field} = {exc.value!r}: {exc.allowed}")
            status = EXIT_BAD_INPUT
        except GripperSimError as exc:
            logger.fatal(str(exc))
            status = EXIT_ERROR
        except ParameterException as exc:  # a node parameter of the wrong type
            logger.fatal(f"invalid parameter: {' '.join(str(exc).split())}")
            status = EXIT_BAD_INPUT
        finally:
            stop.graceful = True
            for node in reversed(nodes):
                close = getattr(node, "close", None)
                if close is not None:
                    close()
            if ex is not None:
                ex.shutdown(timeout_sec=1.0)
            for node in reversed(nodes):
                node.destroy_node()
            rclpy.try_shutdown()
    return status
