"""bag_player as a real process: what it publishes, recorded again by bag_recorder, is
the selected part of the bag byte for byte, in order, never ahead of the chosen rate,
with a monotonic /clock spanning the window."""

from __future__ import annotations

import re
import signal
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from bag_samples import NS, write_input_bag
from helpers import Proc

from tracked_ems.bags.reader import BagReader
from tracked_ems.ros.topics import REQUIRED_INPUT_TOPICS, TOPIC_CLOCK

pytestmark = [pytest.mark.integration, pytest.mark.replay]

pytest.importorskip("rclpy")
pytest.importorskip("tracked_ems_msgs.msg", reason="tracked_ems_msgs not built (run scripts/setup.sh)")

RATE = 20.0
# The recorder and the player start together (their imports overlap, ~2 s saved a test): the player
# plays once the recorder subscribes to what it plays and every subscription is matched.
AFTER_THE_RECORDER = ("-p", "wait_for_nodes:=[bag_recorder]", "-p", "wait_for_subscribers_s:=60.0")


@pytest.fixture(scope="module")
def source_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("play") / "inputs"
    write_input_bag(path, duration_s=10.0)
    return path


def same_payload(received: bytes, sent: bytes) -> bool:
    """Equal CDR; DDS may pad the serialized payload to a multiple of 4 bytes."""
    extra = received[len(sent) :]
    return received[: len(sent)] == sent and len(extra) < 4 and not any(extra)


def play_and_record(
    start_proc: Callable[..., Proc], bag: Path, out: Path, topics: tuple[str, ...] | None, *player_params: str
) -> Proc:
    """Play ``topics`` (None: the player's default) into a recorder of those topics + /clock."""
    record = [TOPIC_CLOCK, *(topics or REQUIRED_INPUT_TOPICS)]  # /clock subscribed first, before the waited-for ones
    rec = start_proc(
        ["-m", "tracked_ems.ros.nodes.bag_recorder_node", "--ros-args", "-p", f"output:={out}",
         "-p", f"topics:=[{','.join(record)}]"],
        python=True, name="recorder",
    )  # fmt: skip
    chosen = ["-p", f"topics:=[{','.join(topics)}]"] if topics else []
    player = start_proc(
        ["-m", "tracked_ems.ros.nodes.bag_player_node", "--ros-args", "-p", f"bag:={bag}", *chosen,
         *AFTER_THE_RECORDER, *player_params],
        python=True, name="player",
    )  # fmt: skip
    assert player.wait(timeout_s=90) == 0, player.tail()
    assert "starting without subscribers" not in player.output(), player.tail()
    rec.wait_for_output(r"recording to", timeout_s=30)
    rec.send_signal(signal.SIGINT)
    assert rec.wait(timeout_s=30) == 0, rec.tail()
    return player


def test_plays_every_input_message_at_the_rate(
    start_proc: Callable[..., Proc], source_bag: Path, tmp_path: Path
) -> None:
    out = tmp_path / "replayed"
    player = play_and_record(start_proc, source_bag, out, None, "-p", f"rate:={RATE}")  # default: the inputs
    assert re.search(r"played 410 messages", player.output()), player.tail()

    original = BagReader(source_bag)
    replayed = BagReader(out)
    for topic in REQUIRED_INPUT_TOPICS:
        sent = [m.data for m in original.raw_messages([topic])]
        got = [m.data for m in replayed.raw_messages([topic])]
        assert len(got) == len(sent), f"{topic}: {len(got)} of {len(sent)} messages"
        changed = [k for k, (g, e) in enumerate(zip(got, sent)) if not same_payload(g, e)]
        assert not changed, f"{topic}: messages {changed[:5]}... changed or reordered"

    # Never ahead of the rate: the last message went out no earlier than its due time.
    timing = re.search(r"([\d.]+) s of bag in ([\d.]+) s wall", player.output())
    assert timing, player.tail()
    assert float(timing[2]) >= float(timing[1]) / RATE * 0.999

    clock = [msg.clock.sec * NS + msg.clock.nanosec for _, _, msg in replayed.messages([TOPIC_CLOCK])]
    assert clock == sorted(set(clock)), "/clock must increase"
    assert clock[0] >= original.start_ns and clock[-1] == original.end_ns
    times = {m.time_ns for m in original.raw_messages(list(REQUIRED_INPUT_TOPICS))}
    # /clock steps to each message's time before sending it; its writer keeps the last sample only
    # (depth 1, as rclpy's reader), so a recorder that falls behind on a loaded machine may miss one
    missed = times - set(clock)
    assert len(missed) <= 0.01 * len(times), sorted(missed)


def test_topic_selection_and_window(
    start_proc: Callable[..., Proc], source_bag: Path, tmp_path: Path
) -> None:
    out = tmp_path / "window"
    params = ["-p", "rate:=50.0", "-p", "start_offset_s:=2.0", "-p", "end_offset_s:=4.0"]
    play_and_record(start_proc, source_bag, out, ("/vehicle/battery",), *params)
    replayed = BagReader(out)
    assert set(replayed.topics) == {"/vehicle/battery", TOPIC_CLOCK}
    stamps = [
        m.header.stamp.sec * NS + m.header.stamp.nanosec
        for _, _, m in replayed.messages(["/vehicle/battery"])
    ]
    assert stamps == [7 * NS + k * NS // 10 for k in range(20)]


@pytest.mark.parametrize("keep_spacing", [True, False])
def test_a_stalled_player_keeps_the_spacing_or_catches_up(
    start_proc: Callable[..., Proc], source_bag: Path, tmp_path: Path, keep_spacing: bool
) -> None:
    """The player stopped (SIGSTOP) for 0.6 s mid-window: by default the odometry after the
    stall goes out 50 ms apart as recorded; with keep_spacing false it catches up in a burst."""
    out = tmp_path / "stalled"
    rec = start_proc(
        ["-m", "tracked_ems.ros.nodes.bag_recorder_node", "--ros-args", "-p", f"output:={out}",
         "-p", "topics:=[/vehicle/odom]"],
        python=True, name="recorder",
    )  # fmt: skip
    player = start_proc(
        ["-m", "tracked_ems.ros.nodes.bag_player_node", "--ros-args", "-p", f"bag:={source_bag}",
         "-p", "topics:=[/vehicle/odom]", "-p", "end_offset_s:=2.0", "-p", "clock:=false",
         "-p", f"keep_spacing:={str(keep_spacing).lower()}", *AFTER_THE_RECORDER],
        python=True, name="player",
    )  # fmt: skip
    player.wait_for_output(r"playing 2.000 s of bag", timeout_s=90)
    assert "starting without subscribers" not in player.output(), player.tail()
    time.sleep(0.5)  # the stall half a second in: 1.5 s of odometry after it
    player.send_signal(signal.SIGSTOP)
    time.sleep(0.6)
    player.send_signal(signal.SIGCONT)
    assert player.wait(timeout_s=30) == 0, player.tail()
    rec.send_signal(signal.SIGINT)
    assert rec.wait(timeout_s=30) == 0, rec.tail()

    received = np.array([m.time_ns for m in BagReader(out).raw_messages(["/vehicle/odom"])]) / NS
    assert received.size == 40, received.size
    gaps = np.diff(received)
    stall = int(np.argmax(gaps))
    assert gaps[stall] > 0.4  # the stall is in the recording
    # the 5 messages after it: 0.2 s as recorded, or a few ms in a catch-up burst (receive times
    # jitter by some 10 ms on a loaded machine, so no single gap is checked)
    after_s = received[stall + 6] - received[stall + 1]
    if keep_spacing:
        assert after_s > 0.15, f"a burst after the stall: 5 messages in {after_s * 1e3:.1f} ms"
    else:
        assert after_s < 0.05, f"no catch-up burst after the stall: 5 messages in {after_s * 1e3:.1f} ms"


def test_bad_bag_exits_2_with_one_line(start_proc: Callable[..., Proc], tmp_path: Path) -> None:
    junk = tmp_path / "junk.mcap"
    junk.write_text("not a bag\n")
    player = start_proc(
        ["-m", "tracked_ems.ros.nodes.bag_player_node", "--ros-args", "-p", f"bag:={junk}"], python=True
    )
    assert player.wait(timeout_s=30) == 2
    lines = [line for line in player.output().splitlines() if "error" in line]
    assert lines == [f"error: {junk}: not an MCAP file (starts with b'not a ba')"]  # run_node's one line
