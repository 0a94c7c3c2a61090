"""bag_recorder: record graph topics raw (serialized, never deserialized) into an MCAP
rosbag2 bag; on SIGINT/SIGTERM write what is still queued and finalise the bag, so the file
is always readable.

Parameters: :class:`tracked_ems.ros.parameters.BagRecorderParams` (``output``, ``topics``:
empty = the graph topics of DESIGN.md plus any other topic discovered later, minus
``exclude_topics``; ``queue_depth``, ``discovery_period_s``, ``flush_period_s``);
``use_sim_time`` stamps messages with /clock time, otherwise with the middleware's receive
time.

QoS: subscriptions start reliable; volatile, except the graph's latched topics (the
local path), which start transient-local so a path sent before the recorder matched is
still recorded. Discovery adapts them to the publishers: all transient-local and nothing
received yet -> transient-local (get the latched message); any volatile publisher ->
volatile (a transient-local reader would not match it); any best-effort publisher ->
best-effort. The publishers' offered QoS is stored per topic in the bag (the player
offers the same).
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, cast

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

from tracked_ems.bags.recorder import BagWriter
from tracked_ems.bags.typestore import typestore
from tracked_ems.ros.node import GraphNode, run_node
from tracked_ems.ros.parameters import RECORDER_SPECS, BagRecorderParams
from tracked_ems.ros.topics import GRAPH_TOPICS, LATCHED_TOPICS, LIFECYCLE_EVENT_SUFFIX, message_class

INFINITE_NS = 2**63 - 1
INFINITE_BAG_TIME = QosTime(2147483647, 4294967295)  # how rosbag2 writes an infinite duration
DRAIN_TIMEOUT_S = 2.0
DRAIN_QUIET_S = 0.05
READINESS_PERIOD_S = 0.1  # look for new matches (and topics) at least this often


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


class BagRecorderNode(GraphNode):
    def __init__(self) -> None:
        super().__init__("bag_recorder")
        p = self.params = self.parameters(BagRecorderParams, BagRecorderParams(), RECORDER_SPECS)
        self.exclude = set(p.exclude_topics)
        self.wanted = set(p.topics) if p.topics else None  # None: every topic not excluded
        self.sim_time = bool(self.get_parameter("use_sim_time").value)
        source = "ros time (/clock, use_sim_time)" if self.sim_time else "receive time (system clock)"
        output = Path(p.output or time.strftime("bag_%Y%m%d_%H%M%S"))
        self.bag = BagWriter(output, custom_data={"recorded_by": "tracked_ems bag_recorder", "time": source})
        self.subs: dict[str, Subscription] = {}
        self.types: dict[str, str] = {}
        self.received: dict[str, int] = {}
        self.skipped: set[str] = set()  # topics whose type cannot be recorded
        for topic in p.topics or [t for t in GRAPH_TOPICS if t not in self.exclude]:
            if topic in GRAPH_TOPICS:
                self._subscribe(topic, GRAPH_TOPICS[topic], self._qos(topic in LATCHED_TOPICS))
        self.last_matched: dict[str, int] = {}
        self.wall_timer(min(p.discovery_period_s, READINESS_PERIOD_S), self._discover)
        if p.flush_period_s > 0:
            self.wall_timer(p.flush_period_s, self.bag.flush)
        self._discover()
        self.set_status(DiagnosticStatus.OK, "recording")
        self.log.info(f"recording to {self.bag.path}: {', '.join(sorted(self.subs))}")

    def _qos(self, transient_local: bool, reliable: bool = True) -> QoSProfile:
        return QoSProfile(  # type: ignore[no-untyped-call]
            depth=self.params.queue_depth,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if transient_local else DurabilityPolicy.VOLATILE)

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
        handler = self.guarded(self._on_message, topic)

        def on_message(data: bytes, info: dict[str, int]) -> None:  # two arguments: rclpy passes MessageInfo
            handler(topic, data, info)

        self.subs[topic] = self.create_subscription(cls, topic, cast(Callable[[Any], None], on_message), qos, raw=True)

    def _discover(self) -> None:
        """Subscribe newly seen topics; adapt QoS to the publishers (module docstring); when a
        subscription matched more or fewer publishers, say so on /diagnostics at once (readiness)."""
        self._update_topics()
        matched = self.matched_publishers()
        if matched != self.last_matched:
            self.last_matched = matched
            self._publish_diagnostics()

    def _update_topics(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self.skipped or len(types) != 1 or topic.endswith(LIFECYCLE_EVENT_SUFFIX):
                continue
            if not (topic in self.wanted if self.wanted is not None else topic not in self.exclude):
                continue
            if topic not in self.subs:
                self._subscribe(topic, types[0], self._qos(topic in LATCHED_TOPICS))
                self.log.info(f"discovered {topic} ({types[0]})")
            offered = [p.qos_profile for p in self.get_publishers_info_by_topic(topic)]
            if topic not in self.subs or not offered:
                continue
            current = self.subs[topic].qos_profile
            reliable = current.reliability != ReliabilityPolicy.BEST_EFFORT and not any(
                p.reliability == ReliabilityPolicy.BEST_EFFORT for p in offered)
            transient = current.durability == DurabilityPolicy.TRANSIENT_LOCAL or (
                self.received[topic] == 0 and all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered))
            if any(p.durability == DurabilityPolicy.VOLATILE for p in offered):
                transient = False  # a transient-local reader would not match it
            qos = self._qos(transient, reliable)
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

    def matched_publishers(self) -> dict[str, int]:
        """Readiness: per recorded topic, how many publishers its subscription has matched (a node that
        starts a run waits until these cover every publisher it sees: plant_sim ``wait_for_nodes``)."""
        return {topic: sub.get_publisher_count() for topic, sub in sorted(self.subs.items())}

    def diagnostic_values(self) -> dict[str, object]:
        return {"topics": len(self.subs), "messages": sum(self.received.values()),
                "matched_publishers": json.dumps(self.matched_publishers(), separators=(",", ":"))}

    def drain(self, executor: SingleThreadedExecutor) -> None:
        """Take what the middleware already delivered, until a quiet 50 ms or DRAIN_TIMEOUT_S."""
        self.log.info("writing what is queued, then closing the bag")
        now = time.monotonic()
        deadline, quiet_since, count = now + DRAIN_TIMEOUT_S, now, sum(self.received.values())
        while now < deadline and now - quiet_since < DRAIN_QUIET_S:
            executor.spin_once(timeout_sec=0.01)
            now = time.monotonic()
            if sum(self.received.values()) != count:
                count, quiet_since = sum(self.received.values()), now

    def close(self) -> None:
        bag = self.bag.close()
        counts = ", ".join(f"{t} {n}" for t, n in sorted(bag.message_counts.items()))
        self.log.info(f"bag closed: {bag.path}, {bag.message_count} messages ({counts})")


def main(args: list[str] | None = None) -> int:
    return run_node(BagRecorderNode, args)


if __name__ == "__main__":
    sys.exit(main())
