"""Vehicle mode (``launch_graph.sh --vehicle``): the EMS side beside a vehicle stack written for the
test (vehicle_client.py, not plant_sim) on wall-clock time, 120 s each: as is; with every topic
renamed by the stack and ``--remap`` (in one process, ``--single-process``); and with 8 s of
reversing and a 2 s pivot turn in the middle. A setpoint every control period, in MPC mode once
the first one came, every one inside the genset's envelope. The three graphs run at once, each on
its own domain (at 1x they idle most of the time): ~2.5 min instead of 6."""

from __future__ import annotations

import json
import signal
import sys
from pathlib import Path
from typing import Any

import pytest
from graph_helpers import LAUNCH
from helpers import TEST_DIR, reserve_domain_id, start_process

pytestmark = [pytest.mark.integration, pytest.mark.slow]
pytest.importorskip("tracked_ems_msgs.msg", reason="tracked_ems_msgs not built (run scripts/setup.sh)")

RUN_S = 120.0
REVERSE_AT_S = 55.0  # wall time of the client; the EMS side is up after ~10-20 s on a loaded machine
PREFIX = "/stack"  # the renamed run: the stack's own names are /stack/<ours>
RENAMED = ("/planning/local_path", "/vehicle/odom", "/vehicle/battery", "/vehicle/genset_state",
           "/ems/genset_setpoint")
RUNS: dict[str, dict[str, Any]] = {"plain": {}, "remapped": {"prefix": PREFIX},
                                   "reversing": {"reverse_at": REVERSE_AT_S}}
MPC, BEST_EFFORT = 0, 2  # BEST_EFFORT: the MPC's result when a solve ran over its budget (a loaded machine)


def envelope_violations(setpoints: list[dict[str, Any]]) -> list[str]:
    """Setpoints the EMS's own envelope would change (one per line), given the one before."""
    from tracked_ems.ems.envelope import SetpointEnvelope
    from tracked_ems.model.genset import GensetSetpoint
    from tracked_ems.model.powertrain import load_powertrain

    envelope = SetpointEnvelope(load_powertrain().genset)
    out, last = [], None
    for sp in setpoints:
        elapsed = 1.0 if last is None else sp["t_s"] - last["t_s"]
        result = envelope.enforce(GensetSetpoint(sp["engine_speed_rpm"], sp["generator_torque_nm"]),
                                  sp["genset_power_w"], None if last is None else last["engine_speed_rpm"], elapsed)
        if result.clamped:
            out.append(f"t = {sp['t_s']:.2f}: {result.note}")
        last = sp
    return out


@pytest.fixture
def domains() -> Any:
    held = [reserve_domain_id() for _ in RUNS]
    try:
        yield [r.domain_id for r in held]
    finally:
        for r in held:
            r.release()


def test_the_ems_side_beside_a_vehicle_stack(tmp_path: Path, domains: list[int]) -> None:
    launchers, clients = {}, {}
    try:
        for (name, run), domain in zip(RUNS.items(), domains, strict=True):
            env = {"ROS_DOMAIN_ID": str(domain)}
            args = [str(LAUNCH), "--vehicle", "--domain", str(domain), "--out", str(tmp_path / name)]
            client = [str(TEST_DIR / "integration" / "vehicle_client.py"), "--duration", str(RUN_S),
                      "--out", str(tmp_path / f"{name}.json")]
            if "prefix" in run:
                args += ["--single-process"]
                for topic in RENAMED:
                    args += ["--remap", f"{topic}:={run['prefix']}{topic}"]
                client += ["--prefix", run["prefix"]]
            if "reverse_at" in run:
                client += ["--reverse-at", str(run["reverse_at"])]
            launchers[name] = start_process(args, log_path=tmp_path / f"{name}-launch.log", env=env)
            clients[name] = start_process([sys.executable, *client], log_path=tmp_path / f"{name}-client.log", env=env)
        for name, client in clients.items():
            assert client.wait(timeout_s=RUN_S + 90) == 0, f"{name}: client\n{client.tail()}"
        for name, launcher in launchers.items():
            assert launcher.poll() is None, f"{name}: the graph stopped early\n{launcher.tail()}"
            launcher.send_signal(signal.SIGTERM)
            assert launcher.wait(timeout_s=30) == 143, f"{name}\n{launcher.tail()}"
            assert "died" not in launcher.output(), f"{name}\n{launcher.tail()}"
    finally:
        for proc in [*clients.values(), *launchers.values()]:
            proc.stop()

    problems = []
    for name, run in RUNS.items():
        setpoints = json.loads((tmp_path / f"{name}.json").read_text())["setpoints"]
        if len(setpoints) < 60:
            problems.append(f"{name}: {len(setpoints)} setpoints in {RUN_S} s")
            continue
        stamps = [sp["t_s"] for sp in setpoints]
        gaps = [b - a for a, b in zip(stamps, stamps[1:], strict=False)]
        if not 0.5 < min(gaps) <= max(gaps) < 1.5:
            problems.append(f"{name}: setpoint intervals {min(gaps):.2f} .. {max(gaps):.2f} s, not one per period")
        other = [(round(sp["t_s"] - stamps[0], 1), sp["mode"], sp["reason"]) for sp in setpoints
                 if sp["mode"] not in (MPC, BEST_EFFORT)]
        if other or sum(sp["mode"] == BEST_EFFORT for sp in setpoints) > 0.05 * len(setpoints):
            problems.append(f"{name}: not MPC: {other[:5]}, {sum(sp['mode'] == BEST_EFFORT for sp in setpoints)} "
                            "over the solve budget")
        problems += [f"{name}: {line}" for line in envelope_violations(setpoints)]
        if "reverse_at" in run and sum("reversing" in sp["reason"] for sp in setpoints) < 3:
            problems.append(f"{name}: the reversal was not flagged in the setpoints' reasons")
    assert problems == []
