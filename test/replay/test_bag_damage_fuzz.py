"""Bag damage fuzz: ``tracked-ems replay --compare`` on well over 100 damaged copies of a
short bag written by the project's recorder (chunk and summary CRCs): truncations at many
offsets, random bit flips, zeroed blocks, and damaged record heads.

Allowed outcomes: exit 0 with output identical to the undamaged bag's; 1 (setpoints
differ, listed); 2 (bad bag, one ``tracked-ems replay:`` line, no JSON); 3 (the valid
prefix replayed and written, one line saying how much). Never a traceback, never a hang
past 30 s, never exit 0 with changed output. Most variants run in-process through
``tracked_ems.cli.main`` (fast); a few as real processes, to see their whole stderr."""

from __future__ import annotations

import json
import random
import struct
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

import pytest
from helpers import REPO_ROOT, process_env

from tracked_ems.bags.mcap_records import MAGIC
from tracked_ems.bags.reader import BagReader
from tracked_ems.bags.recorder import BagWriter
from tracked_ems.cli import main

pytestmark = [pytest.mark.replay, pytest.mark.slow]  # ~25 s of CPU in all (~0.15 s a replay)

pytest.importorskip("rclpy")
pytest.importorskip("tracked_ems_msgs.msg", reason="tracked_ems_msgs not built (run scripts/setup.sh)")

DEFAULT_BAG = REPO_ROOT / "bags" / "default_300s"
TRACKED_EMS = str(Path(sys.executable).parent / "tracked-ems")
DURATION_S = 6  # of graph inputs and outputs: 6 setpoints, 5 chunks-worth of records
HANG_S = 30.0
PREFIX = "tracked-ems replay:"


@pytest.fixture(scope="module")
def short_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The first DURATION_S of the reference bag, rewritten by our recorder, flushed every
    second (several chunks, as a live recording has)."""
    src = BagReader(DEFAULT_BAG)
    path = tmp_path_factory.mktemp("fuzz") / "short"
    next_flush = src.start_ns + 1_000_000_000
    with BagWriter(path) as writer:
        for raw in src.raw_messages(end_ns=src.start_ns + DURATION_S * 1_000_000_000):
            if raw.time_ns >= next_flush:
                writer.flush()
                next_flush += 1_000_000_000
            if raw.topic not in writer.topics:
                writer.add_topic(raw.topic, raw.msgtype, offered_qos=src.topics[raw.topic].offered_qos)
            writer.write(raw.topic, raw.time_ns, raw.data)
    return next(path.glob("*.mcap"))


def record_heads(data: bytes) -> list[int]:
    """Offsets of the top-level records (after the magic), to damage their opcode or length."""
    heads, pos = [], len(MAGIC)
    while pos + 9 <= len(data) - len(MAGIC):
        heads.append(pos)
        pos += 9 + struct.unpack_from("<Q", data, pos + 1)[0]
    return heads


def variants(data: bytes) -> list[tuple[str, bytes]]:
    """Deterministic damaged copies of ``data`` (seeded): 112 in all."""
    rng = random.Random(15)
    n = len(data)
    out: list[tuple[str, bytes]] = []
    for k in range(35):  # every region: header, chunks, message indexes, summary, footer
        cut = k * n // 35 + rng.randrange(max(1, n // 35))
        out.append((f"cut at byte {cut}", data[:cut]))
    for _ in range(35):
        d = bytearray(data)
        where = []
        for _ in range(rng.randint(1, 4)):
            i = rng.randrange(n)
            d[i] ^= 1 << rng.randrange(8)
            where.append(i)
        out.append((f"bits flipped at {where}", bytes(d)))
    for _ in range(21):
        d = bytearray(data)
        i, size = rng.randrange(n), rng.choice((4, 16, 64, 256, 1024))
        d[i : i + size] = bytes(len(d[i : i + size]))
        out.append((f"zeroed {size} bytes at {i}", bytes(d)))
    heads = record_heads(data)
    for head in rng.sample(heads, min(21, len(heads))):
        d = bytearray(data)
        field = rng.choice((0, 1, 2, 8))  # opcode, low / second / top length byte
        d[head + field] ^= 0xFF if field else 0x07
        out.append((f"record head at {head}, byte {field} damaged", bytes(d)))
    return out


def stderr_lines(err: str) -> list[str]:
    return [line for line in err.splitlines() if line.startswith(PREFIX)]


def check_outcome(what: str, code: int, err: str, out: dict[str, Any] | None, baseline: dict[str, Any]) -> None:
    """One run's outcome is one of the allowed ones (see the module docstring)."""
    assert "Traceback" not in err, f"{what}: traceback\n{err[-3000:]}"
    lines = stderr_lines(err)
    if code == 0:
        assert out is not None and out["truncated"] is None and not lines, (what, lines)
        assert out["setpoints"] == baseline["setpoints"], f"{what}: exit 0 with changed setpoints"
        assert out["inputs"] == baseline["inputs"], f"{what}: exit 0 with other inputs {out['inputs']}"
    elif code == 1:
        assert out is not None and "setpoints DIFFERENT" in err, (what, err[-2000:])
    elif code == 2:
        assert len(lines) == 1 and out is None, (what, lines)
    elif code == 3:
        assert len(lines) == 1 and out is not None, (what, lines)
        assert out["truncated"] == lines[0].removeprefix(PREFIX + " "), what
        # The valid prefix: every setpoint replayed is the undamaged bag's at that stamp.
        base = dict(zip(baseline["setpoints"]["t_s"], baseline["setpoints"]["engine_speed_rpm"]))
        got = dict(zip(out["setpoints"]["t_s"], out["setpoints"]["engine_speed_rpm"]))
        assert all(base.get(t) == v for t, v in got.items()), f"{what}: prefix setpoints differ {got}"
    else:
        pytest.fail(f"{what}: exit {code}\n{err[-2000:]}")


def replay_in_process(bag: Path, out: Path, capfd: pytest.CaptureFixture[str]) -> tuple[int, str, Any, float]:
    out.unlink(missing_ok=True)
    started = time.perf_counter()
    code = main(["replay", str(bag), "--compare", "--json", str(out)])
    elapsed = time.perf_counter() - started
    err = capfd.readouterr().err
    return code, err, json.loads(out.read_text()) if out.is_file() else None, elapsed


def test_every_damaged_bag_gives_an_allowed_outcome(
    short_bag: Path, tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out.json"
    code, err, baseline, _ = replay_in_process(short_bag, out, capfd)
    assert code == 0 and baseline["compare"]["equal_within_tolerance"], err[-2000:]
    assert baseline["metrics"]["steps"] >= DURATION_S - 1
    data = short_bag.read_bytes()
    cases = variants(data)
    assert len(cases) >= 100
    counts: Counter[int] = Counter()
    by_kind: Counter[tuple[str, int]] = Counter()
    slowest = 0.0
    bag = tmp_path / "damaged.mcap"
    for what, damaged in cases:
        bag.write_bytes(damaged)
        code, err, result, elapsed = replay_in_process(bag, out, capfd)
        check_outcome(what, code, err, result, baseline)
        assert elapsed < HANG_S, f"{what}: {elapsed:.1f} s"
        counts[code] += 1
        by_kind[what.split()[0], code] += 1
        slowest = max(slowest, elapsed)
    with capfd.disabled():
        print(f"\nbag damage fuzz: {len(cases)} variants of {len(data)} bytes, exit codes "
              f"{dict(sorted(counts.items()))}, slowest {slowest:.2f} s; by damage and exit code "
              f"{dict(sorted(by_kind.items()))}")  # fmt: skip
    assert counts[3] > 0 and counts[2] > 0  # both kinds of damage were reached


def test_damaged_bags_as_processes_print_no_traceback(short_bag: Path, tmp_path: Path) -> None:
    """Real processes (their whole stderr, C level included): a cut and a flipped byte in
    the last chunk, a damaged header, a zeroed summary; started together, each within 30 s."""
    data = short_bag.read_bytes()
    last_chunk = [h for h in record_heads(data) if data[h] == 0x06][-1]
    flipped = bytearray(data)
    flipped[last_chunk + 100] ^= 0x10
    zeroed = bytearray(data)
    zeroed[-200:-20] = bytes(180)
    cases = {"cut": (data[: last_chunk + 100], {3}), "flip": (bytes(flipped), {3}),
             "header": (data[:8] + b"\x00" + data[9:], {2}), "summary": (bytes(zeroed), {0})}  # fmt: skip
    procs = {}
    for name, (damaged, _) in cases.items():
        bag = tmp_path / f"{name}.mcap"
        bag.write_bytes(damaged)
        procs[name] = subprocess.Popen(
            [TRACKED_EMS, "replay", str(bag), "--compare", "--json", str(tmp_path / f"{name}.json")],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=process_env(), cwd=REPO_ROOT,
        )  # fmt: skip
    deadline = time.monotonic() + HANG_S + 30.0  # allow for the start-up of several processes on a busy machine
    for name, proc in procs.items():
        try:
            _, err = proc.communicate(timeout=max(1.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
            pytest.fail(f"{name}: no exit within the deadline")
        assert "Traceback" not in err, f"{name}\n{err[-3000:]}"
        assert proc.returncode in cases[name][1], (name, proc.returncode, err[-2000:])
        assert len(stderr_lines(err)) == (0 if proc.returncode == 0 else 1), (name, err[-2000:])
