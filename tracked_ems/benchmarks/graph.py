"""Node-graph benchmark: latency, CPU share and RSS per node at real-time rate, highest speed-up.

- ``latency``: from plant_sim publishing a step's odometry to the setpoint of that stamp
  arriving back at plant_sim (round trip through planner, predictor and EMS over DDS: an
  upper bound of "odometry stamp to setpoint publish" by one delivery), p50 / p99 / max, at
  x1 (real time); target p99 <= 20 ms.
- ``nodes``: each node's CPU share (CPU seconds / wall seconds, all threads, from /proc) and
  peak RSS over the steady part of the x1 run (the first third, with start-up, left out).
- ``speed_up``: the lockstep as fast as it goes (rate 0) gives each step's response time; the
  highest speed-up at which every control period is met is dt / max(response); the graph is
  then run at that rate to check that no period was late (target >= 10x).

Scenario stop_and_go, default predictor (CNN-LSTM), config defaults; each run its own fresh
ROS domain (scripts/launch_graph.sh picks it). ``run(quick=True)``: 20 s at x1, 60 steps.
Command line: ``tracked-ems bench --only graph [--quick] --json OUT``.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from tracked_ems.cli.record_graph import process_cpu_s

ROOT = Path(__file__).resolve().parents[2]
LAUNCH = ROOT / "scripts" / "launch_graph.sh"
SCENARIO = "stop_and_go"
NODES = ("speed_planner", "velocity_predictor", "energy_planner", "ems", "plant_sim")
SAMPLE_PERIOD_S = 0.5
SPEED_UP_TRIES = 6
SPEED_UP_STEP = 1.5  # rates tried go up or down by this factor


def _rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return math.nan


def launch(out: Path, rate: float, duration_s: float, sample: bool = False) -> dict[str, Any]:
    """One run of the graph; its summary, and (``sample``) per-node CPU/RSS samples."""
    env = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}
    cmd = [str(LAUNCH), "--scenario", SCENARIO, "--duration", str(duration_s), "--rate", str(rate), "--out", str(out)]
    log_path = out.parent / f"{out.name}.launch.log"
    samples: dict[str, list[tuple[float, float, float]]] = {n: [] for n in NODES}
    with log_path.open("wb") as log:
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True)
        pids: dict[str, int] = {}
        while proc.poll() is None:
            if not pids:
                found = re.search(r"started (.*)", log_path.read_text(errors="replace"))
                if found:
                    pids = {k: int(v) for k, v in (kv.split("=") for kv in found.group(1).split())}
            elif sample:
                now = time.monotonic()
                for name in NODES:
                    with contextlib.suppress(FileNotFoundError, ProcessLookupError, KeyError):
                        samples[name].append((now, process_cpu_s(pids[name]), _rss_mb(pids[name])))
            time.sleep(SAMPLE_PERIOD_S)  # a sampling period, not a synchronisation
    if proc.returncode != 0:
        raise RuntimeError(f"launch_graph.sh exited {proc.returncode}: {log_path.read_text(errors='replace')[-2000:]}")
    summary: dict[str, Any] = json.loads((out / "summary.json").read_text())
    summary["samples"] = samples
    return summary


def _latency(summary: dict[str, Any]) -> dict[str, float]:
    lat = np.array(summary["latency_s"][1:])  # step 0 waits for discovery
    return {"p50_s": float(np.median(lat)), "p99_s": float(np.percentile(lat, 99)), "max_s": float(lat.max()),
            "steps": int(lat.size)}


def _node_usage(samples: dict[str, list[tuple[float, float, float]]]) -> dict[str, dict[str, float]]:
    usage = {}
    for name, rows in samples.items():
        steady = rows[len(rows) // 3:]
        if len(steady) < 2:
            continue
        (t0, c0, _), (t1, c1, _) = steady[0], steady[-1]
        usage[name] = {"cpu_share": (c1 - c0) / (t1 - t0), "rss_mb_peak": max(r for _, _, r in steady),
                       "window_s": t1 - t0}
    return usage


def _late_steps(summary: dict[str, Any], rate: float, dt_s: float = 1.0) -> int:
    return int(np.sum(np.array(summary["latency_s"][1:]) > dt_s / rate))


def run(quick: bool = False) -> dict[str, Any]:
    realtime_s, steps = (20.0, 60) if quick else (120.0, 300)
    dt = 1.0
    with tempfile.TemporaryDirectory(prefix="bench_graph_") as tmp:
        work = Path(tmp)
        x1 = launch(work / "x1", 1.0, realtime_s, sample=True)
        fastest = launch(work / "rate0", 0.0, float(steps))
        response = np.array(fastest["latency_s"][1:])
        # from the rate the p99 response allows: up while every period is met, down until one is
        rate, checks = max(math.floor(dt / float(np.percentile(response, 99))), 1), []
        for _ in range(SPEED_UP_TRIES + 1):
            check = launch(work / f"rate{rate:g}", float(rate), float(steps))
            late = _late_steps(check, rate, dt)
            checks.append({"rate": rate, "late_steps": late, "setpoint_timeouts": check["setpoint_timeouts"],
                           "own_plan_steps": check["own_plan_steps"],
                           "latency_max_s": float(np.max(check["latency_s"][1:]))})
            met = [c["rate"] for c in checks if c["late_steps"] == 0 and c["setpoint_timeouts"] == 0]
            failed = [c["rate"] for c in checks if c["rate"] not in met]
            if met and failed and min(failed) <= max(met) * SPEED_UP_STEP:
                break
            rate = int(rate * SPEED_UP_STEP) if late == 0 else max(int(rate / SPEED_UP_STEP), 1)
            if rate in [c["rate"] for c in checks]:
                break
    return {
        "scenario": SCENARIO, "predictor": "cnn_lstm (config default)",
        "latency_x1": {**_latency(x1), "definition": "plant_sim odometry publish -> setpoint of that stamp back "
                       "at plant_sim (round trip: >= odometry stamp to setpoint publish)", "target_p99_s": 0.02},
        "nodes_x1": _node_usage(x1["samples"]),
        "speed_up": {"lockstep_steps_per_s": steps / fastest["stepping_wall_s"],
                     "response_p50_s": float(np.median(response)),
                     "response_p99_s": float(np.percentile(response, 99)), "response_max_s": float(response.max()),
                     "checked": checks, "max_rate_every_period_met": max(met, default=0), "target": 10.0,
                     "steps": steps},
        "machine_load_1min": os.getloadavg()[0],
    }


# ---------------------------------------------------------------- footprint (issue: one process, small)
FOOTPRINT_TARGETS = {"single_process_rss_mb": 200.0, "cpu_pct_1x": 10.0, "first_setpoint_s": 5.0,
                     "node_rss_mb": 150.0}
FIRST_SETPOINT_TIMEOUT_S = 120.0


def _free_domain() -> tuple[int, Any]:
    """A ROS_DOMAIN_ID no other session holds (the lock files launch_graph.sh and the tests take)."""
    import fcntl

    for domain in range(1, 102):
        handle = open(Path(tempfile.gettempdir()) / f"tracked_ems_domain_{domain}.lock", "a")  # noqa: SIM115
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        return domain, handle
    raise RuntimeError("no free ROS_DOMAIN_ID in 1..101")


def footprint(quick: bool = False) -> dict[str, Any]:
    """The EMS side as a vehicle computer runs it: ``ems_stack`` (speed_planner, velocity_predictor,
    energy_planner and ems in one process, autostarting) started beside an already running
    plant_sim at x1 (sim time = wall time). ``first_setpoint_s``: from starting the process to the
    first setpoint arriving at a probe (imports, model and weights, discovery, the first plan,
    forecast and MPC solve); ``single_process_rss_mb``: its peak RSS (VmHWM); ``cpu_pct_1x``: its CPU
    time over the steady window (after the first setpoint) in % of one core. The per-node RSS of
    separate processes is ``graph.nodes_x1``'s (target <= 150 MB each)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.utilities import try_shutdown

    from tracked_ems.ros import topics

    window_s = 20.0 if quick else 60.0
    domain, lock = _free_domain()
    env = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}
    env.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    bin_dir = Path(os.environ.get("VIRTUAL_ENV", ROOT / ".venv")) / "bin"
    config = ROOT / "config"
    ros = ["--ros-args", "-p", "use_sim_time:=true"]
    plant_cmd = [str(bin_dir / "plant_sim"), *ros, "--params-file", str(config / "plant_sim.yaml"),
                 "-p", f"plant_sim:scenario:={SCENARIO}", "-p", "plant_sim:rate:=1.0",
                 "-p", f"plant_sim:duration_s:={window_s + 60.0}"]
    stack_cmd = [str(bin_dir / "ems_stack"), *ros]
    for node in ("speed_planner", "velocity_predictor", "energy_planner", "ems"):
        stack_cmd += ["--params-file", str(config / f"{node}.yaml")]
    procs: list[subprocess.Popen[bytes]] = []
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    rclpy.init(args=[])
    try:
        probe = rclpy.create_node("footprint_probe")
        executor = SingleThreadedExecutor()
        executor.add_node(probe)
        first: list[float] = []
        msgtype, _qos = topics.GRAPH[topics.TOPIC_SETPOINT]
        probe.create_subscription(topics.message_class(msgtype), topics.TOPIC_SETPOINT,
                                  lambda _msg: first.append(time.monotonic()), topics.QOS_STATE)
        with tempfile.TemporaryDirectory(prefix="bench_footprint_") as tmp:
            logs = [open(Path(tmp) / name, "wb") for name in ("plant_sim.log", "ems_stack.log")]  # noqa: SIM115
            procs.append(subprocess.Popen(plant_cmd, stdout=logs[0], stderr=subprocess.STDOUT, env=env))
            end = time.monotonic() + 5.0  # plant_sim up and re-sending step 0's inputs (not a sync: it waits)
            while time.monotonic() < end:
                executor.spin_once(timeout_sec=0.1)
            started = time.monotonic()
            stack = subprocess.Popen(stack_cmd, stdout=logs[1], stderr=subprocess.STDOUT, env=env)
            procs.append(stack)
            while not first and time.monotonic() < started + FIRST_SETPOINT_TIMEOUT_S and stack.poll() is None:
                executor.spin_once(timeout_sec=0.02)
            if not first:
                raise RuntimeError(f"no setpoint within {FIRST_SETPOINT_TIMEOUT_S} s: "
                                   f"{(Path(tmp) / 'ems_stack.log').read_text(errors='replace')[-1500:]}")
            cpu0, wall0 = process_cpu_s(stack.pid), time.monotonic()
            while time.monotonic() < wall0 + window_s:
                executor.spin_once(timeout_sec=0.1)
            cpu1, wall1 = process_cpu_s(stack.pid), time.monotonic()
            peak_mb = math.nan
            for line in Path(f"/proc/{stack.pid}/status").read_text().splitlines():
                if line.startswith("VmHWM:"):
                    peak_mb = int(line.split()[1]) / 1024.0
            setpoints = len(first)
            for log in logs:
                log.close()
    finally:
        for proc in reversed(procs):
            if proc.poll() is None:
                proc.terminate()
                try:
                    proc.wait(timeout=15)
                except subprocess.TimeoutExpired:
                    proc.kill()
        try_shutdown()
        lock.close()
    return {
        "single_process_rss_mb": peak_mb, "cpu_pct_1x": 100.0 * (cpu1 - cpu0) / (wall1 - wall0),
        "first_setpoint_s": first[0] - started, "window_s": wall1 - wall0, "setpoints_in_window": setpoints,
        "scenario": SCENARIO, "predictor": "cnn_lstm (config default)", "targets": FOOTPRINT_TARGETS,
        "definition": "ems_stack (4 nodes, 1 process) beside plant_sim at x1: peak RSS (VmHWM), CPU % of one core "
                      "after the first setpoint, start of the process to the first setpoint at a probe",
        "machine_load_1min": os.getloadavg()[0],
    }
