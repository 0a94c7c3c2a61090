"""The latest sample of a topic that may be used only while its publisher lives.

A low-rate topic (the energy planner's charge plan: one message every ~30 s) has no age to time out
on, so the reader asks the middleware instead: a publisher must be discovered (``count_publishers``,
which a killed process stays for DDS's participant lease, ~20 s) and asserting its liveliness (the
topic's QoS lease: ``topics.QOS_CHARGE_PLAN``; the reader's liveliness events count the alive ones).
A malformed message drops the sample (its publisher's latest word is unusable) and says why.

A value is used from the period after its stamp (``current(t_s)``: the latest stamped before
``t_s``): its publisher made it from the state of that instant and took part of a period to do so
(the offline loop hands the controller the plan of the step before, ``sim.closed_loop``). On the
vehicle it is in well before the next period. ``expected`` says when a reader should wait for it
nonetheless (bounded, its own input wait), which happens when sim time runs faster than the
publisher: the first value (from the reader's second decision on), and the replacement made one
period ago of a value then ``period_s`` old, while its publisher lives (the energy planner replans
every ``replan_period_s``); each expectation once, so a publisher that does not deliver costs one
wait, not one per period.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Generic, TypeVar

from rclpy.node import Node

from tracked_ems.errors import InputError
from tracked_ems.ros.convert import STAMP_TOLERANCE_S as TOL_S

T = TypeVar("T")


class LiveInput(Generic[T]):
    """Keeps the latest converted message of ``topic`` and whether its publisher is alive."""

    def __init__(self, node: Node, topic: str, from_msg: Callable[[Any], T], what: str, publisher: str,
                 stamp_of: Callable[[T], float], on_new: Callable[[], None] = lambda: None,
                 assume_live: bool = False) -> None:
        self.node, self.topic, self.from_msg, self.stamp_of, self.on_new = node, topic, from_msg, stamp_of, on_new
        self.what, self.publisher = what, publisher
        self._given_up: set[float | None] = set()  # expectations waited for in vain (None: the first value)
        self.assume_live = assume_live  # a replay feeding recorded values: their publisher lived then
        self.value: T | None = None
        self.previous: T | None = None  # the value before it (used while ``value`` is of the current instant)
        self.error = ""  # why there is no value (the last message was malformed)
        self.alive = 0  # publishers asserting their liveliness (the last liveliness event's count)

    def on_msg(self, msg: Any) -> None:
        """A subscription callback: the new value, or InputError (raised on: the node warns)."""
        try:
            value = self.from_msg(msg)
        except InputError as exc:
            self.value, self.previous, self.error = None, None, f"{self.what} malformed ({exc})"
            raise
        self.value, self.previous, self.error = value, self.value, ""
        self.on_new()

    def on_liveliness(self, event: Any) -> None:
        alive, self.alive = self.alive, int(event.alive_count)
        if bool(alive) != bool(self.alive):
            self.node.get_logger().info(  # type: ignore[no-untyped-call]
                f"{self.topic}: {self.alive} live publisher(s) (was {alive})")

    def live(self) -> bool:
        return self.assume_live or bool(self.alive and self.node.count_publishers(self.topic))

    def expected(self, t_s: float, period_s: float, dt_s: float, started: bool) -> bool:
        """Whether to wait at ``t_s`` for a value made one period ``dt_s`` ago (see the module
        docstring); ``started``: the reader decided before (no value can be due at its first decision)."""
        key = None if self.value is None else self.stamp_of(self.value)
        if key in self._given_up or (key is not None and key >= t_s - dt_s - TOL_S):
            return False
        return started if key is None else self.live() and t_s - dt_s >= key + period_s - TOL_S

    def give_up(self, t_s: float, period_s: float, dt_s: float, started: bool) -> None:
        """The reader went on at ``t_s`` without the value it expected: do not wait for it again."""
        if self.expected(t_s, period_s, dt_s, started):
            self._given_up.add(None if self.value is None else self.stamp_of(self.value))

    def current(self, t_s: float) -> tuple[T | None, str]:
        """The value to use at ``t_s`` (the latest stamped before it) and, without one, why (none yet,
        malformed, its publisher gone)."""
        value = next((v for v in (self.value, self.previous) if v is not None and self.stamp_of(v) < t_s - TOL_S),
                     None)
        if value is not None and not self.live():
            return None, f"{self.publisher} gone (no live publisher on {self.topic})"
        if value is None and self.value is not None:
            return None, f"no {self.what} made before now yet"
        return value, self.error or f"no {self.what} received"
