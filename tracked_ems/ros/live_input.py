"""The latest sample of a topic that may be used only while its publisher lives.

A low-rate topic (the energy planner's charge plan: one message every ~30 s) has no age to time out
on, so the reader asks the middleware instead: a publisher must be discovered (``count_publishers``,
which a killed process stays for DDS's participant lease, ~20 s) and asserting its liveliness (the
topic's QoS lease: ``topics.QOS_CHARGE_PLAN``; the reader's liveliness events count the alive ones).
A malformed message drops the sample (its publisher's latest word is unusable) and says why.

``expected`` says when a reader that steps in lockstep should wait (bounded, its own input wait)
for a new sample: the first one, and a replacement once the current one is ``period_s`` old while
its publisher lives (the energy planner replans every ``replan_period_s``); each expectation once,
so a publisher that does not deliver costs one wait, not one per period.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Generic, TypeVar

from rclpy.node import Node

from tracked_ems.errors import InputError

T = TypeVar("T")


class LiveInput(Generic[T]):
    """Keeps the latest converted message of ``topic`` and whether its publisher is alive."""

    def __init__(self, node: Node, topic: str, from_msg: Callable[[Any], T], what: str, publisher: str,
                 stamp_of: Callable[[T], float], on_new: Callable[[], None] = lambda: None) -> None:
        self.node, self.topic, self.from_msg, self.stamp_of, self.on_new = node, topic, from_msg, stamp_of, on_new
        self.what, self.publisher = what, publisher
        self._given_up: set[float | None] = set()  # expectations waited for in vain (None: the first value)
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
        self.on_new()

    def on_liveliness(self, event: Any) -> None:
        self.alive = int(event.alive_count)

    def live(self) -> bool:
        return bool(self.alive and self.node.count_publishers(self.topic))

    def expected(self, t_s: float, period_s: float) -> bool:
        """Whether a new value is due at ``t_s`` (see the module docstring)."""
        value = self.value
        key = None if value is None else self.stamp_of(value)
        if key in self._given_up:
            return False
        return key is None or (self.live() and t_s >= key + period_s - 1e-6)

    def give_up(self, t_s: float, period_s: float) -> None:
        """The reader went on at ``t_s`` without the value it expected: do not wait for it again."""
        if self.expected(t_s, period_s):
            self._given_up.add(None if self.value is None else self.stamp_of(self.value))

    def current(self) -> tuple[T | None, str]:
        """The value to use now and, without one, why (none yet, malformed, its publisher gone)."""
        if self.value is not None and not self.live():
            return None, f"{self.publisher} gone (no live publisher on {self.topic})"
        return self.value, self.error or f"no {self.what} received"
