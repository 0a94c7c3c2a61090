"""The guarded setpoint path over real DDS (README "Guarded setpoint path"): a second publisher on
/ems/genset_setpoint is named by the EMS and ignored by plant_sim; an EMS killed with SIGKILL gives a
vehicle-side reader that requests the setpoint's deadline a deadline-missed event within 2 periods."""

from __future__ import annotations

import signal
import time
from pathlib import Path
from typing import Any

import pytest
from graph_helpers import (
    Listener,
    WallClockFeed,
    diagnostics,
    latest_status,
    node_cmd,
    read_trace,
    setpoint_limits,
)
from helpers import wait_for

pytestmark = pytest.mark.integration
pytest.importorskip("tracked_ems_msgs.msg", reason="tracked_ems_msgs not built (run scripts/setup.sh)")

MODE_GLOBAL_DP = 7  # a mode the live EMS never sends: what the intruder's setpoints carry


def _error(status: Any) -> bool:
    from diagnostic_msgs.msg import DiagnosticStatus

    return status is not None and status.level == DiagnosticStatus.ERROR


@pytest.mark.slow
def test_a_second_setpoint_publisher_is_named_and_ignored(start_proc, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """An "intruder" node answers every odometry at once with full power in a mode of its own: the EMS
    says ERROR naming it, plant_sim applies none of its setpoints and counts them; gone, both recover."""
    import rclpy

    from tracked_ems.ros import convert, topics
    from tracked_ems_msgs.msg import GensetSetpoint

    listener = Listener({topics.TOPIC_DIAGNOSTICS: topics.message_class(topics.GRAPH_TOPICS[topics.TOPIC_DIAGNOSTICS])})
    try:
        start_proc(node_cmd("ems", **{"node.startup_wait_s": 0.3, "node.input_wait_s": 0.1}), name="ems")
        start_proc(node_cmd("plant_sim", scenario="stop_and_go", rate=10.0, follow_planner=False,
                            step_timeout_s=0.5, output_dir=tmp_path), name="plant_sim")
        steps = lambda: int(diagnostics(listener, "plant_sim").get("steps", 0))  # noqa: E731
        listener.wait(lambda: steps() >= 3, 25, "plant_sim stepping on the EMS's setpoints")
        assert not _error(latest_status(listener, "ems"))

        lim = setpoint_limits()
        intruder = rclpy.create_node("intruder")
        pub = intruder.create_publisher(GensetSetpoint, topics.TOPIC_SETPOINT, topics.QOS_SETPOINT)
        sent: list[float] = []

        def answer(msg: Any) -> None:  # the right stamp, at once: the plant would take it first
            t_s = convert.stamp_to_s(msg.header.stamp)
            out = GensetSetpoint()
            out.header.stamp = msg.header.stamp
            out.engine_speed_rpm, out.generator_torque_nm = lim["speed_max"], lim["torque_max"]
            out.genset_power_w, out.mode = 1e6, MODE_GLOBAL_DP
            pub.publish(out)
            sent.append(t_s)

        intruder.create_subscription(topics.message_class(topics.GRAPH_TOPICS[topics.TOPIC_ODOM]), topics.TOPIC_ODOM,
                                     answer, topics.QOS_STATE)
        listener.executor.add_node(intruder)
        joined = time.monotonic()
        listener.wait(lambda: _error(latest_status(listener, "ems"))
                      and "/intruder" in latest_status(listener, "ems").message, 10, "the EMS naming the intruder")
        named_s = time.monotonic() - joined
        listener.wait(lambda: int(diagnostics(listener, "plant_sim").get("setpoints_ignored", 0)) >= 3
                      and "/intruder" in diagnostics(listener, "plant_sim").get("setpoint_foreign_publisher", ""),
                      10, "plant_sim ignoring the intruder's setpoints")
        assert sent, "the intruder answered no odometry"
        ems_diag = diagnostics(listener, "ems")
        assert int(ems_diag.get("foreign_setpoint_publishers", 0)) == 1, ems_diag

        listener.executor.remove_node(intruder)
        intruder.destroy_node()
        left = time.monotonic()
        listener.wait(lambda: not _error(latest_status(listener, "ems")), 10, "the EMS's error cleared")
        ignored = int(diagnostics(listener, "plant_sim")["setpoints_ignored"])
        resumed_at = steps()
        listener.wait(lambda: steps() >= resumed_at + 5, 15, "plant_sim stepping again")
        assert int(diagnostics(listener, "plant_sim")["setpoints_ignored"]) <= ignored + 1
        cleared_s = time.monotonic() - left

        trace = read_trace(tmp_path / "trace.csv")
        modes = set(trace["mode"])
        assert "global_dp" not in modes, f"an intruder's setpoint was applied: modes {modes}"
        assert modes & {"mpc", "fallback_rule"}, modes  # the EMS's setpoints were applied
        print(f"EMS named the intruder {named_s:.1f} s after it joined, cleared {cleared_s:.1f} s after it left; "
              f"plant_sim ignored {ignored} setpoints; the intruder sent {len(sent)}")
    finally:
        listener.close()


@pytest.mark.slow
def test_killed_ems_gives_a_deadline_miss_within_two_periods(start_proc) -> None:  # type: ignore[no-untyped-def]
    """The EMS on wall-clock time, fed by the test at 1 Hz (its control period); a reader requesting
    the offered deadline (1.5 periods) and lease sees the kill within 2 periods."""
    from tracked_ems.ros import topics
    from tracked_ems_msgs.msg import GensetSetpoint

    listener = Listener({})
    try:
        cmd = node_cmd("ems")
        cmd[cmd.index("use_sim_time:=true")] = "use_sim_time:=false"
        ems = start_proc(cmd, name="ems")
        got: list[float] = []
        missed: list[float] = []
        alive: list[tuple[float, int]] = []
        from rclpy.event_handler import SubscriptionEventCallbacks

        events = SubscriptionEventCallbacks(
            deadline=lambda _info: missed.append(time.monotonic()),
            liveliness=lambda info: alive.append((time.monotonic(), info.alive_count)))
        listener.node.create_subscription(GensetSetpoint, topics.TOPIC_SETPOINT,
                                          lambda _msg: got.append(time.monotonic()),
                                          topics.qos_setpoint(topics.DEFAULT_CONTROL_PERIOD_S), event_callbacks=events)
        inputs = WallClockFeed(listener)
        listener.wait(inputs.subscribed, 30, "the EMS subscribed")
        wait_for(lambda: len(got) >= 3, 30, what="three setpoints", step=inputs.feed)
        ems.send_signal(signal.SIGKILL)
        killed = time.monotonic()
        wait_for(lambda: any(t > killed for t in missed), 5, what="a deadline miss after the kill", step=inputs.feed)
        miss_s = next(t for t in missed if t > killed) - killed
        since_last_s = next(t for t in missed if t > killed) - got[-1]
        period = topics.DEFAULT_CONTROL_PERIOD_S
        assert miss_s <= 2 * period, f"deadline miss {miss_s:.2f} s after the kill"
        wait_for(lambda: any(t > killed and n == 0 for t, n in alive), 5, what="liveliness lost", step=inputs.feed)
        lost_s = next(t for t, n in alive if t > killed and n == 0) - killed
        print(f"deadline miss {miss_s:.2f} s after SIGKILL ({since_last_s:.2f} s after the last setpoint; "
              f"bound {2 * period:.1f} s); liveliness lost {lost_s:.2f} s after it")
    finally:
        listener.close()
