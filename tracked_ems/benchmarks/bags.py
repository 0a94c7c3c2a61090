"""Bag benchmarks: offline replay throughput, live replay, the recorder's CPU share.

- ``replay``: offline replay (:func:`tracked_ems.replay.offline.replay_bag`) of a bag of the
  graph at its default rates: up to 30 min of the default scenario (it ends at 23 min)
  recorded by the graph for the benchmark (``bags/default_300s`` in quick mode); bag
  seconds per wall second of the replay loop (target >= 1000x), and of the whole command.
- ``live``: ``bag_player`` at x10 through the live planner, predictor and EMS nodes;
  periods decided, and decided within one period (wall) of their odometry's arrival (target:
  all). The player keeps the bag's schedule, so after a stall of its own it sends the late
  odometry and the next one back to back; the deadline counts from the odometry the EMS had.
- ``recorder``: ``bag_recorder`` in its own process recording the graph at x1 (``graph_x1``)
  and, full run, as fast as the lockstep goes (while making the 30 min bag), and the
  load generator at 1.2 kHz aggregate (``stress``): CPU seconds / wall seconds of the
  recorder process (from /proc), messages lost.

``run(quick=True)``: the bundled 5 min bag, 60 s of live replay, 10 s of the graph at x1,
5 s of load.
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

import numpy as np

from tracked_ems.cli.record_graph import process_cpu_s, record

STRESS_RATE_HZ = 1200.0
LONG_BAG_S = 1800.0  # "a 30 min bag"
LIVE_RATE = 10.0


def recorder_cpu(rate_hz: float, duration_s: float, workdir: Path) -> dict[str, Any]:
    """Record ``duration_s`` of load at ``rate_hz``; the recorder's CPU share and losses."""
    from tracked_ems.bags.reader import BagReader
    from tracked_ems.benchmarks.loadgen import load_topics, seq_of

    env = _ros_env()
    bag = workdir / f"load_{int(rate_hz)}hz"
    topics = "[" + ",".join(load_topics("/load")) + "]"
    rec_log = (workdir / f"{bag.name}.recorder.log").open("wb")
    rec = subprocess.Popen(
        [sys.executable, "-m", "tracked_ems.ros.nodes.bag_recorder_node", "--ros-args", "-p", f"output:={bag}",
         "-p", f"topics:={topics}"],
        stdout=rec_log, stderr=subprocess.STDOUT, env=env, start_new_session=True,
    )  # fmt: skip
    try:
        _wait_for_text(workdir / f"{bag.name}.recorder.log", "recording to", rec, 30.0)
        load_log = workdir / f"{bag.name}.loadgen.log"
        with load_log.open("wb") as out:
            load = subprocess.Popen(
                [sys.executable, "-m", "tracked_ems.benchmarks.loadgen", "--rate-hz", str(rate_hz), "--duration-s",
                 str(duration_s)],
                stdout=out, stderr=subprocess.STDOUT, env=env, start_new_session=True,
            )  # fmt: skip
            _wait_for_text(load_log, "loadgen: matched", load, 60.0)
            cpu0, wall0 = process_cpu_s(rec.pid), time.monotonic()
            code = load.wait(timeout=duration_s + 120)
            cpu1, wall1 = process_cpu_s(rec.pid), time.monotonic()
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


def replay_throughput(bag: Path) -> dict[str, Any]:
    """Offline replay of ``bag`` (in a child process: the replay owns rclpy's context)."""
    code = (
        "import json, sys; from tracked_ems.replay.offline import replay_bag; "
        "r = replay_bag(sys.argv[1], compare=True); m = r.metrics(); "
        "print(json.dumps({'bag_s': r.bag_span_s, 'loop_wall_s': r.loop_wall_s, 'wall_s': r.wall_s, "
        "'steps': m['steps'], 'solve_time_p50_s': m['solve_time_p50_s'], "
        "'equal_to_recorded': r.comparison['equal_within_tolerance'], "
        "'differing_steps': r.comparison['differing_steps'], 'matched': r.comparison['matched']}))"
    )
    out = subprocess.run([sys.executable, "-c", code, str(bag)], capture_output=True, text=True, timeout=1800)
    if out.returncode != 0:
        raise RuntimeError(f"replay of {bag} failed: {out.stderr[-2000:]}")
    r: dict[str, Any] = json.loads(out.stdout.strip().splitlines()[-1])
    r["real_time_factor"] = r["bag_s"] / r["loop_wall_s"]
    r["real_time_factor_with_startup"] = r["bag_s"] / r["wall_s"]
    r["bag"] = str(bag)
    r["bag_bytes"] = sum(f.stat().st_size for f in bag.iterdir()) if bag.is_dir() else bag.stat().st_size
    return r


def live_replay(bag: Path, window_s: float, rate: float, workdir: Path) -> dict[str, Any]:
    """Play ``window_s`` of ``bag`` at ``rate`` through the live nodes; which periods met their deadline."""
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.utilities import try_shutdown

    from tracked_ems.ros import topics
    from tracked_ems_msgs.msg import GensetSetpoint

    env = _ros_env()
    nodes = ("speed_planner", "velocity_predictor", "ems")
    procs: list[subprocess.Popen[bytes]] = []
    context = Context()
    rclpy.init(context=context, domain_id=int(env["ROS_DOMAIN_ID"]))
    arrivals: dict[str, dict[float, float]] = {"setpoint": {}, "odom": {}}
    try:
        probe = rclpy.create_node("bench_probe", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(probe)
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)  # type: ignore[no-untyped-call]

        def arrived(kind: str) -> Any:
            def on_msg(msg: Any) -> None:
                t = round(msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec, 6)
                arrivals[kind].setdefault(t, time.monotonic())

            return on_msg

        setpoints_sub = probe.create_subscription(GensetSetpoint, topics.TOPIC_SETPOINT, arrived("setpoint"), qos)
        probe.create_subscription(Odometry, topics.TOPIC_ODOM, arrived("odom"), qos)
        root = Path(__file__).resolve().parents[2]
        for name in nodes:
            log = (workdir / f"{name}.log").open("wb")
            procs.append(subprocess.Popen(
                [sys.executable, "-m", f"tracked_ems.ros.nodes.{name}_node", "--ros-args", "-p", "use_sim_time:=true",
                 "--params-file", str(root / "config" / f"{name}.yaml")],
                stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True))  # fmt: skip
        matched_by = time.monotonic() + 60.0  # the player waits for the nodes; the probe must hear the EMS too
        while setpoints_sub.get_publisher_count() == 0 and time.monotonic() < matched_by:
            executor.spin_once(timeout_sec=0.02)
        player = subprocess.Popen(
            [sys.executable, "-m", "tracked_ems.ros.nodes.bag_player_node", "--ros-args", "-p", f"bag:={bag}",
             "-p", f"rate:={rate}", "-p", f"end_offset_s:={window_s}", "-p", "wait_for_subscribers_s:=60.0",
             "-p", f"wait_for_nodes:=[{','.join(nodes)}]"],
            stdout=(workdir / "player.log").open("wb"), stderr=subprocess.STDOUT, env=env, start_new_session=True,
        )  # fmt: skip
        procs.append(player)
        deadline = time.monotonic() + window_s / rate + 120
        while player.poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.02)
        end = time.monotonic() + 2.0  # the last period's setpoint
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.02)
    finally:
        for proc in reversed(procs):
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGINT)
        for proc in procs:
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
        try_shutdown(context=context)
    odom, setpoints = arrivals["odom"], arrivals["setpoint"]
    periods = sorted(t for t in odom if t + 1.0 in odom)  # periods with a next one to beat
    met = [t for t in periods if t in setpoints and setpoints[t] - odom[t] <= 1.0 / rate]
    latency = [setpoints[t] - odom[t] for t in periods if t in setpoints]
    return {
        "rate": rate,
        "window_s": window_s,
        "periods": len(periods),
        "decided": sum(1 for t in periods if t in setpoints),
        "met_deadline": len(met),
        "all_met": len(met) == len(periods) > 0,
        "missed_stamps_s": [t for t in periods if t not in met][:10],
        "odom_to_setpoint_p50_s": float(np.median(latency)) if latency else None,
        "odom_to_setpoint_max_s": float(np.max(latency)) if latency else None,
        "period_wall_s": 1.0 / rate,
    }


def record_graph_bag(duration_s: float, rate: float, out: Path, workdir: Path) -> dict[str, Any]:
    """The default scenario recorded by the graph at ``rate`` (0: as fast as its lockstep
    goes); the recorder's CPU share while the graph ran and what it recorded."""
    from tracked_ems.bags.reader import BagReader

    usage = record("default", duration_s, out, rate, int(_ros_env()["ROS_DOMAIN_ID"]), workdir)
    reader = BagReader(out)
    return {
        "rate": rate,
        "sim_s": duration_s,
        "messages": reader.message_count,
        "messages_per_wall_s": reader.message_count / usage["graph_wall_s"],
        "cpu_share": usage["recorder_cpu_s"] / usage["graph_wall_s"],
        "cpu_s": usage["recorder_cpu_s"],
        "wall_s": usage["graph_wall_s"],
    }


def _ros_env() -> dict[str, str]:
    env = dict(os.environ)
    env.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 101))
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["PYTHONUNBUFFERED"] = "1"
    return env


def run(quick: bool = False) -> dict[str, Any]:
    """All bag benchmarks; ``quick`` for CI."""
    bundled = Path(__file__).resolve().parents[2] / "bags" / "default_300s"
    with tempfile.TemporaryDirectory(prefix="tracked_ems_bag_bench_") as tmp:
        workdir = Path(tmp)
        recorder = {
            "graph_x1": record_graph_bag(10.0 if quick else 60.0, 1.0, workdir / "graph_x1", workdir),
            "stress": recorder_cpu(STRESS_RATE_HZ, 5.0 if quick else 30.0, workdir),
        }
        replay_bag_path = bundled
        if not quick:
            replay_bag_path = workdir / "default_1800s"
            recorder["graph_max_rate"] = record_graph_bag(LONG_BAG_S, 0.0, replay_bag_path, workdir)
        return {
            "replay": replay_throughput(replay_bag_path),
            "live": live_replay(bundled, 60.0 if quick else 300.0, LIVE_RATE, workdir),
            "recorder": recorder,
        }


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
