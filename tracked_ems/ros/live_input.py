"""The latest sample of a topic that may be used only while its publisher lives.

A low-rate topic (the energy planner's charge plan: one message every ~30 s) has no age to time out
on, so the reader asks the middleware instead: a publisher must be discovered (``count_publishers``,
which a killed process stays for DDS's participant lease, ~20 s) and asserting its liveliness (the
topic's QoS lease: ``topics.QOS_CHARGE_PLAN``; the reader's liveliness events count the alive ones).
A malformed message drops the sample (its publisher's latest word is unusable) and says why.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Generic, TypeVar

from rclpy.node import Node

from tracked_ems.errors import InputError

T = TypeVar("T")


class LiveInput(Generic[T]):
    """Keeps the latest converted message of ``topic`` and whether its publisher is alive."""

    def __init__(self, node: Node, topic: str, from_msg: Callable[[Any], T], what: str, publisher: str) -> None:
        self.node, self.topic, self.from_msg = node, topic, from_msg
        self.what, self.publisher = what, publisher
        self.value: T | None = None
        self.error = ""  # why there is no value (the last message was malformed)
        self.alive = 0  # publishers asserting their liveliness (the last liveliness event's count)

    def on_msg(self, msg: Any) -> None:
        """A subscription callback: the new value, or InputError (raised on: the node warns)."""
        try:
            self.value, self.error = self.from_msg(msg), ""
        except InputError as exc:
            self.value, self.error = None, f"{self.what} malformed ({exc})"
            raise

    def on_liveliness(self, event: Any) -> None:
        self.alive = int(event.alive_count)

    def current(self) -> tuple[T | None, str]:
        """The value to use now and, without one, why (none yet, malformed, its publisher gone)."""
        if self.value is not None and (not self.alive or not self.node.count_publishers(self.topic)):
            return None, f"{self.publisher} gone (no live publisher on {self.topic})"
        return self.value, self.error or f"no {self.what} received"
