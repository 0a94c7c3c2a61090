"""The graph's speed_planner, velocity_predictor and ems nodes in this process, headless.

Headless means the node classes of ``tracked_ems.ros.nodes`` themselves (so every callback,
conversion, fallback and parameter is the live one), with ``publish`` captured instead of
sent and DDS discovery off: nothing reaches a network, no timer ever fires (nothing
spins), and messages are handed to the nodes' subscription callbacks in the order fed.
Outputs go to the subscribing nodes first-in first-out, as the live graph delivers them:
every node sees a message before the reactions to it.
"""

from __future__ import annotations

import os
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any

from tracked_ems.errors import InputError


class HeadlessGraph:
    """speed_planner, velocity_predictor and ems in this process, wired by topic, offline.

    ``ros_args`` are ROS command-line arguments for the nodes (``-p ems:mpc.horizon_steps:=4``).
    Use as a context manager; it owns rclpy's default context while open.
    """

    def __init__(self, ros_args: Sequence[str] = ()) -> None:
        import rclpy
        from rclpy.exceptions import ParameterException
        from rclpy.signals import SignalHandlerOptions
        from rclpy.utilities import ok, try_shutdown

        from tracked_ems.ros.nodes.ems_node import EmsNode
        from tracked_ems.ros.nodes.speed_planner_node import SpeedPlannerNode
        from tracked_ems.ros.nodes.velocity_predictor_node import VelocityPredictorNode

        if ok():
            raise RuntimeError("HeadlessGraph needs rclpy's default context for itself (already initialised)")
        # belt and braces (publish is captured anyway): no discovery for this context, which rcl reads
        # at init; the caller's environment is left as it was (its child processes need discovery)
        before = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE")
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "OFF"
        try:
            rclpy.init(args=["replay", "--ros-args", *ros_args], signal_handler_options=SignalHandlerOptions.NO)
        finally:
            if before is None:
                os.environ.pop("ROS_AUTOMATIC_DISCOVERY_RANGE", None)
            else:
                os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = before
        self.queue: deque[tuple[str, Any]] = deque()
        self.outputs: dict[str, list[Any]] = {}  # what the nodes published, by topic
        queue, outputs = self.queue, self.outputs

        def capture(node: Any, publisher: Any, msg: Any) -> None:
            queue.append((publisher.topic_name, msg))
            outputs.setdefault(publisher.topic_name, []).append(msg)

        try:
            self.nodes = [type(f"Headless{cls.__name__}", (cls,), {"publish": capture, "headless": True})() for cls in
                          (SpeedPlannerNode, VelocityPredictorNode, EmsNode)]  # fmt: skip
            for node in self.nodes:
                node.start()
        except ParameterException as exc:  # a --set value out of range or of the wrong type
            try_shutdown()
            raise InputError(str(exc)) from None
        except Exception:
            try_shutdown()
            raise
        try:
            _check_overrides(ros_args, self.nodes)
        except InputError:
            try_shutdown()
            raise
        self.routes: dict[str, list[Callable[[Any], None]]] = {}
        self.time_ns: int | None = None  # the nodes' clock (set_time)
        for node in self.nodes:
            for sub in node.subscriptions:
                self.routes.setdefault(sub.topic_name, []).append(sub.callback)

    def feed(self, topic: str, msg: Any, time_ns: int | None = None) -> None:
        """Deliver ``msg`` on ``topic`` and everything it causes, first in first out. ``time_ns``
        (the bag's log time) is the nodes' clock meanwhile, as /clock would be live: a stamp far ahead
        of it is refused as on the vehicle."""
        if time_ns is not None and time_ns != self.time_ns:  # a period's inputs share their log time
            self.set_time(time_ns)
        self.queue.append((topic, msg))
        while self.queue:
            name, item = self.queue.popleft()
            for callback in self.routes.get(name, ()):
                callback(item)

    def warnings(self) -> dict[str, int]:
        """The nodes' warning and error counters (what they would have logged)."""
        out: dict[str, int] = {}
        for node in self.nodes:
            for key, n in node.counters.items():
                if key.startswith(("warnings.", "errors")):
                    out[f"{node.get_name()}.{key}"] = n
        return out

    def set_time(self, time_ns: int) -> None:
        """Every node's clock reads ``time_ns`` (sim time, as the live graph's /clock sets it)."""
        from rclpy.time import Time

        self.time_ns = time_ns
        now = Time(nanoseconds=max(int(time_ns), 0))
        for node in self.nodes:
            clock = node.get_clock()
            if not clock.ros_time_is_active:
                clock._set_ros_time_is_active(True)  # what rclpy's TimeSource does for use_sim_time
            clock.set_ros_time_override(now)

    def close(self) -> None:
        from rclpy.utilities import try_shutdown

        for node in self.nodes:
            node.stopping = True
            node.destroy_node()
        try_shutdown()

    def __enter__(self) -> HeadlessGraph:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


def _check_overrides(ros_args: Sequence[str], nodes: Sequence[Any]) -> None:
    """Every ``-p node:param:=value`` names one of ``nodes`` and a parameter it declares."""
    from tracked_ems.ros.node import undeclared_overrides

    by_name = {node.get_name(): node for node in nodes}
    for flag, item in zip(ros_args, ros_args[1:]):
        target = item.split(":=", 1)[0].rpartition(":")[0] if flag == "-p" else ""
        if target and target not in by_name:
            raise InputError(f"{item}: no node {target} in the replay (nodes: {', '.join(sorted(by_name))})")
    for name, node in by_name.items():
        if ignored := undeclared_overrides(node):
            raise InputError(f"{name} has no parameter {', '.join(ignored)}")
