"""The guarded setpoint path's decisions on plain data (tracked_ems.ros.setpoint_guard), no DDS."""

from __future__ import annotations

import pytest

from tracked_ems.ros.setpoint_guard import (
    Endpoint,
    SetpointLock,
    SolePublisherCheck,
    message_publisher_gid,
    node_path,
    source_matches,
)

EMS = Endpoint("/ems", b"\x01" * 16)
EMS_AGAIN = Endpoint("/ems", b"\x02" * 16)  # a restarted EMS
INTRUDER = Endpoint("/intruder", b"\x03" * 16)
TWIN = Endpoint("/ems", b"\x04" * 16)  # a second node named ems


def test_node_path() -> None:
    assert node_path("/", "ems") == "/ems"
    assert node_path("/vehicle", "ems") == "/vehicle/ems"


@pytest.mark.parametrize(("source", "node", "match"), [
    ("ems", "/ems", True), ("ems", "/vehicle/ems", True), ("ems", "/emsx", False),
    ("/vehicle/ems", "/vehicle/ems", True), ("/vehicle/ems", "/ems", False)])
def test_source_matches(source: str, node: str, match: bool) -> None:
    assert source_matches(source, node) is match


def test_sole_publisher_check_names_the_other_and_clears() -> None:
    check = SolePublisherCheck()
    assert check.check([EMS], EMS.gid) == ([], None)
    new, fault = check.check([EMS, INTRUDER], EMS.gid)
    assert new == [INTRUDER] and fault is not None and "/intruder" in fault
    new, fault = check.check([EMS, INTRUDER], EMS.gid)
    assert new == [] and fault is not None  # still there: not new, still a fault
    assert check.check([EMS], EMS.gid) == ([], None)


def test_sole_publisher_check_catches_a_twin_of_the_same_name() -> None:
    new, fault = SolePublisherCheck().check([EMS, TWIN], EMS.gid)
    assert new == [TWIN] and fault is not None and "/ems" in fault


def test_lock_takes_the_source_and_admits_by_gid() -> None:
    lock = SetpointLock("ems")
    assert lock.update([INTRUDER, EMS]) is not None and lock.locked == EMS
    assert lock.admit(EMS.gid, 2).accept
    refused = lock.admit(INTRUDER.gid, 2)
    assert not refused.accept and refused.foreign == "/intruder"
    assert not lock.admit(TWIN.gid, 2).accept  # a second "ems" is not the locked one


def test_lock_without_message_gids_refuses_while_two_publish() -> None:
    """rclpy 7.1.6: no GID per message; a setpoint is admitted only while the EMS is the one publisher."""
    lock = SetpointLock("ems")
    lock.update([EMS])
    assert lock.admit(None, 1).accept
    lock.update([EMS, INTRUDER])
    refused = lock.admit(None, 2)
    assert not refused.accept and refused.foreign == "/intruder"
    lock.update([EMS])
    assert not lock.admit(None, 2).accept  # matched but not yet in the graph: refused too
    assert lock.admit(None, 1).accept


def test_lock_moves_to_a_restarted_ems_only_when_the_locked_one_is_gone() -> None:
    lock = SetpointLock("ems")
    lock.update([EMS])
    assert lock.update([EMS, EMS_AGAIN]) is None and lock.locked == EMS  # the old one still listed
    message = lock.update([EMS_AGAIN])
    assert lock.locked == EMS_AGAIN and message is not None and "re-locked" in message
    assert lock.admit(EMS_AGAIN.gid, 1).accept and not lock.admit(EMS.gid, 1).accept


def test_lock_with_no_source_refuses_everything() -> None:
    lock = SetpointLock("ems")
    assert lock.update([INTRUDER]) is None and lock.locked is None
    refused = lock.admit(None, 1)
    assert not refused.accept and refused.foreign == "/intruder"
    lock.update([EMS])
    assert lock.update([]) is not None and lock.locked is None  # the source gone: said
    assert not lock.admit(EMS.gid, 1).accept


def test_message_publisher_gid() -> None:
    assert message_publisher_gid({"source_timestamp": 1, "publication_sequence_number": 1}) is None  # rclpy 7.1.6
    assert message_publisher_gid({"publisher_gid": {"data": [1] * 16}}) == b"\x01" * 16
    assert message_publisher_gid({"publisher_gid": list(range(16))}) == bytes(range(16))


def test_the_ems_watch_on_a_remapped_topic_tells_its_own_publisher_by_gid() -> None:
    """In-process (no other process): the watch follows a remapped topic, knows its own endpoint among
    two of the same node, says ERROR while the second one is there and clears when it goes."""
    pytest.importorskip("tracked_ems_msgs.msg")
    import signal

    from tracked_ems.ros import topics
    from tracked_ems.ros.node import GraphNode, run_node
    from tracked_ems.ros.setpoint_guard import SolePublisherWatch
    from tracked_ems_msgs.msg import GensetSetpoint

    seen: dict[str, object] = {}

    class GuardedNode(GraphNode):
        def __init__(self) -> None:
            super().__init__("test_guarded_ems")
            make = lambda: self.create_publisher(GensetSetpoint, topics.TOPIC_SETPOINT, topics.QOS_SETPOINT)  # noqa: E731
            pub, watch = SolePublisherWatch.create(self, topics.TOPIC_SETPOINT, make)
            seen["topic"], seen["alone"] = watch.topic, dict(self.faults)
            twin = self.create_publisher(GensetSetpoint, "/vehicle/setpoint", topics.QOS_SETPOINT)
            watch.look()
            seen["twin"], seen["counted"] = dict(self.faults), self.counters.get("foreign_setpoint_publishers")
            self.destroy_publisher(twin)
            watch.look()
            seen["after"], seen["pub"] = dict(self.faults), pub.topic_name
            self.finished = True

    saved = {signum: signal.getsignal(signum) for signum in (signal.SIGINT, signal.SIGTERM)}
    try:
        assert run_node(GuardedNode, ["x", "--ros-args", "-r", f"{topics.TOPIC_SETPOINT}:=/vehicle/setpoint"]) == 0
    finally:
        for signum, handler in saved.items():
            signal.signal(signum, handler)
    assert seen["topic"] == seen["pub"] == "/vehicle/setpoint"
    assert seen["alone"] == {} and seen["after"] == {}
    fault = next(iter(seen["twin"].values()))  # type: ignore[attr-defined]
    assert "/test_guarded_ems" in fault and "/vehicle/setpoint" in fault and seen["counted"] == 1
