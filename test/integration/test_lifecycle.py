"""The managed nodes' lifecycle over the standard services, as a nav2-style manager drives it:
configure -> activate -> deactivate -> activate -> shutdown on each of speed_planner,
velocity_predictor, energy_planner and ems, started with ``autostart:=false`` beside the test's
vehicle stack (vehicle_client.py) on wall-clock time. Inactive nodes publish nothing; active ones
do; the EMS's deactivation sends one SAFE_IDLE setpoint (generator torque 0), then silence;
shutdown ends each process with exit 0. A configure that fails leaves the node unconfigured and
the manager names the reason."""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import pytest
from graph_helpers import BIN
from helpers import REPO_ROOT, TEST_DIR, start_process, wait_for

pytestmark = [pytest.mark.integration, pytest.mark.slow]
pytest.importorskip("tracked_ems_msgs.msg", reason="tracked_ems_msgs not built (run scripts/setup.sh)")

MANAGED = ("speed_planner", "velocity_predictor", "energy_planner", "ems")
QUIET_S = 2.5  # > 2 control periods: an inactive node would have published by then
SAFE_IDLE = 4


def managed_cmd(name: str, *extra: str) -> list[str]:
    return [str(BIN / name), "--ros-args", "-p", "use_sim_time:=false", "--params-file",
            str(REPO_ROOT / "config" / f"{name}.yaml"), "-p", "autostart:=false", *extra]


class Probe:
    """The test's node: a lifecycle client and the outputs (wall time, message) per topic."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        from tracked_ems.ros import topics
        from tracked_ems.ros.lifecycle_manager import LifecycleClient

        rclpy.init(args=[])
        self.node = rclpy.create_node("lifecycle_probe")
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.client = LifecycleClient(self.node, self.executor)
        self.got: dict[str, list[tuple[float, Any]]] = {}
        for topic in (topics.TOPIC_PROFILE, topics.TOPIC_FORECAST, topics.TOPIC_SETPOINT):
            msgtype, _qos = topics.GRAPH[topic]
            self.got[topic] = []
            self.node.create_subscription(topics.message_class(msgtype), topic,
                                          lambda msg, t=topic: self.got[t].append((time.monotonic(), msg)),
                                          topics.QOS_STATE)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)

    def since(self, topic: str, wall: float) -> list[Any]:
        return [msg for t, msg in self.got[topic] if t >= wall]

    def wait_for_output(self, topic: str, wall: float, timeout_s: float = 40.0) -> None:
        wait_for(lambda: self.since(topic, wall), timeout_s, what=f"a message on {topic}",
                 step=lambda: self.executor.spin_once(timeout_sec=0.05))

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown()


def test_configure_activate_deactivate_activate_shutdown(tmp_path: Path) -> None:
    from tracked_ems.ros import topics

    procs = {name: start_process(managed_cmd(name), log_path=tmp_path / f"{name}.log") for name in MANAGED}
    vehicle = start_process([sys.executable, str(TEST_DIR / "integration" / "vehicle_client.py"), "--duration",
                             "120", "--out", str(tmp_path / "vehicle.json")], log_path=tmp_path / "vehicle.log")
    probe = Probe()
    outputs = {"speed_planner": topics.TOPIC_PROFILE, "velocity_predictor": topics.TOPIC_FORECAST,
               "ems": topics.TOPIC_SETPOINT}
    try:
        assert [probe.client.state(name) for name in MANAGED] == ["unconfigured"] * 4
        for name in MANAGED:
            probe.client.change(name, "configure")
        assert [probe.client.state(name) for name in MANAGED] == ["inactive"] * 4
        quiet_from = time.monotonic()
        probe.spin_for(QUIET_S)
        assert {t: len(probe.since(t, quiet_from)) for t in outputs.values()} == dict.fromkeys(outputs.values(), 0)

        active_from = time.monotonic()
        for name in MANAGED:
            probe.client.change(name, "activate")
        for topic in outputs.values():
            probe.wait_for_output(topic, active_from)

        # the EMS: one safe-idle setpoint, then silence while the others go on; then back
        off = time.monotonic()
        probe.client.change("ems", "deactivate")
        probe.spin_for(QUIET_S)
        after = probe.since(topics.TOPIC_SETPOINT, off)
        assert [(m.mode, m.generator_torque_nm) for m in after] == [(SAFE_IDLE, 0.0)], after
        silent_from = time.monotonic()
        probe.spin_for(QUIET_S)
        assert probe.since(topics.TOPIC_SETPOINT, silent_from) == []
        assert probe.since(topics.TOPIC_FORECAST, silent_from), "the predictor stopped with the EMS"
        back = time.monotonic()
        probe.client.change("ems", "activate")
        probe.wait_for_output(topics.TOPIC_SETPOINT, back)

        # the planner and the predictor: silent while inactive, back when activated
        for name in ("speed_planner", "velocity_predictor", "energy_planner"):
            probe.client.change(name, "deactivate")
        assert [probe.client.state(name) for name in MANAGED] == ["inactive"] * 3 + ["active"]
        probe.spin_for(0.5)  # what was under way
        quiet_from = time.monotonic()
        probe.spin_for(QUIET_S)
        assert probe.since(topics.TOPIC_PROFILE, quiet_from) == []
        assert probe.since(topics.TOPIC_FORECAST, quiet_from) == []
        back = time.monotonic()
        for name in ("speed_planner", "velocity_predictor", "energy_planner"):
            probe.client.change(name, "activate")
        probe.wait_for_output(topics.TOPIC_PROFILE, back)
        probe.wait_for_output(topics.TOPIC_FORECAST, back)

        for name in MANAGED:
            probe.client.change(name, "shutdown")
        for name, proc in procs.items():
            assert proc.wait(timeout_s=15) == 0, f"{name}\n{proc.tail()}"
    finally:
        probe.close()
        for proc in [vehicle, *procs.values()]:
            proc.stop()


def test_a_failed_configure_leaves_the_node_unconfigured_and_says_why(tmp_path: Path) -> None:
    from tracked_ems.errors import InputError

    proc = start_process(managed_cmd("ems", "-p", "ems:mpc.horizon_steps:=0"), log_path=tmp_path / "ems.log")
    probe = Probe()
    try:
        with pytest.raises(InputError, match=r"ems: configure failed: .*mpc\.horizon_steps"):
            probe.client.change("ems", "configure")
        assert probe.client.state("ems") == "unconfigured"
        assert proc.alive(), "a refused configure must not end the node (a manager may retry)"
        probe.client.change("ems", "shutdown")
        assert proc.wait(timeout_s=15) == 0, proc.tail()
    finally:
        probe.close()
        proc.stop()
