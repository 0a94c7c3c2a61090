"""``tracked-ems replay`` on bags whose container is sound but whose messages are not:
malformed CDR on an input or on a recorded setpoint is one line naming the bag, the topic
and the time, exit 2, nothing from the C typesupport on stderr; NaN and inf in a recorded
setpoint are differences (exit 1), never "equal", and the JSON stays valid."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from helpers import REPO_ROOT

from tracked_ems.bags.reader import BagReader
from tracked_ems.bags.recorder import BagWriter
from tracked_ems.cli import main

pytestmark = pytest.mark.replay

pytest.importorskip("rclpy")
pytest.importorskip("tracked_ems_msgs.msg", reason="tracked_ems_msgs not built (run scripts/setup.sh)")

DEFAULT_BAG = REPO_ROOT / "bags" / "default_300s"
PREFIX = "tracked-ems replay:"


def rewritten(dst: Path, change: Callable[[str, int, bytes], bytes], seconds: int = 5) -> Path:
    """The first ``seconds`` of the reference bag, each message's CDR passed through ``change``."""
    src = BagReader(DEFAULT_BAG)
    with BagWriter(dst) as writer:
        for raw in src.raw_messages(end_ns=src.start_ns + seconds * 1_000_000_000):
            if raw.topic not in writer.topics:
                writer.add_topic(raw.topic, raw.msgtype, offered_qos=src.topics[raw.topic].offered_qos)
            writer.write(raw.topic, raw.time_ns, change(raw.topic, raw.time_ns, raw.data))
    return dst


def run(bag: Path, out: Path, capfd: pytest.CaptureFixture[str]) -> tuple[int, str, Any]:
    code = main(["replay", str(bag), "--compare", "--json", str(out)])
    err = capfd.readouterr().err
    assert "Traceback" not in err
    return code, err, json.loads(out.read_text(), parse_constant=_no_constants) if out.is_file() else None


def _no_constants(name: str) -> float:
    raise AssertionError(f"invalid JSON constant {name}")


def nth(topic: str, n: int, edit: Callable[[bytes], bytes]) -> Callable[[str, int, bytes], bytes]:
    """Apply ``edit`` to the ``n``-th message of ``topic`` only."""
    seen: dict[str, int] = {}

    def change(t: str, _time: int, data: bytes) -> bytes:
        k = seen[t] = seen.get(t, -1) + 1
        return edit(data) if t == topic and k == n else data

    return change


@pytest.mark.parametrize(("topic", "edit"), [
    ("/vehicle/odom", lambda d: d[:40]),  # cut CDR
    ("/planning/local_path", lambda d: d[:12] + b"\xff\xff\xff\x7f" + d[16:]),  # absurd frame_id length
    # (the path is sent once in these seconds: its first message)
    ("/ems/genset_setpoint", lambda d: d[:10]),  # a recorded setpoint, read by --compare
], ids=["odom_cut", "path_sequence_length", "recorded_setpoint_cut"])  # fmt: skip
def test_malformed_cdr_is_one_line_naming_bag_topic_and_time(
    tmp_path: Path, capfd: pytest.CaptureFixture[str], topic: str, edit: Callable[[bytes], bytes]
) -> None:
    bag = rewritten(tmp_path / "bad", nth(topic, 0 if topic == "/planning/local_path" else 2, edit))
    code, err, out = run(bag, tmp_path / "out.json", capfd)
    lines = [line for line in err.splitlines() if line.startswith(PREFIX)]
    assert code == 2 and out is None, err[-2000:]
    assert len(lines) == 1, err[-2000:]
    assert f"{bag}: topic {topic}, message at t = " in lines[0] and "cannot decode as" in lines[0]
    assert "exceeds" not in err.replace(lines[0], "")  # the typesupport's own complaint is not printed


def set_setpoint(n: int, **values: Any) -> Callable[[str, int, bytes], bytes]:
    """The ``n``-th recorded /ems/genset_setpoint with ``values`` set (serialised again by rclpy)."""
    from rclpy.serialization import deserialize_message, serialize_message

    from tracked_ems_msgs.msg import GensetSetpoint

    def edit(data: bytes) -> bytes:
        msg = deserialize_message(data, GensetSetpoint)
        for name, value in values.items():
            setattr(msg, name, value)
        return bytes(serialize_message(msg))

    return nth("/ems/genset_setpoint", n, edit)


@pytest.mark.parametrize("values", [
    {"engine_speed_rpm": math.nan},
    {"genset_power_w": math.inf},
    {"generator_torque_nm": -math.inf, "genset_power_w": math.nan},
], ids=["nan_speed", "inf_power", "ninf_torque_nan_power"])  # fmt: skip
def test_non_finite_recorded_setpoint_is_a_difference(
    tmp_path: Path, capfd: pytest.CaptureFixture[str], values: dict[str, float]
) -> None:
    code, err, out = run(rewritten(tmp_path / "nan", set_setpoint(2, **values)), tmp_path / "out.json", capfd)
    assert code == 1, err[-2000:]
    c = out["compare"]
    assert not c["equal_within_tolerance"] and c["non_finite_steps"] == 1 and c["differing_steps"] == 1
    (row,) = c["first_differences"]
    for name, value in values.items():
        assert row[name]["recorded"] is None  # NaN and inf are written as null ...
        assert row[name]["non_finite"].startswith(f"recorded {value!r}, replayed ")  # ... and said
        assert c["max_abs_diff"][name] is None  # inf
    assert "setpoints DIFFERENT" in err and "1 with NaN or inf" in err


def test_unknown_mode_in_a_recorded_setpoint_is_a_bad_bag(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    bag = rewritten(tmp_path / "mode", set_setpoint(1, mode=77))
    code, err, out = run(bag, tmp_path / "out.json", capfd)
    lines = [line for line in err.splitlines() if line.startswith(PREFIX)]
    assert code == 2 and out is None and len(lines) == 1
    assert f"{bag}: topic /ems/genset_setpoint, message at t = " in lines[0] and "mode 77" in lines[0]
