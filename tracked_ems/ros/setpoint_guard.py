"""The guarded setpoint path (README "Guarded setpoint path"): decisions on plain data, no DDS.

Both sides look at the publishers the ROS graph lists on /ems/genset_setpoint (node namespace/name
and endpoint GID, from ``get_publishers_info_by_topic``):

- ``SolePublisherCheck`` (the EMS): every publisher but its own (by GID) is a fault, named.
- ``SetpointLock`` (the vehicle side, plant_sim): locks onto the first publisher of the configured
  source node and admits a setpoint only from it. A message's publisher GID is used when the
  middleware gives it; rclpy 7.1.6 (Jazzy, the PyPI wheels) does not (its MessageInfo has only
  timestamps and sequence numbers; ``publisher_gid`` came with ros2/rclpy#1466), so without it a
  setpoint is admitted only while the locked EMS is the one publisher matched and listed: with a
  second one on the topic nothing can be attributed and every setpoint is refused (the vehicle
  holds or goes safe), which is what keeps an intruder's values out.

Detection of a mistake (a second EMS, a test tool left running), not security: a node that takes
the EMS's name after it is gone, or that spoofs a GID, is not told apart.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

T = TypeVar("T")

SOLE_PUBLISHER_CHECK_PERIOD_S = 2.0  # wall time between the EMS's looks at the setpoint's publishers


@dataclass(frozen=True)
class Endpoint:
    """A publisher on the topic: its node ("/namespace/name") and its endpoint GID."""

    node: str
    gid: bytes


def node_path(namespace: str, name: str) -> str:
    """"/ns/name" ("/name" in the root namespace)."""
    return f"{namespace.rstrip('/')}/{name}"


def names(endpoints: Sequence[Endpoint]) -> str:
    return ", ".join(sorted({e.node for e in endpoints})) or "none"


class SolePublisherCheck:
    """The EMS side: is its setpoint publisher the only one on the topic?"""

    def __init__(self) -> None:
        self.foreign: tuple[Endpoint, ...] = ()

    def check(self, endpoints: Sequence[Endpoint], own_gid: bytes) -> tuple[list[Endpoint], str | None]:
        """The publishers that appeared since the last check and the fault message (None: sole publisher)."""
        foreign = tuple(e for e in endpoints if e.gid != own_gid)
        new = [e for e in foreign if e.gid not in {f.gid for f in self.foreign}]
        self.foreign = foreign
        if not foreign:
            return new, None
        return new, f"another publisher on the genset setpoint topic: {names(foreign)}"


def source_matches(source_node: str, node: str) -> bool:
    """``source_node`` is a node name ("ems": in any namespace) or a path ("/vehicle/ems")."""
    return node == source_node if "/" in source_node else node.rsplit("/", 1)[-1] == source_node


@dataclass(frozen=True)
class Admission:
    accept: bool
    foreign: str = ""  # who the refused setpoint is (or may be) from
    reason: str = ""


class SetpointLock:
    """The vehicle side: which publisher's setpoints to apply."""

    def __init__(self, source_node: str) -> None:
        self.source_node = source_node
        self.locked: Endpoint | None = None
        self.publishers: tuple[Endpoint, ...] = ()

    def update(self, endpoints: Sequence[Endpoint]) -> str | None:
        """Take the graph's publishers; return a line to log when the lock is taken, lost or moved."""
        self.publishers = tuple(endpoints)
        gids = {e.gid for e in endpoints}
        previous = self.locked
        if previous is not None and previous.gid in gids:
            return None
        self.locked = next((e for e in endpoints if source_matches(self.source_node, e.node)), None)
        if self.locked is None:
            return None if previous is None else f"setpoint source {previous.node} gone: no setpoint is applied"
        if previous is None:
            return f"locked onto the setpoints of {self.locked.node} (gid {self.locked.gid.hex()})"
        return (f"setpoint source {previous.node} (gid {previous.gid.hex()}) gone: re-locked onto "
                f"{self.locked.node} (gid {self.locked.gid.hex()}), a restart")

    def admit(self, publisher_gid: bytes | None, matched_publishers: int) -> Admission:
        """A setpoint from ``publisher_gid`` (None: the middleware does not say), with
        ``matched_publishers`` writers matched to the subscription now."""
        locked, others = self.locked, [e for e in self.publishers if self.locked is None or e.gid != self.locked.gid]
        if locked is None:
            return Admission(False, names(self.publishers), f"no publisher of node {self.source_node!r}")
        if publisher_gid is not None:
            if publisher_gid == locked.gid:
                return Admission(True)
            sender = [e for e in self.publishers if e.gid == publisher_gid]
            return Admission(False, names(sender) if sender else f"gid {publisher_gid.hex()}",
                             f"not from {locked.node}")
        if others or matched_publishers > 1:
            foreign = names(others) if others else "a publisher matched but not yet listed"
            return Admission(False, foreign, f"{locked.node} is not the only publisher: a setpoint cannot be "
                                             "attributed")
        return Admission(True)


# ---------------------------------------------------------------- the nodes' side (a GraphNode, duck-typed)
def publishers_on(node: Any, topic: str) -> list[Endpoint]:
    """The publishers the graph lists on ``topic`` (a resolved name)."""
    return [Endpoint(node_path(i.node_namespace, i.node_name), bytes(i.endpoint_gid))
            for i in node.get_publishers_info_by_topic(topic)]


def message_publisher_gid(info: Any) -> bytes | None:
    """The sender's GID in a message info (newer rclpy); None where rclpy does not give it (7.1.6)."""
    gid = info.get("publisher_gid") if isinstance(info, dict) else getattr(info, "publisher_gid", None)
    if gid is None:
        return None
    data: Any = gid.get("data", gid) if isinstance(gid, dict) else getattr(gid, "data", gid)
    return bytes(data)


class SolePublisherWatch:
    """The EMS: at start and every SOLE_PUBLISHER_CHECK_PERIOD_S, is its setpoint publisher the only
    one on its (resolved, maybe remapped) topic? Another is a fault: /diagnostics ERROR naming it, an
    error in the log (throttled), counted as ``foreign_setpoint_publishers``; cleared when it goes."""

    KEY = "setpoint publishers"

    def __init__(self, node: Any, topic: str, own_gid: bytes) -> None:
        self.node, self.topic, self.own_gid = node, topic, own_gid
        self.check = SolePublisherCheck()
        node.wall_timer(SOLE_PUBLISHER_CHECK_PERIOD_S, self.look)
        self.look()

    @classmethod
    def create(cls, node: Any, topic: str, create_publisher: Callable[[], T]) -> tuple[T, SolePublisherWatch]:
        """``create_publisher()`` (of ``topic``) and the watch over it. rclpy 7.1.6 does not tell a
        publisher's GID; the graph lists a local publisher as soon as it is made (rmw_fastrtps), so
        its GID is the one that is new among the endpoints of this node's path."""
        own, resolved = node_path(node.get_namespace(), node.get_name()), node.resolve_topic_name(topic)

        def gids() -> set[bytes]:
            return {e.gid for e in publishers_on(node, resolved) if e.node == own}

        before = gids()
        publisher = create_publisher()
        new = gids() - before
        if len(new) != 1:
            raise RuntimeError(f"cannot tell this node's publisher on {resolved} in the graph ({len(new)} new)")
        return publisher, cls(node, resolved, new.pop())

    def look(self) -> None:
        was = self.check.foreign
        new, fault = self.check.check(publishers_on(self.node, self.topic), self.own_gid)
        if new:
            self.node.count("foreign_setpoint_publishers", len(new))
        self.node.set_fault(self.KEY, None if fault is None else f"{fault} on {self.topic}")
        if fault is not None:
            self.node.warn("setpoint publishers", f"{fault} on {self.topic}: the vehicle may take setpoints "
                                                  "that are not this EMS's", error=True)
        elif was:
            self.node.log.info(f"{names(was)} no longer publishes on {self.topic}: the only setpoint publisher again")


def sole_publisher(node: Any, topic: str, create_publisher: Callable[[], T]) -> T:
    """``create_publisher()``, watched by a SolePublisherWatch (not in a headless graph: nodes fed in
    one process from a bag, beside other such graphs in the domain)."""
    if getattr(node, "headless", False):
        return create_publisher()
    return SolePublisherWatch.create(node, topic, create_publisher)[0]


class GuardedSetpoints:
    """plant_sim (the vehicle side): a setpoint reaches ``handler`` only from the locked source
    (SetpointLock, the graph looked at on each message); the rest is counted (``setpoints_ignored``),
    its sender kept for /diagnostics and warned about (throttled). Deadline misses of the requested
    QoS are counted (``setpoint_deadline_missed``)."""

    def __init__(self, node: Any, source_node: str, handler: Callable[[Any], None]) -> None:
        self.node, self.handler = node, handler
        self.lock = SetpointLock(source_node)
        self.last_foreign = "none"
        self.subscription: Any = None

    def subscribe(self, cls: Any, topic: str, qos: Any) -> Any:
        self.subscription = self.node.subscribe(cls, topic, self.on_msg, qos, on_deadline=self.on_deadline,
                                                with_info=True)
        return self.subscription

    def on_msg(self, msg: Any, info: Any) -> None:
        moved = self.lock.update(publishers_on(self.node, self.subscription.topic_name))
        if moved is not None:
            self.node.log.info(moved)
        verdict = self.lock.admit(message_publisher_gid(info), self.subscription.get_publisher_count())
        if verdict.accept:
            self.handler(msg)
            return
        self.node.count("setpoints_ignored")
        self.last_foreign = verdict.foreign
        self.node.warn("setpoint source", f"ignoring a setpoint on {self.subscription.topic_name} from "
                                          f"{verdict.foreign}: {verdict.reason}")

    def on_deadline(self, info: Any) -> None:
        self.node.count("setpoint_deadline_missed", int(getattr(info, "total_count_change", 1)) or 1)

    def diagnostic_values(self) -> dict[str, object]:
        locked = self.lock.locked
        return {"setpoint_source": "none" if locked is None else f"{locked.node} (gid {locked.gid.hex()})",
                "setpoint_foreign_publisher": self.last_foreign}
