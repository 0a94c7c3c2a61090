"""Load generator for recorder tests and the bag benchmark (an rclpy tool, not core).

Publishes a known count of messages on several graph-typed topics at a fixed aggregate
rate; message ``k`` of each topic carries ``header.frame_id = "seq-<k>"``, so a reader
can check that every message arrived, in order. Waits until every publisher matches a
subscriber before the first message, and until every message is acknowledged after
the last one (reliable QoS), then prints one line::

    loadgen: published 3000 per topic on 4 topics (12000) in 10.00 s

Run: ``python -m tracked_ems.benchmarks.loadgen --rate-hz 1200 --duration-s 10 [--prefix /load]``
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from typing import Any

import rclpy
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.utilities import try_shutdown

from tracked_ems.errors import InputError
from tracked_ems.ros.topics import message_class

# Topic suffix -> type: the graph's high-rate inputs plus one of our own messages.
LOAD_TOPICS: dict[str, str] = {
    "odom": "nav_msgs/msg/Odometry",
    "battery": "sensor_msgs/msg/BatteryState",
    "genset_state": "tracked_ems_msgs/msg/GensetState",
    "genset_setpoint": "tracked_ems_msgs/msg/GensetSetpoint",
}
PUBLISHER_DEPTH = 5000  # history per publisher: a slow reader is caught up, not skipped


def seq_of(frame_id: str) -> int:
    """The sequence number a load message carries (``seq-<k>``)."""
    if not frame_id.startswith("seq-"):
        raise InputError(f"not a load message frame_id: {frame_id!r}")
    return int(frame_id[4:])


def load_topics(prefix: str) -> dict[str, str]:
    return {f"{prefix}/{name}": msgtype for name, msgtype in LOAD_TOPICS.items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rate-hz", type=float, default=1200.0, help="aggregate rate over all topics")
    parser.add_argument("--duration-s", type=float, default=10.0)
    parser.add_argument("--prefix", default="/load", help="topic namespace")
    parser.add_argument("--match-timeout-s", type=float, default=20.0)
    args, ros_args = parser.parse_known_args(argv)
    if args.rate_hz <= 0 or args.duration_s <= 0:
        parser.error("--rate-hz and --duration-s must be > 0")

    rclpy.init(args=ros_args)
    node = rclpy.create_node("bag_loadgen")
    qos = QoSProfile(  # type: ignore[no-untyped-call]
        depth=PUBLISHER_DEPTH, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE
    )
    topics = load_topics(args.prefix)
    pubs = [node.create_publisher(message_class(t), name, qos) for name, t in topics.items()]
    makers = [_maker(t) for t in topics.values()]
    try:
        deadline = time.monotonic() + args.match_timeout_s
        while any(p.get_subscription_count() == 0 for p in pubs):
            if time.monotonic() > deadline:
                print("loadgen: error: no subscriber matched", file=sys.stderr)
                return 3
            time.sleep(0.02)
        per_topic = max(1, round(args.rate_hz * args.duration_s / len(pubs)))
        print(f"loadgen: matched, publishing {per_topic} per topic", flush=True)
        period_s = len(pubs) / args.rate_hz
        start = time.monotonic()
        for k in range(per_topic):
            due = start + k * period_s
            delay = due - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            for pub, make in zip(pubs, makers):
                pub.publish(make(k))
        elapsed = time.monotonic() - start
        acked = all(p.wait_for_all_acked(Duration(seconds=10)) for p in pubs)
        total = per_topic * len(pubs)
        note = "" if acked else " (not all acknowledged)"
        print(
            f"loadgen: published {per_topic} per topic on {len(pubs)} topics ({total}) in {elapsed:.2f} s{note}"
        )
        return 0 if acked else 4
    finally:
        node.destroy_node()  # type: ignore[no-untyped-call]
        try_shutdown()


def _maker(msgtype: str) -> Callable[[int], Any]:
    cls = message_class(msgtype)

    def make(k: int) -> Any:
        msg = cls()
        msg.header.frame_id = f"seq-{k}"
        msg.header.stamp.sec = k // 1000
        msg.header.stamp.nanosec = (k % 1000) * 1_000_000
        return msg

    return make


if __name__ == "__main__":
    sys.exit(main())
