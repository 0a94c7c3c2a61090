"""The shipped SROS2 policy (config/sros2/policy.xml) is the one made from ros/topics.py."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from tracked_ems.ros import sros2, topics

SHIPPED = Path(__file__).resolve().parents[2] / "config" / "sros2" / "policy.xml"


def allowed(policy: ET.Element, node: str, kind: str) -> set[str]:
    profile = policy.find(f"./contexts/context[@path='{sros2.enclave(node)}']/profiles/profile")
    assert profile is not None, node
    return {t.text or "" for group in profile.findall("topics") if group.get(kind) == "ALLOW" for t in group}


def test_the_shipped_policy_is_the_generated_one() -> None:
    assert SHIPPED.read_text(encoding="utf-8") == sros2.policy_xml(), \
        "stale: python -m tracked_ems.ros.sros2 > config/sros2/policy.xml"


def test_only_the_ems_may_publish_the_setpoint_and_every_topic_has_its_readers() -> None:
    policy = ET.fromstring(sros2.policy_xml())
    assert policy.get("version") == sros2.POLICY_VERSION
    publishers = {node for node in topics.NODE_TOPICS if topics.TOPIC_SETPOINT in allowed(policy, node, "publish")}
    assert publishers == {"ems"}
    for node in topics.NODE_TOPICS:
        assert {sros2.ROSOUT, topics.TOPIC_DIAGNOSTICS} <= allowed(policy, node, "publish"), node
        assert topics.TOPIC_CLOCK in allowed(policy, node, "subscribe"), node
    published = set().union(*(allowed(policy, node, "publish") for node in topics.NODE_TOPICS))
    assert set(topics.GRAPH) <= published, set(topics.GRAPH) - published
    assert set(topics.GRAPH) <= allowed(policy, "bag_recorder", "subscribe")


def test_a_node_gets_only_its_topics() -> None:
    policy = ET.fromstring(sros2.policy_xml({"n": (("/a",), ("/b",))}))
    assert allowed(policy, "n", "publish") == {"/a", *sros2.EVERY_NODE_PUBLISHES, "/n/transition_event"}
    assert allowed(policy, "n", "subscribe") == {"/b", *sros2.EVERY_NODE_SUBSCRIBES}
