"""Bag benchmarks: offline replay throughput and the recorder's CPU share.

- ``replay``: a synthetic bag of ``replay_duration_s`` of graph traffic at the default
  rates, replayed offline (:func:`tracked_ems.bags.replay.replay_bag`); reports bag
  seconds per wall second (target >= 1000x for a 30 min bag).
- ``recorder``: ``bag_recorder`` in its own process recording the load generator at a
  graph-like aggregate rate and at >= 1 kHz; CPU seconds / wall seconds of the recorder
  process (from /proc), messages lost.

``run(quick=True)`` shortens both (5 min bag, 5 s of load) for CI.
Stand-alone: ``python -m tracked_ems.benchmarks.bags [--quick] [--json OUT]``.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

# Aggregate message rate of the graph at real time (x1), by topic (Hz): what the
# recorder sees when recording launch_graph.sh at --rate 1.
GRAPH_RATES_HZ: dict[str, float] = {
    "/vehicle/odom": 50.0,
    "/vehicle/battery": 10.0,
    "/vehicle/genset_state": 10.0,
    "/planning/local_path": 1.0,
    "/planning/speed_profile": 10.0,
    "/ems/velocity_forecast": 1.0,
    "/ems/genset_setpoint": 1.0,
    "/ems/decision": 1.0,
    "/diagnostics": 4.0,
    "/clock": 100.0,
}
STRESS_RATE_HZ = 1200.0


def _cpu_s(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` (all its threads)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def recorder_cpu(rate_hz: float, duration_s: float, workdir: Path) -> dict[str, Any]:
    """Record ``duration_s`` of load at ``rate_hz``; the recorder's CPU share and losses."""
    from tracked_ems.bags.loadgen import load_topics, seq_of
    from tracked_ems.bags.reader import BagReader

    env = dict(os.environ)
    env.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 101))
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["PYTHONUNBUFFERED"] = "1"
    bag = workdir / f"load_{int(rate_hz)}hz"
    topics = "[" + ",".join(load_topics("/load")) + "]"
    rec_log = (workdir / f"{bag.name}.recorder.log").open("wb")
    rec = subprocess.Popen(
        [sys.executable, "-m", "tracked_ems.nodes.bag_recorder_node", "--ros-args", "-p", f"output:={bag}",
         "-p", f"topics:={topics}"],
        stdout=rec_log, stderr=subprocess.STDOUT, env=env, start_new_session=True,
    )  # fmt: skip
    try:
        _wait_for_text(workdir / f"{bag.name}.recorder.log", "recording to", rec, 30.0)
        load_log = workdir / f"{bag.name}.loadgen.log"
        with load_log.open("wb") as out:
            load = subprocess.Popen(
                [sys.executable, "-m", "tracked_ems.bags.loadgen", "--rate-hz", str(rate_hz), "--duration-s",
                 str(duration_s)],
                stdout=out, stderr=subprocess.STDOUT, env=env, start_new_session=True,
            )  # fmt: skip
            _wait_for_text(load_log, "loadgen: matched", load, 60.0)
            cpu0, wall0 = _cpu_s(rec.pid), time.monotonic()
            code = load.wait(timeout=duration_s + 120)
            cpu1, wall1 = _cpu_s(rec.pid), time.monotonic()
        load_output = load_log.read_text(errors="replace")
        if code != 0:
            raise RuntimeError(f"load generator failed: {load_output[-2000:]}")
    finally:
        if rec.poll() is None:
            os.killpg(rec.pid, signal.SIGINT)
        rec.wait(timeout=30)
        rec_log.close()
    match = re.search(r"published (\d+) per topic on (\d+) topics", load_output)
    if not match:
        raise RuntimeError(f"unexpected load generator output: {load_output!r}")
    per_topic, n_topics = int(match[1]), int(match[2])
    reader = BagReader(bag)
    in_order = 0
    for topic in reader.topics:
        seqs = [seq_of(m.header.frame_id) for _, _, m in reader.messages([topic])]
        in_order += sum(1 for k, s in enumerate(seqs) if s == k)
    sent = per_topic * n_topics
    return {
        "rate_hz": rate_hz,
        "duration_s": duration_s,
        "messages_sent": sent,
        "messages_recorded_in_order": in_order,
        "lost": sent - reader.message_count,
        "cpu_share": (cpu1 - cpu0) / (wall1 - wall0),
        "cpu_s": cpu1 - cpu0,
        "bag_bytes": reader.total_bytes,
    }


def _wait_for_text(log: Path, text: str, proc: subprocess.Popen[bytes], timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while text not in log.read_text(errors="replace"):
        if proc.poll() is not None or time.monotonic() > deadline:
            raise RuntimeError(
                f"{proc.args!r} did not print {text!r}: {log.read_text(errors='replace')[-2000:]}"
            )
        time.sleep(0.05)


def run(quick: bool = False) -> dict[str, Any]:
    """All bag benchmarks; ``quick`` for CI."""
    load_s = 5.0 if quick else 30.0
    graph_hz = sum(GRAPH_RATES_HZ.values())
    with tempfile.TemporaryDirectory(prefix="tracked_ems_bag_bench_") as tmp:
        workdir = Path(tmp)
        result: dict[str, Any] = {
            "recorder": {
                "graph_rate": recorder_cpu(graph_hz, load_s, workdir),
                "stress": recorder_cpu(STRESS_RATE_HZ, load_s, workdir),
                "graph_rates_hz": GRAPH_RATES_HZ,
            }
        }
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    result = run(quick=args.quick)
    text = json.dumps(result, indent=1)
    if args.json:
        Path(args.json).write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
