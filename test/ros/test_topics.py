"""tracked_ems.ros.topics: every graph topic has a known, importable type and a QoS; the input
sets are consistent."""

from __future__ import annotations

import pytest

from tracked_ems.bags.typestore import typestore
from tracked_ems.ros import topics


def test_every_topic_constant_is_a_graph_topic() -> None:
    names = {getattr(topics, name) for name in dir(topics) if name.startswith("TOPIC_")}
    assert set(topics.GRAPH) == names


def test_types_are_known_and_importable() -> None:
    pytest.importorskip("tracked_ems_msgs.msg")
    for topic, msgtype in topics.GRAPH_TOPICS.items():
        assert msgtype in typestore().fielddefs, topic
        assert topics.message_class(msgtype).__name__ == msgtype.rsplit("/", 1)[1]


def test_input_topic_sets() -> None:
    assert set(topics.REQUIRED_INPUT_TOPICS) | topics.OPTIONAL_INPUT_TOPICS == set(topics.INPUT_TOPICS)
    assert topics.TOPIC_SETPOINT not in topics.INPUT_TOPICS
    assert set(topics.INPUT_TOPICS) <= set(topics.GRAPH_TOPICS)
    assert {topics.TOPIC_PATH, topics.TOPIC_SPEED_LIMITS, topics.TOPIC_ROUTE, topics.TOPIC_ROUTE_SPEED_LIMITS,
            topics.TOPIC_CHARGE_PLAN} == topics.LATCHED_TOPICS


def test_the_charge_plan_carries_a_liveliness_lease() -> None:
    """A killed energy planner stays discovered for ~20 s; its lease tells the EMS within 1 s."""
    from rclpy.qos import LivelinessPolicy

    qos = topics.qos_of(topics.TOPIC_CHARGE_PLAN)
    assert qos.liveliness == LivelinessPolicy.AUTOMATIC
    assert qos.liveliness_lease_duration.nanoseconds == int(topics.CHARGE_PLAN_LEASE_S * 1e9)


def test_the_setpoint_offers_a_deadline_and_a_lease_of_the_control_period() -> None:
    from rclpy.qos import LivelinessPolicy

    qos = topics.qos_setpoint(0.5)
    assert qos.deadline.nanoseconds == int(topics.SETPOINT_DEADLINE_PERIODS * 0.5e9)
    assert qos.liveliness == LivelinessPolicy.AUTOMATIC
    assert qos.liveliness_lease_duration.nanoseconds == int(topics.SETPOINT_LEASE_PERIODS * 0.5e9)
    assert topics.qos_of(topics.TOPIC_SETPOINT) == topics.qos_setpoint(topics.DEFAULT_CONTROL_PERIOD_S)


def test_every_setpoint_reader_matches_the_offered_deadline() -> None:
    """A reader asking no deadline (recorder, listeners, replay probes) or the same one (plant_sim) matches;
    one asking a shorter deadline than offered does not (DDS requested/offered). rcl only warns about a
    reader's system-default liveliness (Fast DDS's default is automatic, infinite lease: it matches, as
    the integration tests' listeners show)."""
    from rclpy.qos import QoSCompatibility, QoSProfile, ReliabilityPolicy, qos_check_compatible

    offered = topics.qos_setpoint(1.0)
    readers = [topics.QOS_COMMAND, topics.qos_setpoint(1.0), topics.qos_setpoint(2.0),
               QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE), topics.qos_profile(1000)]
    for reader in readers:
        result, reason = qos_check_compatible(offered, reader)
        assert result == QoSCompatibility.OK or (result == QoSCompatibility.WARNING and reason.count(";") == 1
                                                 and "liveliness is automatic" in reason), reason
    assert qos_check_compatible(offered, topics.qos_setpoint(0.5))[0] == QoSCompatibility.ERROR
