"""The node base every node uses: parameters from dataclasses with validation on set,
throttled warnings, /diagnostics, guarded callbacks and publishing, and a main loop that stops
cleanly on SIGINT/SIGTERM.

A node's life under ``run_node``: built by its factory (an InputError or a bad parameter: exit 2,
one line on stderr); ``spin`` until a signal or until the node sets ``finished`` (the default
spins the executor; a node whose loop is its own, like a bag player, overrides it and polls
``stop``); ``close`` for the work at shutdown (flush and close a bag); destroyed; exit with
``exit_code``. An InputError escaping ``spin`` (a bag damaged past its summary) ends the node
with exit 2 and the message in the log."""

from __future__ import annotations

import signal
import sys
import time
import traceback
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from types import FrameType
from typing import Any, TypeVar

import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import SetParametersResult
from rclpy._rclpy_pybind11 import RCLError
from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.duration import Duration
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.qos import QoSProfile
from rclpy.signals import SignalHandlerOptions
from rclpy.timer import Timer
from rclpy.utilities import try_shutdown

from tracked_ems.errors import InputError
from tracked_ems.ros import topics
from tracked_ems.ros.convert import diagnostic_status
from tracked_ems.ros.parameters import DataclassParameters, ParamSpec
from tracked_ems.streams import StampGate, StampPolicy

T = TypeVar("T")

WARN_THROTTLE_S = 5.0
STEADY = ClockType.STEADY_TIME
SPIN_TIMEOUT_S = 0.1  # the main loop sees a signal or ``finished`` within this


class GraphNode(Node):
    """A node of the graph: parameters from dataclasses, throttled warnings, diagnostics, guarded output."""

    starting_name = ""  # the node being built (a start-up error names it)
    headless = False  # fed in this process from a bag (replay.headless): no other node's publishers to see

    def __init__(self, name: str, diagnostics_period_s: float = 1.0) -> None:
        GraphNode.starting_name = name
        super().__init__(name)
        self.log = self.get_logger()  # type: ignore[no-untyped-call]
        self.stopping = False
        self.finished = False  # set by a node that ends on its own (the plant simulator)
        self.exit_code = 0  # what run_node returns (a node sets it, e.g. 130 after a signal)
        self.groups: list[DataclassParameters[Any]] = []
        self.counters: dict[str, int] = {}
        self._last_warned: dict[str, float] = {}
        self.status_level = DiagnosticStatus.OK
        self.status_message = "starting"
        self.faults: dict[str, str] = {}  # key -> message: while any is set, the status is ERROR
        self._diag_pub = self.publisher(topics.TOPIC_DIAGNOSTICS)
        self._diag_timer = self.wall_timer(diagnostics_period_s, self._publish_diagnostics)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._parameters_set)
        self.stamp_policy = self.parameters(StampPolicy, StampPolicy(), None, "stamps.")
        self._gates: dict[str, StampGate] = {}

    # ---------------------------------------------------------------- parameters
    def parameters(self, cls: type[T], defaults: T, specs: Mapping[str, ParamSpec] | None = None,
                   prefix: str = "") -> T:
        """Declare ``cls``'s fields as parameters (defaults from config) and return the validated value."""
        group = DataclassParameters(self, cls, defaults, specs, prefix)
        self.groups.append(group)
        return group.value

    def _validate_parameters(self, params: Sequence[Parameter]) -> SetParametersResult:
        for group in self.groups:
            changed = {param.name: param.value for param in params if group.owns(param.name)}
            if changed:
                try:
                    group.build(changed)
                except InputError as exc:
                    self.warn("parameters", f"rejected parameter change {changed}: {exc}")
                    return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _parameters_set(self, params: Sequence[Parameter]) -> None:
        names = {param.name for param in params}
        for group in self.groups:
            if any(group.owns(name) for name in names):
                group.value = group.build({})
                if group.cls is StampPolicy:  # the base's own group
                    self.stamp_policy = group.value
                else:
                    self.apply_parameters(group)

    def apply_parameters(self, group: DataclassParameters[Any]) -> None:
        """Rebuild what depends on ``group.value`` (a node overrides this)."""

    # ---------------------------------------------------------------- input stamps
    def clock_s(self) -> float | None:
        """This node's clock (sim or wall time) in s; None before a sim clock has started."""
        now = self.get_clock().now().nanoseconds * 1e-9
        return now if now > 0.0 else None

    def check_stamp(self, stream: str, stamp_s: float) -> None:
        """Refuse (InputError) a stamp ahead of this node's clock or behind the stream's last one; a
        refused stamp never becomes the stream's reference (tracked_ems.streams)."""
        gate = self._gates.get(stream)
        if gate is None:
            gate = self._gates[stream] = StampGate(stream, self.stamp_policy)
        gate.policy = self.stamp_policy
        gate.check(stamp_s, self.clock_s())

    # ---------------------------------------------------------------- output
    def publish(self, publisher: Publisher, msg: Any) -> None:
        """Publish unless the node is shutting down (a publish then must not raise)."""
        if self.stopping or not self.context.ok():
            return
        try:
            publisher.publish(msg)
        except Exception as exc:  # noqa: BLE001 - the context may go away between the check and the call
            if not self.stopping:
                self.warn("publish", f"publish on {publisher.topic_name} failed: {exc}")

    def wait_acked(self, publisher: Publisher, timeout_s: float) -> bool:
        """Block until every reader of ``publisher`` acknowledged what it sent (reliable QoS), so that it
        holds a latched path before the odometry that needs it goes out on another topic; warn (and
        return False) after ``timeout_s``."""
        if publisher.get_subscription_count() and not publisher.wait_for_all_acked(Duration(seconds=timeout_s)):
            self.warn("ack", f"{publisher.topic_name} not acknowledged within {timeout_s} s")
            return False
        return True

    def warn(self, key: str, message: str, error: bool = False) -> None:
        """A warning (``error``: an error) at most every WARN_THROTTLE_S per ``key``; every call is
        counted for /diagnostics."""
        self.counters[f"warnings.{key}"] = self.counters.get(f"warnings.{key}", 0) + 1
        now = time.monotonic()
        if now - self._last_warned.get(key, -1e18) >= WARN_THROTTLE_S:
            self._last_warned[key] = now
            suppressed = self.counters[f"warnings.{key}"] - 1
            log = self.log.error if error else self.log.warning
            log(message + (f" ({suppressed} earlier)" if suppressed else ""))

    def bad_input(self, topic: str, exc: Exception) -> None:
        self.warn(f"input {topic}", f"ignoring bad message on {topic}: {exc}")

    def count(self, key: str, increment: int = 1) -> None:
        self.counters[key] = self.counters.get(key, 0) + increment

    def guarded(self, callback: Callable[..., None], topic: str) -> Callable[..., None]:
        """``callback`` that never raises: bad input (InputError) is warned about; anything else is a bug,
        logged with its traceback; both are counted."""

        def wrapper(*args: Any) -> None:
            if self.stopping:
                return
            try:
                callback(*args)
            except InputError as exc:
                self.bad_input(topic, exc)
            except Exception as exc:  # noqa: BLE001 - a node must not die on one message
                self.warn(f"error {topic}", f"{topic}: bug: {type(exc).__name__}: {exc}\n{traceback.format_exc()}")
                self.count("errors")

        return wrapper

    def publisher(self, topic: str) -> Publisher:
        """A publisher of one of the graph's topics, with its message type and QoS from ros/topics.py."""
        msgtype, qos = topics.GRAPH[topic]
        return self.create_publisher(topics.message_class(msgtype), topic, qos)

    def subscribe(self, cls: Any, topic: str, handler: Callable[..., None], qos: QoSProfile,
                  on_liveliness: Callable[[Any], None] | None = None,
                  on_deadline: Callable[[Any], None] | None = None, with_info: bool = False) -> Any:
        """A subscription whose callback never raises (see ``guarded``); ``on_liveliness`` gets the
        liveliness-changed events (a QoS with a lease: the publishers' alive count), ``on_deadline``
        the requested-deadline-missed events (a QoS with a deadline), guarded too. ``with_info``: the
        handler takes (message, message info) (rclpy passes the info to a two-argument callback)."""
        events = None
        if on_liveliness is not None or on_deadline is not None:
            events = SubscriptionEventCallbacks(
                liveliness=None if on_liveliness is None else self.guarded(on_liveliness, topic),
                deadline=None if on_deadline is None else self.guarded(on_deadline, topic))
        callback = guarded = self.guarded(handler, topic)
        if with_info:
            def callback(msg: Any, info: Any) -> None:
                guarded(msg, info)
        return self.create_subscription(cls, topic, callback, qos, event_callbacks=events)

    # ---------------------------------------------------------------- timers and diagnostics
    def wall_timer(self, period_s: float, callback: Callable[[], None]) -> Timer:
        """A timer on the steady clock (watchdogs and diagnostics run in wall time, also under sim time)."""
        return self.create_timer(period_s, self.guarded(callback, "timer"), clock=Clock(clock_type=STEADY))

    def diagnostic_values(self) -> dict[str, object]:
        """Extra key/values for /diagnostics (a node overrides this)."""
        return {}

    def _publish_diagnostics(self) -> None:
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        values = {**self.diagnostic_values(), **self.counters}
        level, message = self.status_level, self.status_message
        now = self.clock_s()
        refusing = [gate.status(now) for gate in self._gates.values() if gate.refusing(now)]
        if refusing:  # a stream whose every message is refused: the node is blind to it
            self.warn("refusing", f"input refused for a while: {'; '.join(refusing)}")
        if refusing or self.faults:
            level, message = DiagnosticStatus.ERROR, "; ".join([*self.faults.values(), *refusing])
        msg.status = [diagnostic_status(f"tracked_ems/{self.get_name()}", "tracked_ems", level, message, values)]
        self.publish(self._diag_pub, msg)

    def set_status(self, level: bytes, message: str) -> None:
        self.status_level, self.status_message = level, message

    def set_fault(self, key: str, message: str | None) -> None:
        """Raise (``message``) or clear (None) a fault: while one is raised, /diagnostics says ERROR and
        the faults' messages, whatever ``set_status`` says."""
        if message is None:
            self.faults.pop(key, None)
        else:
            self.faults[key] = message

    # ---------------------------------------------------------------- life under run_node
    def spin(self, executor: Executor, stop: Sequence[int]) -> None:
        """The main loop: callbacks until a signal arrives in ``stop`` or the node is ``finished``. A node
        whose work is a loop of its own overrides this, returns when done and polls ``stop`` often; one
        with work after a signal (drain the queue) calls this first, then does it."""
        while not stop and not self.finished:
            executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)

    def drain(self, executor: SingleThreadedExecutor) -> None:
        """After a stop signal, before ``stopping``: take what is still queued (a node overrides
        this; the bag recorder writes what the middleware already delivered)."""

    def close(self) -> None:
        """Release resources before the node is destroyed, also after an error (a node overrides this)."""


def undeclared_overrides(node: Node) -> list[str]:
    """Parameter overrides given to ``node`` that it does not declare: ROS drops them silently,
    so a typo would change nothing unseen. (rclpy keeps the overrides in a private field.)"""
    return sorted(name for name in getattr(node, "_parameter_overrides", {}) if not node.has_parameter(name))


def init_ros(args: list[str] | None = None) -> list[int]:
    """rclpy.init without rclpy's signal handlers; SIGINT/SIGTERM are appended to the returned list,
    which the node's loop polls so it can finish its work (flush a bag, publish a last state)."""
    rclpy.init(args=sys.argv if args is None else args, signal_handler_options=SignalHandlerOptions.NO)
    stop: list[int] = []

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        stop.append(signum)

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    return stop


# ---------------------------------------------------------------- start-up: where a parameter came from
def ros_arguments(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """The ``--params-file`` paths and ``-p``/``--param`` rules among the ROS arguments of ``argv``."""
    files: list[str] = []
    rules: list[str] = []
    in_ros = False
    for flag, value in zip(argv, [*argv[1:], ""]):
        if flag == "--ros-args":
            in_ros = True
        elif flag == "--":
            in_ros = False
        elif in_ros and flag == "--params-file":
            files.append(value)
        elif in_ros and flag in ("-p", "--param"):
            rules.append(value)
    return files, rules


def _flatten(mapping: Mapping[Any, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in mapping.items():
        if isinstance(value, Mapping):
            out.update(_flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def params_file_entries(path: str, node_name: str) -> dict[str, Any]:
    """The parameters a ROS parameter file sets for ``node_name`` by name (its ``node_name:`` or
    ``/node_name:`` section; wildcard sections address every node and are left out). InputError
    naming the file when it is missing, not a file, unreadable, not YAML or not a parameter file
    (rcl would stop with a traceback)."""
    file = Path(path)
    if not file.exists():
        raise InputError(f"{path}: parameter file not found")
    if not file.is_file():
        raise InputError(f"{path}: parameter file is not a file")
    try:
        data = yaml.safe_load(file.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read the parameter file ({exc})") from None
    except yaml.YAMLError as exc:
        where = getattr(exc, "problem_mark", None)
        line = f" at line {where.line + 1}" if where is not None else ""
        raise InputError(f"{path}: not YAML{line} ({getattr(exc, 'problem', None) or exc})") from None
    if not isinstance(data, Mapping) or not data:
        raise InputError(f"{path}: a parameter file maps node names to 'ros__parameters:', got {type(data).__name__}")
    entries: dict[str, Any] = {}

    def walk(section: str, body: Any) -> None:  # a node's section, or a namespace's sections
        if isinstance(body, Mapping) and "ros__parameters" in body:
            if not isinstance(body["ros__parameters"], Mapping):
                raise InputError(f"{path}: {section}: 'ros__parameters:' must be a mapping")
            if section.strip("/") == node_name:
                entries.update(_flatten(body["ros__parameters"]))
        elif isinstance(body, Mapping) and body and all(isinstance(v, Mapping) for v in body.values()):
            for child, child_body in body.items():
                walk(f"{section}/{child}", child_body)
        else:
            raise InputError(f"{path}: section {section!r} has no 'ros__parameters:' mapping")

    for section, body in data.items():
        walk(str(section), body)
    return entries


def rule_names(rules: Sequence[str], node_name: str) -> set[str]:
    """Names the ``-p`` rules set for ``node_name`` by name (``node:name:=value``)."""
    names = set()
    for rule in rules:
        target, _, name = rule.split(":=", 1)[0].rpartition(":")
        if target.lstrip("/") == node_name:
            names.add(name)
    return names


def parameter_source(name: str, node_name: str, files: Sequence[str], rules: Sequence[str]) -> str:
    """Where ``name`` was set for ``node_name``: ``"the command line"`` or the parameter file."""
    if name in rule_names(rules, node_name):
        return "the command line"
    for path in reversed(files):
        try:
            if name in params_file_entries(path, node_name):
                return path
        except InputError:
            continue
    return "the command line"


def startup_error(node_name: str, exc: Exception, argv: Sequence[str]) -> str:
    """The one line for a node that cannot start: a parameter refused by ROS names where it was set."""
    if isinstance(exc, ParameterException):
        name = str(exc).rsplit(": ", 1)[-1]
        files, rules = ros_arguments(argv)
        return f"{parameter_source(name, node_name, files, rules)}: {node_name}: {exc}"
    return str(exc)


def run_node(factory: Callable[[], GraphNode], args: list[str] | None = None) -> int:
    """Create the node, ``spin`` it until SIGINT/SIGTERM or it finishes, ``close`` it, shut down cleanly;
    return its ``exit_code`` (see the module docstring). A start-up error (a parameter file missing or
    not YAML, a parameter of the wrong type or out of range, a key of the node's own section of a
    parameter file that it does not declare, a bad scenario): one line on stderr, exit 2."""
    argv = list(sys.argv if args is None else args)
    files, rules = ros_arguments(argv)
    try:
        for rule in rules:
            if ":=" not in rule or rule.startswith(":="):
                raise InputError(f"the command line: -p {rule!r}: expected NAME:=VALUE or NODE:NAME:=VALUE")
        for path in files:
            params_file_entries(path, "")
        stop = init_ros(argv)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except RCLError as exc:  # arguments rcl refuses (a -p value it cannot parse, an unknown flag)
        print(f"error: ROS arguments: {str(exc).splitlines()[0]}", file=sys.stderr)
        try_shutdown()
        return 2
    try:
        node = factory()
    except (InputError, ParameterException) as exc:
        name = next((a for a in argv if a.startswith("__node:=")), "")[len("__node:="):]
        print(f"error: {startup_error(name or GraphNode.starting_name, exc, argv)}", file=sys.stderr)
        try_shutdown()
        return 2
    ignored = undeclared_overrides(node)
    in_files = {name: path for path in files for name in params_file_entries(path, node.get_name()) if name in ignored}
    if in_files:
        name, path = next(iter(sorted(in_files.items())))
        print(f"error: {path}: {node.get_name()} has no parameter {name}", file=sys.stderr)
        node.destroy_node()  # type: ignore[no-untyped-call]
        try_shutdown()
        return 2
    if ignored:
        node.log.warning(f"ignored: no parameter {', '.join(ignored)} on this node")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        node.spin(executor, stop)
        if stop:
            node.drain(executor)
    except InputError as exc:
        node.log.error(str(exc))
        node.exit_code = 2
    finally:
        node.stopping = True
        if stop:
            node.log.info(f"signal {stop[0]}: shutting down")
        node.close()
        executor.shutdown()
        node.destroy_node()  # type: ignore[no-untyped-call]
        try_shutdown()
    return node.exit_code
