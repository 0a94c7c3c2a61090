"""Peer process for test_msgs.py: publishes or subscribes every tracked_ems_msgs type.

    python msgs_peer.py pub [--seed N]        publish each sample at 20 Hz until SIGINT
    python msgs_peer.py sub --out FILE        receive one of each (typed and raw), write
                                              JSON {name: {fields, raw_hex}}, exit 0
Topics: /tracked_ems_test/<MsgName>. Uses the caller's ROS_DOMAIN_ID.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from pathlib import Path
from typing import Any

import rclpy
from msg_samples import (  # test/ on PYTHONPATH
    MSG_NAMES,
    from_rclpy,
    rclpy_class,
    sample_fields,
    to_rclpy,
    typename,
)
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

TOPIC_PREFIX = "/tracked_ems_test/"


def publish(seed: int) -> int:
    node = Node("msgs_peer_pub")
    classes = {n: rclpy_class(typename(n)) for n in MSG_NAMES}
    msgs = {n: to_rclpy(cls, sample_fields(cls, seed)) for n, cls in classes.items()}
    pubs = {n: node.create_publisher(cls, TOPIC_PREFIX + n, 10) for n, cls in classes.items()}

    def tick() -> None:
        for name, pub in pubs.items():
            pub.publish(msgs[name])

    node.create_timer(0.05, tick)
    print("PUBLISHING", flush=True)
    with contextlib.suppress(KeyboardInterrupt, ExternalShutdownException):
        rclpy.spin(node)
    node.destroy_node()
    return 0


def subscribe(out: Path) -> int:
    node = Node("msgs_peer_sub")
    received: dict[str, dict[str, Any]] = {n: {} for n in MSG_NAMES}
    for name in MSG_NAMES:
        cls = rclpy_class(typename(name))

        def on_msg(msg: Any, name: str = name) -> None:
            received[name].setdefault("fields", from_rclpy(msg))

        def on_raw(raw: bytes, name: str = name) -> None:
            received[name].setdefault("raw_hex", bytes(raw).hex())

        node.create_subscription(cls, TOPIC_PREFIX + name, on_msg, 10)
        node.create_subscription(cls, TOPIC_PREFIX + name, on_raw, 10, raw=True)
    print("SUBSCRIBED", flush=True)
    try:
        while not all(len(r) == 2 for r in received.values()):
            rclpy.spin_once(node, timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        return 1
    out.write_text(json.dumps(received, ensure_ascii=False))
    print("RECEIVED ALL", flush=True)
    node.destroy_node()
    return 0


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("mode", choices=("pub", "sub"))
    parser.add_argument("--seed", type=int, default=11)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    rclpy.init()
    try:
        if args.mode == "pub":
            return publish(args.seed)
        if args.out is None:
            parser.error("sub needs --out")
        return subscribe(args.out)
    finally:
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    sys.exit(main())
