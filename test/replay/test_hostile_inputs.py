"""Issue 15, defects 1 and 2, end to end through the EMS node code (headless replay of a bag written
with the project's bag writer from the reference recording): an absurd genset speed, an infinite
battery current, an SOC no battery makes and a far-future odometry stamp are refused on their own;
every setpoint stays inside the envelope and the EMS keeps deciding every period after them."""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("tracked_ems_msgs.msg", reason="tracked_ems_msgs not built (run scripts/setup.sh)")

from tracked_ems.bags.messages import serialize  # noqa: E402
from tracked_ems.bags.reader import BagReader  # noqa: E402
from tracked_ems.bags.recorder import BagWriter  # noqa: E402
from tracked_ems.ems.envelope import POWER_TOLERANCE_W, TORQUE_TOLERANCE_NM, SetpointEnvelope  # noqa: E402
from tracked_ems.model.powertrain import load_powertrain  # noqa: E402
from tracked_ems.replay.offline import replay_bag  # noqa: E402
from tracked_ems.ros import topics  # noqa: E402

pytestmark = pytest.mark.replay

BAG = Path(__file__).resolve().parents[2] / "bags" / "default_300s"
NS = 1_000_000_000
SPAN_S = 60.0


def hostile_bag(out: Path) -> dict[str, int]:
    """The reference bag's first minute of inputs, plus one poisoned message of each kind."""
    reader = BagReader(BAG)
    t0 = reader.start_ns
    injected: dict[str, int] = {}
    with BagWriter(out) as bag:
        for topic in topics.INPUT_TOPICS:
            if topic in reader.topics:
                bag.add_topic(topic, reader.topics[topic].msgtype)
        for topic, time_ns, msg in reader.messages(list(t for t in topics.INPUT_TOPICS if t in reader.topics),
                                                    t0, t0 + int(SPAN_S * NS)):
            bag.write(topic, time_ns, serialize(msg))
            at_s = (time_ns - t0) / NS
            bad = poisoned(topic, msg, at_s)
            if bad is not None:
                bag.write(topic, time_ns + 1, serialize(bad))
                injected[topic] = injected.get(topic, 0) + 1
    return injected


def poisoned(topic: str, msg: Any, at_s: float) -> Any | None:
    """One hostile copy of ``msg`` at a few chosen instants (None elsewhere)."""
    bad = copy.deepcopy(msg)
    if topic == topics.TOPIC_GENSET_STATE and 19.5 <= at_s < 20.5:
        bad.engine_speed_rpm = 1e300
    elif topic == topics.TOPIC_BATTERY and 24.5 <= at_s < 25.5:
        bad.current = math.inf
    elif topic == topics.TOPIC_BATTERY and 27.5 <= at_s < 28.5:
        bad.percentage = 0.05  # from ~0.7 in one step: no battery does that
    elif topic == topics.TOPIC_ODOM and 29.5 <= at_s < 30.5:
        bad.header.stamp.sec += 10**9  # 30 years ahead
        bad.twist.twist.linear.x = 500.0
    else:
        return None
    return bad


def assert_inside(envelope: SetpointEnvelope, setpoints: dict[str, list[Any]]) -> None:
    last = None
    for speed, torque, power in zip(setpoints["engine_speed_rpm"], setpoints["generator_torque_nm"],
                                    setpoints["genset_power_w"]):
        assert math.isfinite(speed) and math.isfinite(torque) and math.isfinite(power)
        assert envelope.speed_min_rpm - 1e-6 <= speed <= envelope.speed_max_rpm + 1e-6
        if last is not None:
            assert abs(speed - last) <= envelope.rate_rpm_per_s * 1.0 + 1e-6
        assert -TORQUE_TOLERANCE_NM <= torque <= envelope.torque_max_nm(speed, last) + TORQUE_TOLERANCE_NM
        assert -POWER_TOLERANCE_W <= power <= envelope.power_max_w + POWER_TOLERANCE_W
        last = speed


def test_poisoned_inputs_are_refused_alone_and_setpoints_stay_inside(tmp_path: Path) -> None:
    injected = hostile_bag(tmp_path / "hostile")
    assert set(injected) == {topics.TOPIC_GENSET_STATE, topics.TOPIC_BATTERY, topics.TOPIC_ODOM}
    result = replay_bag(tmp_path / "hostile").to_json()
    setpoints = result["setpoints"]
    assert_inside(SetpointEnvelope(load_powertrain().genset), setpoints)
    # one decision per period all the way: the far-future stamp did not become the reference
    stamps = setpoints["t_s"]
    assert len(stamps) >= SPAN_S - 2 and stamps[-1] - stamps[0] >= SPAN_S - 3
    assert max(b - a for a, b in zip(stamps, stamps[1:])) <= 1.0 + 1e-6
    assert result["metrics"]["modes"].get("mpc", 0) >= len(stamps) - 3
    warned = " ".join(result["node_warnings"])
    assert "/vehicle/genset_state" in warned and "/vehicle/battery" in warned and "/vehicle/odom" in warned


def test_a_stream_refused_for_long_is_an_error_in_diagnostics() -> None:
    """Also: the headless graph turns discovery off for its own context only (the session's child
    processes, and a user's, still need LOCALHOST discovery after it)."""
    import os

    from diagnostic_msgs.msg import DiagnosticStatus

    from tracked_ems.replay.headless import HeadlessGraph
    from tracked_ems.ros import convert

    discovery = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE")
    with HeadlessGraph(["-p", "ems:stamps.reanchor_after:=1000"]) as graph:
        assert os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") == discovery
        ems = next(node for node in graph.nodes if node.get_name() == "ems")
        graph.feed(topics.TOPIC_ODOM, convert.odom_msg(100.0, 0.0, 0.0, 0.0, 1.0, 0.0, "map", "base_link"),
                   100 * NS)
        for k in range(1, 12):  # a clock going on while every stamp is one the stream already passed
            graph.feed(topics.TOPIC_ODOM, convert.odom_msg(50.0 - k, 0.0, 0.0, 0.0, 1.0, 0.0, "map", "base_link"),
                       (100 + k) * NS)
        ems._publish_diagnostics()
        status = graph.outputs[topics.TOPIC_DIAGNOSTICS][-1].status[0]
        assert status.level == DiagnosticStatus.ERROR and "/vehicle/odom" in status.message
        graph.feed(topics.TOPIC_ODOM, convert.odom_msg(112.0, 0.0, 0.0, 0.0, 1.0, 0.0, "map", "base_link"),
                   112 * NS)
        ems._publish_diagnostics()
        assert graph.outputs[topics.TOPIC_DIAGNOSTICS][-1].status[0].level != DiagnosticStatus.ERROR
    assert os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") == discovery
