"""bag_recorder as a real process over DDS: zero message loss at >= 1 kHz aggregate,
and a readable bag however it is stopped.

The load duration is ``$TRACKED_EMS_BAG_LOAD_S`` seconds (default 5 s for the suite, 6000 messages;
the issue's 30 s run: ``TRACKED_EMS_BAG_LOAD_S=30 pytest test/replay -k zero_loss``).
"""

from __future__ import annotations

import os
import re
import signal
from collections.abc import Callable
from pathlib import Path

import pytest
from helpers import Proc, wait_for

from tracked_ems.bags.reader import BagReader
from tracked_ems.benchmarks.loadgen import load_topics, seq_of

pytestmark = [pytest.mark.integration, pytest.mark.replay]

pytest.importorskip("rclpy")
pytest.importorskip("tracked_ems_msgs.msg", reason="tracked_ems_msgs not built (run scripts/setup.sh)")

LOAD_S = float(os.environ.get("TRACKED_EMS_BAG_LOAD_S", "5"))
RATE_HZ = 1200.0
TOPICS = load_topics("/load")


def recorder_args(bag: Path, *extra: str) -> list[str]:
    topics = "[" + ",".join(TOPICS) + "]"
    return [
        "-m",
        "tracked_ems.ros.nodes.bag_recorder_node",
        "--ros-args",
        "-p",
        f"output:={bag}",
        "-p",
        f"topics:={topics}",
        *extra,
    ]


def loadgen_args(duration_s: float) -> list[str]:
    return ["-m", "tracked_ems.benchmarks.loadgen", "--rate-hz", str(RATE_HZ), "--duration-s", str(duration_s)]


def sequences(bag: Path) -> tuple[BagReader, dict[str, list[int]]]:
    reader = BagReader(bag)
    seqs: dict[str, list[int]] = {t: [] for t in reader.topics}
    for topic, _, msg in reader.messages():
        seqs[topic].append(seq_of(msg.header.frame_id))
    return reader, seqs


def test_zero_loss_at_1khz(start_proc: Callable[..., Proc], tmp_path: Path) -> None:
    bag = tmp_path / "load"
    rec = start_proc(recorder_args(bag), python=True, name="recorder")
    rec.wait_for_output(r"recording to", timeout_s=30)
    pub = start_proc(loadgen_args(LOAD_S), python=True, name="loadgen")
    assert pub.wait(timeout_s=LOAD_S + 60) == 0, pub.tail()
    match = re.search(r"published (\d+) per topic on (\d+) topics", pub.output())
    assert match, pub.tail()
    per_topic, n_topics = int(match[1]), int(match[2])
    assert per_topic * n_topics >= RATE_HZ * LOAD_S * 0.99

    rec.send_signal(signal.SIGINT)
    assert rec.wait(timeout_s=30) == 0, rec.tail()
    reader, seqs = sequences(bag)
    assert reader.truncation is None and (bag / "metadata.yaml").is_file()
    assert set(seqs) == set(TOPICS)
    for topic, got in seqs.items():
        assert got == list(range(per_topic)), f"{topic}: {len(got)} of {per_topic} messages, or out of order"
    assert re.search(rf"bag closed: .*{per_topic * n_topics} messages", rec.output())


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_stopped_mid_recording_leaves_a_finalised_bag(
    start_proc: Callable[..., Proc], tmp_path: Path, sig: int
) -> None:
    bag = tmp_path / "cut"
    rec = start_proc(recorder_args(bag), python=True, name="recorder")
    rec.wait_for_output(r"recording to", timeout_s=30)
    start_proc(loadgen_args(60.0), python=True, name="loadgen")
    mcap = bag / "cut.mcap"
    wait_for(lambda: mcap.is_file() and mcap.stat().st_size > 200_000, 30, what="the first flushed chunks")
    rec.send_signal(sig)
    assert rec.wait(timeout_s=30) == 0, rec.tail()
    reader, seqs = sequences(bag)
    assert reader.truncation is None and (bag / "metadata.yaml").is_file()
    assert reader.message_count > 0
    for topic, got in seqs.items():
        assert got == list(range(len(got))), f"{topic}: gap or reordering"


def test_killed_recorder_leaves_its_flushed_prefix(start_proc: Callable[..., Proc], tmp_path: Path) -> None:
    """SIGKILL cannot be caught: the chunks flushed every flush_period_s are still read."""
    bag = tmp_path / "killed"
    rec = start_proc(recorder_args(bag, "-p", "flush_period_s:=0.2"), python=True, name="recorder")
    rec.wait_for_output(r"recording to", timeout_s=30)
    start_proc(loadgen_args(60.0), python=True, name="loadgen")
    mcap = bag / "killed.mcap"
    wait_for(lambda: mcap.is_file() and mcap.stat().st_size > 200_000, 30, what="the first flushed chunks")
    rec.send_signal(signal.SIGKILL)
    rec.wait(timeout_s=10)
    reader, seqs = sequences(bag)
    assert not (bag / "metadata.yaml").exists()
    assert reader.truncation is not None and reader.message_count > 0
    for topic, got in seqs.items():
        assert got == list(range(len(got))), f"{topic}: gap or reordering"


def test_existing_output_is_refused(start_proc: Callable[..., Proc], tmp_path: Path) -> None:
    (tmp_path / "taken").mkdir()
    rec = start_proc(recorder_args(tmp_path / "taken"), python=True, name="recorder")
    assert rec.wait(timeout_s=30) == 2
    assert "bag output folder exists already" in rec.output()
