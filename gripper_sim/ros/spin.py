"""Process life cycle shared by the nodes: init, spin until SIGINT/SIGTERM, clean exit.

The executor spins in a thread of its own (`spin_once` with a 1 s timeout, in a loop:
the events executor's `spin()` does not run callbacks in this rclpy), so that the main
thread can wait for signals. rclpy's own signal handlers are off: SIGINT and SIGTERM stop
that loop
(or, while the nodes are still being built, e.g. during the first numba compilation,
abort the build), the nodes are destroyed in order and the process exits with status 0.
An invalid parameter ends the process with one log line and status 2, no traceback; an
exception escaping a callback (single executor) ends it with status 1.

Parameters are declared plainly (`declare_typed`, `Node.declare_parameter`); rcl parses
the command line and the params files and merges them itself (docs/ROS.md, "Parameters").
What the nodes add on top is a check of names: `check_overrides` compares the overrides
rcl parsed for a node (rclpy's `Node._parameter_overrides`) with the parameters the
process's nodes declared (and, for sim_node and grasp_controller, the names of the params
file they share), so that a misspelt name in a params file or a `-p` rule ends the
start-up instead of being ignored, and it refuses a run-time set of an undeclared
parameter with its name.
"""

from __future__ import annotations

import difflib
import gc
import signal
import threading
import weakref
from collections.abc import Callable, Sequence
from types import FrameType
from typing import Any

import rclpy
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.context import Context
from rclpy.exceptions import InvalidParameterTypeException, ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.logging import get_logger
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from ..errors import GripperSimError, InputError
from ..protocol.parameters import FIELDS, exact_float

__all__ = [
    "EXIT_OK",
    "EXIT_ERROR",
    "EXIT_BAD_INPUT",
    "EXECUTORS",
    "declare_executor_parameter",
    "executor_kind",
    "make_executor",
    "run_nodes",
    "remember_arguments",
    "check_overrides",
    "undeclared_reason",
    "declare_typed",
    "parameter_error_line",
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
        self.aborted_build = False  # a signal came while the nodes were being built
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
            self.aborted_build = True
            raise KeyboardInterrupt


# ---------------------------------------------------------------------- parameter names
#: Names declared by the nodes of each context so far: the nodes of one process share
#: its command line, so a name is unknown only if none of them declares it.
_DECLARED: weakref.WeakKeyDictionary[Context, set[str]] = weakref.WeakKeyDictionary()


def remember_arguments(context: Context, args: Sequence[str] | None) -> None:
    """Kept for its callers: rcl keeps the arguments of `context` itself (each node's
    overrides are parsed by rcl when the node is created), so nothing is recorded but
    the context's (still empty) set of declared names."""
    _DECLARED.setdefault(context, set())


def _nearest(name: str, known: Sequence[str]) -> str:
    close = difflib.get_close_matches(name, list(known), n=1, cutoff=0.5)
    if not close:  # case and separators are common slips
        folded = {k.lower().replace("_", ""): k for k in known}
        hit = difflib.get_close_matches(name.lower().replace("_", ""), list(folded), n=1)
        close = [folded[h] for h in hit]
    return f"; did you mean {close[0]}?" if close else ""


def undeclared_reason(node: Node, name: str) -> str:
    """Why `name` is refused by `node`: it declares no such parameter, and the nearest
    name it does declare."""
    known = sorted(node._parameters)  # rclpy keeps the declared names here
    return f"{node.get_name()} declares no parameter {name!r}{_nearest(name, known)}"


def _refuse_undeclared(node: Node) -> None:
    """Make a set of an undeclared parameter (the SetParameters services call
    set_parameters_atomically) fail with its name instead of rclpy's reason, which names
    nothing in this rclpy (`Invalid access to undeclared parameter(s): []`)."""
    if getattr(node, "_gripper_sim_guarded", False):
        return
    original = node.set_parameters_atomically

    def guarded(parameter_list: list[Parameter]) -> SetParametersResult:
        for p in parameter_list:
            if not node.has_parameter(p.name):
                return SetParametersResult(successful=False, reason=undeclared_reason(node, p.name))
        return original(parameter_list)

    node.set_parameters_atomically = guarded  # type: ignore[method-assign]
    node._gripper_sim_guarded = True  # type: ignore[attr-defined]


def _shared_file_names() -> frozenset[str]:
    """The names of the params file sim_node and grasp_controller share (its `/**` entry,
    config/gripper_sim.params.yaml): every GraspInputs field, `executor` and sim_node's
    own parameters, which grasp_controller leaves alone."""
    from .sim_parameters import NODE_PARAMETERS  # here: it imports this module (parameters)

    return frozenset([*FIELDS, "executor", *(name for name, _, _ in NODE_PARAMETERS)])


def check_overrides(node: Node) -> None:
    """InputError if rcl found an override (a `-p` rule or a params file's entry for this
    node) of a parameter that no node of this process has declared, naming it and the
    nearest declared name. A node that declares the GraspInputs fields (sim_node,
    grasp_controller) also accepts the other names of their shared params file.
    Call it once `node` has declared its parameters; it also makes a run-time set of an
    undeclared parameter fail with that parameter's name."""
    declared = _DECLARED.setdefault(node.context, set())
    declared.update(node._parameters)
    _refuse_undeclared(node)
    known = set(declared)
    if all(node.has_parameter(name) for name in FIELDS):
        known |= _shared_file_names()
    overrides = node._parameter_overrides  # rcl's own parse and merge
    for name in overrides:
        if name not in known:
            raise InputError(
                name,
                overrides[name].value,
                f"unknown parameter (from -p or a params file): {node.get_name()} declares "
                f"no parameter of this name{_nearest(name, sorted(known))}",
            )


_KINDS = {
    Parameter.Type.BOOL: "true or false",
    Parameter.Type.INTEGER: "an integer",
    Parameter.Type.DOUBLE: "a number",
    Parameter.Type.STRING: "a string",
    Parameter.Type.BYTE_ARRAY: "a list of bytes",
    Parameter.Type.BOOL_ARRAY: "a list of true/false",
    Parameter.Type.INTEGER_ARRAY: "a list of integers",
    Parameter.Type.DOUBLE_ARRAY: "a list of numbers",
    Parameter.Type.STRING_ARRAY: "a list of strings",
}


def declare_typed(node: Node, name: str, default: Any, descriptor: ParameterDescriptor) -> Any:
    """Declare `name` with the type of `default` (static typing) and return its value.

    An override of another type is an InputError naming the parameter, the value and the
    type allowed; an integer for a double is taken as that double when it is exact
    (`-p real_time_factor:=2`)."""
    try:
        return node.declare_parameter(name, default, descriptor).value
    except InvalidParameterTypeException:
        given = node._parameter_overrides[name].value  # what rcl parsed
    exact = None
    if isinstance(default, float) and isinstance(given, int) and not isinstance(given, bool):
        exact = exact_float(given)
    if exact is None:
        kind = _KINDS.get(Parameter.Type.from_parameter_value(default), f"like {default!r}")
        raise InputError(name, given, f"must be {kind}")
    return node.declare_parameter(name, exact, descriptor, ignore_override=True).value


def parameter_error_line(exc: ParameterException) -> str:
    """One line for a parameter rclpy refused at declaration, in rclpy's words."""
    return f"invalid parameter: {' '.join(str(exc).split())}"


def declare_executor_parameter(node: Node) -> None:
    """The `executor` parameter: which rclpy executor spins the process's nodes."""
    declare_typed(
        node,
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


def _forget_interrupt() -> None:
    """Clear CPython's mark of an unhandled KeyboardInterrupt. A KeyboardInterrupt that
    leaves code run by exec() (scipy's lazy imports are, during a node's warm-up) is marked
    unhandled even when run_nodes catches it, and a `python -m` process then kills itself
    with SIGINT at exit (status -2) whatever run_nodes returned. Each run of code by exec()
    clears the mark first, so an empty one does."""
    exec("")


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
    except (_rclpy.RCLError, _rclpy.UnknownROSArgsError) as exc:  # bad --ros-args: rcl says why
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
            for node in nodes:  # every node has declared its parameters by now
                check_overrides(node)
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
            if stop.aborted_build:
                logger.info("start-up aborted by a signal")
        except InputError as exc:
            logger.fatal(f"invalid parameter {exc.field} = {exc.value!r}: {exc.allowed}")
            status = EXIT_BAD_INPUT
        except GripperSimError as exc:
            logger.fatal(str(exc))
            status = EXIT_ERROR
        except ParameterException as exc:  # a node parameter of the wrong type
            logger.fatal(parameter_error_line(exc))
            status = EXIT_BAD_INPUT
        except Exception:
            # The KeyboardInterrupt of a signal during the build can be swallowed where it
            # lands (a ctypes callback of numba's compiler prints "Exception ignored") and
            # resurface as another error of that code: the start-up was still aborted.
            if not stop.aborted_build:
                raise
            logger.info("start-up aborted by a signal")
        finally:
            stop.graceful = True
            if stop.aborted_build:
                _forget_interrupt()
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
