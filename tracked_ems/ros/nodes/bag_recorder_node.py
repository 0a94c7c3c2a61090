"""bag_recorder: record graph topics raw (serialized, never deserialized) into an MCAP
rosbag2 bag; finalise the bag on SIGINT/SIGTERM so the file is always readable.

Parameters: ``output`` (bag folder to create; default ``bag_<date>_<time>``),
``topics`` (names to record; empty = the graph topics of DESIGN.md plus any other topic
discovered later, minus ``exclude_topics``), ``queue_depth``, ``discovery_period_s``,
``flush_period_s``; ``use_sim_time`` stamps messages with /clock time, otherwise with the
middleware's receive time.

QoS: subscriptions start reliable; volatile, except the graph's latched topics (the
local path), which start transient-local so a path sent before the recorder matched is
still recorded. Discovery adapts them to the publishers: all transient-local and nothing
received yet -> transient-local (get the latched message); any volatile publisher ->
volatile (a transient-local reader would not match it); any best-effort publisher ->
best-effort. The publishers' offered QoS is stored per topic in the bag (the player
offers the same).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, cast

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.exceptions import ParameterUninitializedException
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from rclpy.utilities import try_shutdown
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

from tracked_ems.bags.recorder import BagWriter, WrittenBag
from tracked_ems.bags.typestore import typestore
from tracked_ems.errors import InputError
from tracked_ems.ros.node import init_ros
from tracked_ems.ros.topics import GRAPH_TOPICS, INFRASTRUCTURE_TOPICS, LATCHED_TOPICS, message_class

INFINITE_NS = 2**63 - 1
INFINITE_BAG_TIME = QosTime(2147483647, 4294967295)  # how rosbag2 writes an infinite duration


def bag_qos(profile: QoSProfile) -> Qos:
    """rclpy QoS -> rosbags Qos (both use the rmw enum values)."""

    def qtime(duration: Any) -> QosTime:
        ns = int(duration.nanoseconds)
        if ns >= INFINITE_NS:
            return INFINITE_BAG_TIME
        return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)

    return Qos(
        QosHistory(int(profile.history)),
        int(profile.depth),
        QosReliability(int(profile.reliability)),
        QosDurability(int(profile.durability)),
        qtime(profile.deadline),
        qtime(profile.lifespan),
        QosLiveliness(int(profile.liveliness)),
        qtime(profile.liveliness_lease_duration),
        bool(profile.avoid_ros_namespace_conventions),
    )


class BagRecorderNode(Node):
    def __init__(self) -> None:
        super().__init__("bag_recorder")
        self.log = self.get_logger()  # type: ignore[no-untyped-call]
        self.declare_parameter("output", "", ParameterDescriptor(description="bag folder to create"))
        self.declare_parameter(
            "topics",
            Parameter.Type.STRING_ARRAY,
            ParameterDescriptor(description="topics to record; empty: graph topics + discovered ones"),
        )
        self.declare_parameter(
            "exclude_topics",
            list(INFRASTRUCTURE_TOPICS),
            ParameterDescriptor(description="topics never recorded"),
        )
        self.declare_parameter("queue_depth", 1000, _int_range("subscription queue depth", 1, 100_000))
        self.declare_parameter(
            "discovery_period_s", 0.5, _float_range("graph discovery period [s]", 0.05, 10.0)
        )
        self.declare_parameter(
            "flush_period_s", 1.0, _float_range("write chunks every [s], 0 = off", 0.0, 60.0)
        )

        output = self.get_parameter("output").value or time.strftime("bag_%Y%m%d_%H%M%S")
        try:
            listed = list(self.get_parameter("topics").value or [])
        except ParameterUninitializedException:  # a typed parameter without a default: not given
            listed = []
        self.auto = not listed
        self.exclude = set(self.get_parameter("exclude_topics").value or [])
        self.depth = int(self.get_parameter("queue_depth").value)
        self.sim_time = bool(self.get_parameter("use_sim_time").value)
        source = "ros time (/clock, use_sim_time)" if self.sim_time else "receive time (system clock)"
        self.bag = BagWriter(
            Path(output), custom_data={"recorded_by": "tracked_ems bag_recorder", "time": source}
        )

        self.subs: dict[str, Subscription] = {}
        self.types: dict[str, str] = {}
        self.received: dict[str, int] = {}
        self.skipped: set[str] = set()  # topics whose type cannot be recorded
        for topic in listed or [t for t in GRAPH_TOPICS if t not in self.exclude]:
            if topic in GRAPH_TOPICS:
                self._subscribe(topic, GRAPH_TOPICS[topic], self._default_qos(topic))
        self.wanted = set(listed) if listed else None
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(float(self.get_parameter("discovery_period_s").value), self._discover, clock=wall)
        flush_s = float(self.get_parameter("flush_period_s").value)
        if flush_s > 0:
            self.create_timer(flush_s, self.bag.flush, clock=wall)
        self._discover()
        self.log.info(f"recording to {self.bag.path}: {', '.join(sorted(self.subs))}")

    def _default_qos(self, topic: str) -> QoSProfile:
        latched = topic in LATCHED_TOPICS
        return _qos(self.depth, ReliabilityPolicy.RELIABLE,
                    DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)  # fmt: skip

    def _subscribe(self, topic: str, msgtype: str, qos: QoSProfile) -> None:
        if msgtype not in typestore().fielddefs:
            self.log.warning(f"{topic}: type {msgtype} has no known definition; not recorded")
            self.skipped.add(topic)
            return
        try:
            cls = message_class(msgtype)
        except (ImportError, AttributeError, ValueError):
            self.log.warning(f"{topic}: type {msgtype} is not installed; not recorded")
            self.skipped.add(topic)
            return
        if topic in self.subs:
            self.destroy_subscription(self.subs.pop(topic))
        self.types[topic] = msgtype
        self.received.setdefault(topic, 0)

        def on_message(data: bytes, info: dict[str, int]) -> None:
            self._on_message(topic, data, info)

        callback = cast(Callable[[Any], None], on_message)  # rclpy passes MessageInfo to 2-argument callbacks
        self.subs[topic] = self.create_subscription(cls, topic, callback, qos, raw=True)

    def _discover(self) -> None:
        """Subscribe newly seen topics; adapt QoS to the publishers (module docstring)."""
        for topic, types in self.get_topic_names_and_types():
            if topic in self.skipped or len(types) != 1:
                continue
            wanted = topic in self.wanted if self.wanted is not None else topic not in self.exclude
            if not wanted:
                continue
            if topic not in self.subs:
                self._subscribe(topic, types[0], self._default_qos(topic))
                self.log.info(f"discovered {topic} ({types[0]})")
            if topic not in self.subs:
                continue
            offered = [p.qos_profile for p in self.get_publishers_info_by_topic(topic)]
            current = self.subs[topic].qos_profile
            if not offered:
                continue
            qos = _qos(self.depth, current.reliability, current.durability)
            if any(p.reliability == ReliabilityPolicy.BEST_EFFORT for p in offered):
                qos.reliability = ReliabilityPolicy.BEST_EFFORT
            if self.received[topic] == 0 and all(
                p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered
            ):
                qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
            if any(p.durability == DurabilityPolicy.VOLATILE for p in offered):
                qos.durability = DurabilityPolicy.VOLATILE  # a transient-local reader would not match it
            if (qos.reliability, qos.durability) != (current.reliability, current.durability):
                self.log.info(f"{topic}: resubscribing {qos.reliability.name} {qos.durability.name}")
                self._subscribe(topic, self.types[topic], qos)

    def _on_message(self, topic: str, data: bytes, info: dict[str, int]) -> None:
        if self.sim_time:
            time_ns = self.get_clock().now().nanoseconds
        else:
            time_ns = info.get("received_timestamp") or time.time_ns()
        if topic not in self.bag.topics:
            offered = [bag_qos(p.qos_profile) for p in self.get_publishers_info_by_topic(topic)]
            self.bag.add_topic(topic, self.types[topic], offered_qos=offered)
        self.bag.write(topic, time_ns, data)
        self.received[topic] += 1

    def close(self) -> WrittenBag:
        return self.bag.close()


def _qos(depth: int, reliability: ReliabilityPolicy, durability: DurabilityPolicy) -> QoSProfile:
    return QoSProfile(depth=depth, reliability=reliability, durability=durability)  # type: ignore[no-untyped-call]


def _int_range(description: str, lo: int, hi: int) -> ParameterDescriptor:
    return ParameterDescriptor(
        description=description, integer_range=[IntegerRange(from_value=lo, to_value=hi)]
    )


def _float_range(description: str, lo: float, hi: float) -> ParameterDescriptor:
    return ParameterDescriptor(
        description=description, floating_point_range=[FloatingPointRange(from_value=lo, to_value=hi)]
    )


DRAIN_TIMEOUT_S = 2.0


def drain(executor: SingleThreadedExecutor, node: BagRecorderNode, timeout_s: float) -> None:
    """Take what the middleware already delivered, until a quiet 50 ms or ``timeout_s``."""
    now = time.monotonic()
    deadline, quiet_since, count = now + timeout_s, now, sum(node.received.values())
    while now < deadline and now - quiet_since < 0.05:
        executor.spin_once(timeout_sec=0.01)
        now = time.monotonic()
        if sum(node.received.values()) != count:
            count, quiet_since = sum(node.received.values()), now


def main(args: list[str] | None = None) -> int:
    stop = init_ros(args)
    try:
        node = BagRecorderNode()
    except InputError as exc:
        print(f"bag_recorder: error: {exc}", file=sys.stderr)
        try_shutdown()
        return 2
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while not stop:
            executor.spin_once(timeout_sec=0.1)
        node.log.info(f"signal {stop[0]}: writing what is queued, then closing the bag")
        drain(executor, node, DRAIN_TIMEOUT_S)
    finally:
        bag = node.close()
        counts = ", ".join(f"{t} {n}" for t, n in sorted(bag.message_counts.items()))
        node.log.info(f"bag closed: {bag.path}, {bag.message_count} messages ({counts})")
        executor.shutdown()
        node.destroy_node()  # type: ignore[no-untyped-call]
        try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
