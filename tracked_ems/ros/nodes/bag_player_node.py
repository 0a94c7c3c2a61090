"""bag_player: publish a bag's input topics (path, odometry, battery, genset state) with
``/clock`` at a chosen rate, so the planner, predictor and EMS nodes (``use_sim_time``)
run on recorded data as on the vehicle. Messages go out as stored (serialized bytes).

Parameters: ``bag`` (required), ``topics`` (default: the four input topics), ``rate``
(×, bag seconds per wall second), ``start_offset_s`` / ``end_offset_s`` (window from
the bag's first message; end 0 = to the end), ``clock`` and ``clock_hz`` (wall rate of
/clock between messages; /clock also steps to each message's time just before it),
A message on a transient-local topic (the local path) is acknowledged by its readers
before the next message goes out, as the plant simulator does, so a node gets a new path
before the odometry that needs it. ``wait_for_subscribers_s`` (start once every topic has
a subscriber, or after this) and
``wait_for_nodes`` (names: also wait until these nodes are up and every subscription on
the played topics is matched, so no node misses the first messages). ``keep_spacing``
(default true): a message sent late (the player stalled) delays the rest of the schedule by
as much, so no burst of catch-up messages follows and each control period's inputs reach
the nodes as far apart as recorded; false catches up, as ``ros2 bag play`` does.
Exits 0 when the window has been played, 2 on a bad bag or parameter, 130 on a signal.
"""

from __future__ import annotations

import sys
import time
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.duration import Duration
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.utilities import try_shutdown
from rosgraph_msgs.msg import Clock

from tracked_ems.bags.player import NS_PER_S, Playback, PlaybackOptions, TopicQos
from tracked_ems.bags.reader import BagReader
from tracked_ems.errors import InputError
from tracked_ems.ros.node import init_ros
from tracked_ems.ros.topics import INPUT_TOPICS, TOPIC_CLOCK, message_class

PUBLISHER_DEPTH = 100
CLOCK_QOS_DEPTH = 10
MAX_SLEEP_S = 0.05
LATCHED_ACK_TIMEOUT_S = 1.0


class BagPlayerNode(Node):
    def __init__(self) -> None:
        super().__init__("bag_player")
        self.log = self.get_logger()  # type: ignore[no-untyped-call]
        self.declare_parameter("bag", "", ParameterDescriptor(description="bag folder or .mcap file to play"))
        self.declare_parameter(
            "topics", list(INPUT_TOPICS), ParameterDescriptor(description="topics to publish")
        )
        self.declare_parameter("rate", 1.0, _range("bag seconds per wall second", 0.01, 1000.0))
        self.declare_parameter("start_offset_s", 0.0, _range("start, s after the first message", 0.0, 1e7))
        self.declare_parameter(
            "end_offset_s", 0.0, _range("end, s after the first message; 0 = end", 0.0, 1e7)
        )
        self.declare_parameter("clock", True, ParameterDescriptor(description="publish /clock"))
        self.declare_parameter(
            "clock_hz", 100.0, _range("/clock rate between messages [1/s wall]", 1.0, 1000.0)
        )
        self.declare_parameter(
            "keep_spacing", True, ParameterDescriptor(description="after a stall, delay the schedule (no catch-up)")
        )
        self.declare_parameter("wait_for_subscribers_s", 5.0, _range("wait for subscribers [s]", 0.0, 600.0))
        self.declare_parameter(
            "wait_for_nodes",
            Parameter.Type.STRING_ARRAY,
            ParameterDescriptor(description="nodes to wait for"),
        )

        path = str(self.get_parameter("bag").value)
        if not path:
            raise InputError("parameter bag is required (a bag folder or .mcap file)")
        end = float(self.get_parameter("end_offset_s").value)
        options = PlaybackOptions(
            topics=tuple(self.get_parameter("topics").value),
            start_offset_s=float(self.get_parameter("start_offset_s").value),
            end_offset_s=end if end > 0 else None,
            rate=float(self.get_parameter("rate").value),
        )
        self.playback = Playback(BagReader(path), options)
        if note := self.playback.reader.truncation_note():
            self.log.warning(note)
        self.clock_period_s = 1.0 / float(self.get_parameter("clock_hz").value)
        self.wait_s = float(self.get_parameter("wait_for_subscribers_s").value)
        self.keep_spacing = bool(self.get_parameter("keep_spacing").value)
        try:
            self.wait_nodes = set(self.get_parameter("wait_for_nodes").value or [])
        except ParameterUninitializedException:  # a typed parameter without a default: not given
            self.wait_nodes = set()
        self.pubs: dict[str, Publisher] = {
            topic: self.create_publisher(message_class(msgtype), topic, _qos(self.playback.qos[topic]))
            for topic, msgtype in self.playback.types.items()
        }
        self.clock_pub = (
            self.create_publisher(Clock, TOPIC_CLOCK, CLOCK_QOS_DEPTH)
            if self.get_parameter("clock").value
            else None
        )
        self.last_clock_ns = -1

    def wait_for_subscribers(self, stop: list[int]) -> None:
        deadline = time.monotonic() + self.wait_s
        while not stop and time.monotonic() < deadline:
            if self._all_matched():
                return
            time.sleep(0.02)
        lonely = [t for t, p in self.pubs.items() if p.get_subscription_count() == 0]
        missing = self.wait_nodes - set(self.get_node_names())
        if (lonely or missing) and self.wait_s > 0:
            self.log.warning(f"starting without subscribers on {', '.join(lonely) or '-'}; nodes missing: "
                             f"{', '.join(sorted(missing)) or '-'}")  # fmt: skip

    def _all_matched(self) -> bool:
        """Every played topic has a subscriber; each of ``wait_nodes`` subscribes to a played
        topic (a node builds its core before its subscriptions); every subscription the graph
        shows on the played topics is matched."""
        if not all(p.get_subscription_count() > 0 for p in self.pubs.values()):
            return False
        if not self.wait_nodes:
            return True
        nodes = dict(self.get_node_names_and_namespaces())
        for name in self.wait_nodes:
            if name not in nodes:
                return False
            subscribed = {t for t, _ in self.get_subscriber_names_and_types_by_node(name, nodes[name])}
            if not subscribed & self.pubs.keys():
                return False
        return all(p.get_subscription_count() >= self.count_subscribers(t) for t, p in self.pubs.items())

    def play(self, stop: list[int]) -> dict[str, Any]:
        """Publish the window in real time × rate; return counts and the worst lateness."""
        pb = self.playback
        counts = dict.fromkeys(self.pubs, 0)
        worst_late_s = 0.0
        began = start = time.monotonic()  # start: the schedule's origin (moves after a stall)
        next_clock = 0.0
        for play_ns, msg in pb.schedule():
            due = pb.due_s(play_ns)
            while not stop:
                now = time.monotonic() - start
                if now >= due:
                    break
                if self.clock_pub is not None and now >= next_clock:
                    self._publish_clock(pb.bag_time_ns(now))
                    next_clock = now + self.clock_period_s
                wake = min(due, next_clock) if self.clock_pub is not None else due
                time.sleep(min(max(0.0, wake - now), MAX_SLEEP_S))  # short: signals are seen promptly
            if stop:
                break
            late_s = time.monotonic() - start - due
            worst_late_s = max(worst_late_s, late_s)
            if self.keep_spacing and late_s > 0.0:
                start += late_s  # the rest of the schedule moves with this message
            self._publish_clock(play_ns)
            pub = self.pubs[msg.topic]
            pub.publish(msg.data)
            if self.playback.qos[msg.topic].transient_local and pub.get_subscription_count():
                # As the vehicle side does: a new path is held by its readers before the
                # odometry that needs it goes out (another topic, so no order otherwise).
                pub.wait_for_all_acked(Duration(seconds=LATCHED_ACK_TIMEOUT_S))
            counts[msg.topic] += 1
        self._publish_clock(pb.end_ns - 1)
        for pub in self.pubs.values():
            pub.wait_for_all_acked(Duration(seconds=2))
        wall_s = time.monotonic() - began
        return {"counts": counts, "wall_s": wall_s, "bag_s": pb.duration_s, "worst_late_s": worst_late_s}

    def _publish_clock(self, time_ns: int) -> None:
        if self.clock_pub is None or time_ns <= self.last_clock_ns:
            return
        self.last_clock_ns = time_ns
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = divmod(time_ns, NS_PER_S)
        self.clock_pub.publish(clock)


def _qos(topic: TopicQos) -> QoSProfile:
    return QoSProfile(  # type: ignore[no-untyped-call]
        depth=1 if topic.transient_local else PUBLISHER_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if topic.reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if topic.transient_local else DurabilityPolicy.VOLATILE,
    )


def _range(description: str, lo: float, hi: float) -> ParameterDescriptor:
    return ParameterDescriptor(
        description=description, floating_point_range=[FloatingPointRange(from_value=lo, to_value=hi)]
    )


def main(args: list[str] | None = None) -> int:
    stop = init_ros(args)
    try:
        node = BagPlayerNode()
    except InputError as exc:
        print(f"bag_player: error: {exc}", file=sys.stderr)
        try_shutdown()
        return 2
    try:
        node.wait_for_subscribers(stop)
        pb = node.playback
        node.log.info(f"playing {pb.duration_s:.3f} s of bag at x{pb.options.rate:g}: {', '.join(node.pubs)}")
        result = node.play(stop)
        counts = ", ".join(f"{t} {n}" for t, n in result["counts"].items())
        node.log.info(
            f"played {sum(result['counts'].values())} messages ({counts}), {result['bag_s']:.3f} s of bag "
            f"in {result['wall_s']:.3f} s wall, worst lateness {result['worst_late_s'] * 1e3:.1f} ms"
        )
    except InputError as exc:  # the bag turned out damaged past its summary
        node.log.error(str(exc))
        return 2
    finally:
        node.destroy_node()  # type: ignore[no-untyped-call]
        try_shutdown()
    return 130 if stop else 0


if __name__ == "__main__":
    sys.exit(main())
