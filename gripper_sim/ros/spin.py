"""Process life cycle shared by the nodes: init, spin until SIGINT/SIGTERM, clean exit.

The executor spins in a thread of its own (`spin_once` with a 1 s timeout, in a loop:
the events executor's `spin()` does not run callbacks in this rclpy), so that the main
thread can wait for signals. rclpy's own signal handlers are off: SIGINT and SIGTERM stop
that loop
(or, while the nodes are still being built, e.g. during the first numba compilation,
abort the build), the nodes are destroyed in order and the process exits with status 0.
An invalid parameter ends the process with one log line and status 2, no traceback; an
exception escaping a callback (single executor) ends it with status 1.

Command-line overrides (`-p name:=value`): rcl types each value by its spelling (true,
integer, double, else string), and where a params file sets the same name with another
type it keeps one of the two by type rank (bool, integer, double, string, arrays), silently:
`-p step_count:=2.5` over a file's `step_count: 1` is dropped. `check_overrides` finds such
a dropped override after the declarations and `declare_typed` makes an override of the
wrong type either the declared type (an integer for a double, when exact) or an InputError;
both need the process's arguments, recorded by `remember_arguments` after `rclpy.init`.
"""

from __future__ import annotations

import copy
import gc
import math
import re
import signal
import sys
import threading
import weakref
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from types import FrameType
from typing import Any

import rclpy
import yaml
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.context import Context
from rclpy.exceptions import InvalidParameterTypeException, ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.logging import get_logger
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from ..errors import GripperSimError, InputError
from ..protocol.parameters import exact_float

__all__ = [
    "EXIT_OK",
    "EXIT_ERROR",
    "EXIT_BAD_INPUT",
    "EXECUTORS",
    "declare_executor_parameter",
    "executor_kind",
    "make_executor",
    "run_nodes",
    "Override",
    "command_line_overrides",
    "ros_flags",
    "parameter_rule",
    "rcl_value",
    "remember_arguments",
    "check_override",
    "check_overrides",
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


# ---------------------------------------------------------------------- -p overrides
@dataclass(frozen=True)
class Override:
    """One `-p [node:]name:=value` of the command line, its value typed as rcl types it
    (None: a value rcl would refuse, or one this module cannot type)."""

    node: str | None
    name: str
    text: str
    value: Any

    def applies_to(self, node_name: str) -> bool:
        return self.node is None or self.node == node_name


_VALUE_FLAGS = frozenset(
    {
        "-p", "--param", "-r", "--remap", "--params-file", "-e", "--enclave", "--log-level",
        "--log-config-file",
    }
)  # fmt: skip
_TRUE = frozenset(["Y", "y", "yes", "Yes", "YES", "true", "True", "TRUE", "on", "On", "ON"])
_FALSE = frozenset(["N", "n", "no", "No", "NO", "false", "False", "FALSE", "off", "Off", "OFF"])
_YAML_SPECIAL = {f"{sign}.{word}": math.inf for sign in ("", "+") for word in ("inf", "Inf", "INF")}
_YAML_SPECIAL |= {f"-.{word}": -math.inf for word in ("inf", "Inf", "INF")}
_YAML_SPECIAL |= {f".{word}": math.nan for word in ("nan", "NaN", "NAN")}
# C strtol(base 0) and strtod, consuming the whole text (what rcl_yaml_param_parser asks)
_C_INT = re.compile(r"\s*([+-]?)(?:0[xX]([0-9a-fA-F]+)|(0[0-7]*)|([1-9][0-9]*))")
_C_DECIMAL = re.compile(r"\s*[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_C_HEX = re.compile(
    r"\s*[+-]?0[xX](?:[0-9a-fA-F]+\.?[0-9a-fA-F]*|\.[0-9a-fA-F]+)(?:[pP][+-]?[0-9]+)?"
)
_C_SPECIAL = re.compile(r"\s*[+-]?(?:inf(?:inity)?|nan(?:\([0-9A-Za-z_]*\))?)", re.IGNORECASE)
_INT64 = (-(2**63), 2**63 - 1)
_INT_FOR_DOUBLE = (Parameter.Type.INTEGER, Parameter.Type.DOUBLE)
#: Weak: a Context that is gone takes its arguments with it.
_ARGUMENTS: weakref.WeakKeyDictionary[Context, list[Override]] = weakref.WeakKeyDictionary()


def _rcl_scalar(text: str, quoted: bool) -> Any:
    """A YAML scalar as rcl_yaml_param_parser's get_value() types it."""
    if quoted:
        return text
    if text in _TRUE:
        return True
    if text in _FALSE:
        return False
    if (mi := _C_INT.fullmatch(text)) is not None:
        sign, hexa, octal, decimal = mi.groups()
        if hexa is not None:
            v = int(hexa, 16)
        elif octal is not None:
            v = int(octal, 8)
        else:
            v = int(decimal)
        v = -v if sign == "-" else v
        if _INT64[0] <= v <= _INT64[1]:  # strtol sets ERANGE beyond: then strtod decides
            return v
    if text in _YAML_SPECIAL:
        return _YAML_SPECIAL[text]
    if _C_SPECIAL.fullmatch(text):
        return float(text.strip().split("(")[0])
    if _C_DECIMAL.fullmatch(text):
        number, mantissa = float(text), re.split("[eE]", text)[0]
    elif _C_HEX.fullmatch(text):
        number, mantissa = float.fromhex(text.strip()), re.split("[pP]", text)[0][2:]
    else:
        return text
    if math.isinf(number) or 0.0 < abs(number) < sys.float_info.min:
        return text  # strtod's ERANGE (overflow, underflow): rcl takes it as a string
    if number == 0.0 and mantissa.strip(" \t\n+-0.xX"):
        return text  # underflow to zero
    return number


def rcl_value(text: str) -> Any:
    """The value of `-p name:=<text>` as rcl types it: bool, int, float, str or a list of
    one of them; None if rcl would refuse it (empty, mixed list, mapping) or it is unclear."""
    try:
        node = yaml.compose(text)
    except yaml.YAMLError:
        return None
    if isinstance(node, yaml.ScalarNode):
        if node.value == "" and node.style not in ("'", '"'):
            return None
        return _rcl_scalar(node.value, node.style in ("'", '"'))
    if isinstance(node, yaml.SequenceNode):
        items = []
        for item in node.value:
            if not isinstance(item, yaml.ScalarNode):
                return None
            items.append(_rcl_scalar(item.value, item.style in ("'", '"')))
        if not items or len({type(v) for v in items}) != 1:
            return None
        return items
    return None


def ros_flags(args: Sequence[str]) -> list[tuple[str, str]]:
    """(flag, value) of every flag that takes a value (`-p`, `--params-file`, `-r`, ...)
    inside the `--ros-args` sections of `args`, in order."""
    out: list[tuple[str, str]] = []
    inside = False
    tokens = iter(args)
    for token in tokens:
        if token == "--ros-args":
            inside = True
        elif not inside:
            continue
        elif token == "--":
            inside = False
        elif token in _VALUE_FLAGS:
            value = next(tokens, None)
            if value is not None:
                out.append((token, value))
    return out


def parameter_rule(flag: str, rule: str) -> Override | None:
    """The Override of one (flag, value) of `ros_flags` if it is a `-p [node:]name:=value`."""
    target, sep, text = rule.partition(":=")
    if flag not in ("-p", "--param") or not sep:
        return None
    node, colon, name = target.rpartition(":")
    return Override(node if colon else None, name, text, rcl_value(text))


def command_line_overrides(args: Sequence[str]) -> list[Override]:
    """Every `-p`/`--param` rule inside the `--ros-args` sections of `args`, in order."""
    rules = (parameter_rule(flag, value) for flag, value in ros_flags(args))
    return [rule for rule in rules if rule is not None]


def remember_arguments(context: Context, args: Sequence[str] | None) -> None:
    """Keep the `-p` overrides of the arguments `context` was initialised with (None:
    sys.argv, as rclpy.init) for `check_overrides` and `declare_typed`."""
    _ARGUMENTS[context] = command_line_overrides(sys.argv if args is None else args)


def _overrides(node: Node) -> dict[str, Override]:
    """The command-line overrides that apply to `node`, by name (the last one wins)."""
    found: dict[str, Override] = {}
    for o in _ARGUMENTS.get(node.context, []):
        if o.applies_to(node.get_name()):
            found[o.name] = o
    return found


def _type_of(value: Any) -> Parameter.Type | None:
    if isinstance(value, list):
        if not value:
            return None
        element = _type_of(value[0])
        arrays = {
            Parameter.Type.BOOL: Parameter.Type.BOOL_ARRAY,
            Parameter.Type.INTEGER: Parameter.Type.INTEGER_ARRAY,
            Parameter.Type.DOUBLE: Parameter.Type.DOUBLE_ARRAY,
            Parameter.Type.STRING: Parameter.Type.STRING_ARRAY,
        }
        return arrays.get(element) if element is not None else None
    if isinstance(value, bool):
        return Parameter.Type.BOOL
    if isinstance(value, int):
        return Parameter.Type.INTEGER
    if isinstance(value, float):
        return Parameter.Type.DOUBLE
    if isinstance(value, str):
        return Parameter.Type.STRING
    return None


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


def check_override(node: Node, name: str, kept: Any, kind: Parameter.Type | None) -> None:
    """InputError if rcl dropped the command-line override of `name` for its type.

    rcl keeps, per name, the value whose type ranks first (bool, integer, double, string,
    arrays: the order of Parameter.Type), so a dropped override shows as a declared value
    `kept` of a lower rank than the override's. `kind` is the parameter's type (None: any).
    """
    override = _overrides(node).get(name)
    if override is None:
        return
    wanted, got = _type_of(override.value), _type_of(kept)
    if wanted is None or got is None or got.value >= wanted.value:
        return
    if kind is not None and (wanted == kind or (wanted, kind) == _INT_FOR_DOUBLE):
        spelling = repr(float(kept)) if (got, kind) == _INT_FOR_DOUBLE else _KINDS[kind]
        raise InputError(
            name,
            override.value,
            f"dropped by rcl, which keeps the params file's {kept!r} ({_KINDS[got]}) for a "
            f"-p value of another type; write {name} in the file as {spelling}",
        )
    raise InputError(
        name,
        override.value,
        f"must be {_KINDS[kind or got]}: rcl silently drops a -p value of another type than "
        f"the params file's, and kept {kept!r}",
    )


def check_overrides(node: Node) -> None:
    """`check_override` for every declared parameter of `node` that has a `-p` override
    (call it once the node has declared its parameters)."""
    for name in _overrides(node):
        if node.has_parameter(name):
            descriptor = node.describe_parameter(name)
            kind = None if descriptor.dynamic_typing else Parameter.Type(descriptor.type)
            check_override(node, name, node.get_parameter(name).value, kind)


def declare_typed(node: Node, name: str, default: Any, descriptor: ParameterDescriptor) -> Any:
    """Declare `name` with the type of `default` (static typing) and return its value.

    An override of another type (rclpy would raise InvalidParameterTypeException with a
    long message) becomes the declared type when that loses nothing (an integer for a
    double, when the double is exact); otherwise InputError names the parameter, the value
    and the type allowed."""
    kind = _type_of(default)
    try:
        value = node.declare_parameter(name, default, descriptor).value
    except InvalidParameterTypeException:
        pass
    else:
        check_override(node, name, value, kind)
        return value
    loose = copy.deepcopy(descriptor)  # read the override as given, then declare it typed
    loose.dynamic_typing, loose.read_only = True, False
    value = node.declare_parameter(name, default, loose).value
    node.undeclare_parameter(name)
    check_override(node, name, value, kind)
    coerced = None
    if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
        coerced = exact_float(value)
    if coerced is None:
        allowed = _KINDS[kind] if kind is not None else f"of the type of {default!r}"
        raise InputError(name, value, f"must be {allowed}")
    return node.declare_parameter(name, coerced, descriptor, ignore_override=True).value


_TYPE_ERROR = re.compile(
    r"Trying to set parameter '(?P<name>[^']*)' to '(?P<value>.*)' of type '\w+', "
    r"expecting type '(?:Type\.)?(?P<type>\w+)'"
)


def parameter_error_line(exc: ParameterException) -> str:
    """One line for a parameter rclpy refused at declaration. A type error (an override of
    a statically typed parameter declared without `declare_typed`) reads like an InputError:
    `invalid parameter name = value: must be ...`; anything else keeps rclpy's text."""
    text = " ".join(str(exc).split())
    match = _TYPE_ERROR.search(text)
    if match is None or match["type"] not in Parameter.Type.__members__:
        return f"invalid parameter: {text}"
    name, kind = match["name"], Parameter.Type[match["type"]]
    given = [o.value for o in _ARGUMENTS.get(rclpy.get_default_context(), []) if o.name == name]
    value = given[-1] if given and given[-1] is not None else match["value"]
    allowed = _KINDS.get(kind, kind.name)
    if kind == Parameter.Type.DOUBLE and _type_of(value) == Parameter.Type.INTEGER:
        allowed += f" written as a double ({float(value)!r}; this parameter takes no integer)"
    return f"invalid parameter {name} = {value!r}: must be {allowed}"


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
    remember_arguments(rclpy.get_default_context(), args)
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
