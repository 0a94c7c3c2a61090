"""tracked_ems.bags.player: the playback window, rate arithmetic, QoS choice and wall-time pacing."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from bag_samples import NS, battery, genset_state, odom, path_msg, write_bag, write_input_bag
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

from tracked_ems.bags.player import Pacer, Playback, PlaybackOptions, TopicQos, header_stamp_ns
from tracked_ems.bags.reader import BagReader
from tracked_ems.ros.topics import INPUT_TOPICS, OPTIONAL_INPUT_TOPICS, REQUIRED_INPUT_TOPICS

pytestmark = pytest.mark.replay


def options(**kwargs: Any) -> PlaybackOptions:
    """As the player node plays by default: the graph's inputs, the speed limits only when present."""
    return PlaybackOptions(**{"topics": INPUT_TOPICS, "optional_topics": OPTIONAL_INPUT_TOPICS, **kwargs})


@pytest.fixture(scope="module")
def reader(tmp_path_factory: pytest.TempPathFactory) -> BagReader:
    path = tmp_path_factory.mktemp("player") / "inputs"
    write_input_bag(path, duration_s=10.0)  # t = 5.0 .. 14.95 s
    return BagReader(path)


def test_whole_bag_at_rate_10(reader: BagReader) -> None:
    pb = Playback(reader, options(rate=10.0))
    assert pb.start_ns == 5 * NS and pb.end_ns == reader.end_ns + 1
    assert pb.due_s(5 * NS) == 0.0
    assert pb.due_s(7 * NS) == pytest.approx(0.2)  # 2 s of bag at x10
    assert pb.bag_time_ns(0.2) == 7 * NS
    assert pb.bag_time_ns(-1.0) == pb.start_ns and pb.bag_time_ns(1e6) == pb.end_ns
    msgs = list(pb.messages())
    assert {m.topic for m in msgs} == set(REQUIRED_INPUT_TOPICS)  # the recorded setpoints are not played
    assert len(msgs) == 200 + 100 + 100 + 10
    assert [m.time_ns for m in msgs] == sorted(m.time_ns for m in msgs)


def test_window_and_topic_selection(reader: BagReader) -> None:
    pb = Playback(reader, options(topics=("/vehicle/battery",), start_offset_s=2.0, end_offset_s=3.0, rate=0.5))
    times = [m.time_ns for m in pb.messages()]
    assert times == [7 * NS + k * NS // 10 for k in range(10)]
    assert pb.duration_s == pytest.approx(1.0)
    assert pb.due_s(8 * NS) == pytest.approx(2.0)  # 1 s of bag at x0.5
    assert pb.types == {"/vehicle/battery": "sensor_msgs/msg/BatteryState"}


def test_end_past_the_bag_is_clamped(reader: BagReader) -> None:
    pb = Playback(reader, options(start_offset_s=9.0, end_offset_s=100.0))
    assert pb.end_ns == reader.end_ns + 1
    assert min(m.time_ns for m in pb.messages()) >= 14 * NS


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"rate": 0.0}, "playback rate must be > 0"),
        ({"rate": float("nan")}, "playback rate must be > 0"),
        ({"start_offset_s": -1.0}, "start offset must be >= 0 s"),
        ({"start_offset_s": 3.0, "end_offset_s": 2.0}, "must be after the start offset"),
        ({"topics": ()}, "no topics to play"),
    ],
)
def test_bad_options(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        options(**kwargs)


def test_bad_window_and_topics(reader: BagReader, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"start offset 50.0 s is past the bag's end \(9.950 s\)"):
        Playback(reader, options(start_offset_s=50.0))
    with pytest.raises(ValueError, match="no topic /nope in the bag"):
        Playback(reader, options(topics=("/nope",)))


def qos(reliability: QosReliability, durability: QosDurability) -> Qos:
    t = QosTime(0, 0)
    return Qos(QosHistory.KEEP_LAST, 1, reliability, durability, t, t, QosLiveliness.AUTOMATIC, t, False)


def test_topic_qos_follows_the_recorded_publishers() -> None:
    # Nothing recorded: the caller's fallback (the graph's QoS for its topics), else latched-compatible.
    graph = TopicQos(reliable=True, transient_local=False)
    assert TopicQos.from_recorded([], graph) == graph
    assert TopicQos.from_recorded([]) == TopicQos(reliable=True, transient_local=True)
    latched = qos(QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL)
    volatile = qos(QosReliability.RELIABLE, QosDurability.VOLATILE)
    lossy = qos(QosReliability.BEST_EFFORT, QosDurability.VOLATILE)
    assert TopicQos.from_recorded([latched], graph) == TopicQos(reliable=True, transient_local=True)
    assert TopicQos.from_recorded([latched, volatile], graph) == TopicQos(reliable=True, transient_local=False)
    assert TopicQos.from_recorded([lossy], graph) == TopicQos(reliable=False, transient_local=False)


def test_fallback_qos_applies_to_topics_without_recorded_qos(reader: BagReader) -> None:
    """The test bag records no QoS: each played topic offers the caller's fallback or latched-compatible."""
    volatile = TopicQos(reliable=True, transient_local=False)
    pb = Playback(reader, options(), fallback_qos={"/vehicle/odom": volatile})
    assert pb.qos["/vehicle/odom"] == volatile
    assert pb.qos["/vehicle/battery"] == TopicQos(reliable=True, transient_local=True)


def test_schedule_plays_a_message_not_before_its_stamp(tmp_path: Path) -> None:
    """The plant sends the next step's path (stamp 6 s) during step 5: it is played at 6 s,
    after the odometry of 5 s and before the odometry of 6 s it belongs to."""
    msgs = [
        ("/vehicle/odom", 5 * NS, odom(5 * NS, 1.0, 0.0)),
        ("/planning/local_path", 5 * NS + 10, path_msg(6 * NS)),
        ("/vehicle/battery", 5 * NS + 20, battery(5 * NS, 0.5)),
        ("/vehicle/genset_state", 5 * NS + 20, genset_state(5 * NS, 1500.0)),
        ("/vehicle/odom", 6 * NS, odom(6 * NS, 1.0, 1.0)),
        ("/vehicle/battery", 6 * NS, battery(6 * NS, 0.5)),
        ("/vehicle/genset_state", 6 * NS, genset_state(6 * NS, 1500.0)),
    ]
    write_bag(tmp_path / "b", msgs)
    pb = Playback(BagReader(tmp_path / "b"), options())
    order = [(m.topic, play) for play, m in pb.schedule()]
    assert order == [
        ("/vehicle/odom", 5 * NS),
        ("/vehicle/battery", 5 * NS + 20),
        ("/vehicle/genset_state", 5 * NS + 20),
        ("/planning/local_path", 6 * NS),
        ("/vehicle/odom", 6 * NS),
        ("/vehicle/battery", 6 * NS),
        ("/vehicle/genset_state", 6 * NS),
    ]
    assert (
        header_stamp_ns(b"\x00\x01\x00\x00" + (7).to_bytes(4, "little") + (9).to_bytes(4, "little"))
        == 7 * NS + 9
    )
    assert header_stamp_ns(b"\x00\x01") is None


@pytest.mark.parametrize("keep_spacing", [True, False])
def test_pacer_after_a_stall_keeps_the_spacing_or_catches_up(reader: BagReader, keep_spacing: bool) -> None:
    """Odometry every 50 ms at x1; the player wakes 0.5 s late for the second message."""
    pacer = Pacer(Playback(reader, options(topics=("/vehicle/odom",))), keep_spacing, clock_period_s=None)
    pacer.start(100.0)
    first = pacer.take_due(100.0)
    assert first is not None and first[0] == 5 * NS
    assert pacer.take_due(100.01) is None and pacer.wake_in_s(100.01) == pytest.approx(0.04)
    assert pacer.take_due(100.55) is not None  # the late one goes out at once
    assert pacer.worst_late_s == pytest.approx(0.5)
    third = pacer.take_due(100.55)
    if keep_spacing:  # 50 ms after the late one, as recorded
        assert third is None and pacer.wake_in_s(100.55) == pytest.approx(0.05)
    else:  # due 0.45 s ago: a catch-up burst
        assert third is not None and third[0] == 5 * NS + 2 * NS // 20


def test_pacer_ticks_the_clock_while_waiting_and_ends(reader: BagReader) -> None:
    pb = Playback(reader, options(topics=("/vehicle/battery",), rate=2.0))  # battery every 0.1 s of bag
    pacer = Pacer(pb, keep_spacing=True, clock_period_s=0.01)
    pacer.start(0.0)
    assert pacer.take_due(0.0) is not None
    assert pacer.clock_tick(0.002) == pb.bag_time_ns(0.002) == 5 * NS + 4_000_000
    assert pacer.clock_tick(0.005) is None  # next tick at 0.012 s
    assert pacer.wake_in_s(0.005) == pytest.approx(0.007)
    assert pacer.wake_in_s(0.049) == 0.0  # the tick of 0.012 s is overdue
    assert pacer.clock_tick(0.049) == 5 * NS + 98_000_000
    assert pacer.wake_in_s(0.049) == pytest.approx(0.001)  # the next message (0.05 s wall at x2) first
    now_s, taken = 0.049, 1
    while not pacer.done:  # keep_spacing: each message at least 0.05 s wall after the one before
        now_s += pacer.wake_in_s(now_s)
        taken += pacer.take_due(now_s) is not None
        pacer.clock_tick(now_s)
    assert taken == 100 and now_s == pytest.approx(99 * 0.05) and pacer.wake_in_s(now_s) == 0.0
