"""tracked_ems.bags.topics (rclpy-free, for the bag tools) names the same topics and types as
the node graph (tracked_ems.nodes.common and the messages the nodes use)."""

from __future__ import annotations

import pytest

from tracked_ems.bags import topics
from tracked_ems.bags.typestore import typestore

pytestmark = pytest.mark.replay


def test_names_equal_the_graphs() -> None:
    common = pytest.importorskip("tracked_ems.nodes.common")
    graph = {getattr(common, name) for name in dir(common) if name.startswith("TOPIC_")}
    assert set(topics.GRAPH_TOPICS) == graph


def test_types_are_known_and_importable() -> None:
    pytest.importorskip("tracked_ems_msgs.msg")
    for topic, msgtype in topics.GRAPH_TOPICS.items():
        assert msgtype in typestore().fielddefs, topic
        assert topics.message_class(msgtype).__name__ == msgtype.rsplit("/", 1)[1]


def test_input_topic_sets() -> None:
    assert set(topics.REQUIRED_INPUT_TOPICS) | topics.OPTIONAL_INPUT_TOPICS == set(topics.INPUT_TOPICS)
    assert topics.SETPOINT_TOPIC not in topics.INPUT_TOPICS
    assert set(topics.INPUT_TOPICS) <= set(topics.GRAPH_TOPICS)
