"""EMS fallbacks over real DDS: the predictor killed mid-run -> setpoints go on in the rule
mode within 2 s; the predictor restarted -> the MPC mode comes back."""

from __future__ import annotations

import signal
import time

import pytest
from graph_helpers import Listener, WallClockFeed, assert_setpoints_inside_limits, node_cmd
from helpers import wait_for

pytestmark = pytest.mark.integration
pytest.importorskip("tracked_ems_msgs.msg", reason="tracked_ems_msgs not built (run scripts/setup.sh)")

MODE_MPC, MODE_RULE = 0, 1


def test_predictor_killed_then_restarted(start_proc) -> None:  # type: ignore[no-untyped-def]
    from tracked_ems.ros.topics import TOPIC_SETPOINT
    from tracked_ems_msgs.msg import GensetSetpoint

    listener = Listener({TOPIC_SETPOINT: GensetSetpoint})
    try:
        predictor = node_cmd("velocity_predictor", predictor="markov")
        start_proc(node_cmd("ems"), name="ems")
        first = start_proc(predictor, name="velocity_predictor")
        start_proc(node_cmd("speed_planner"), name="speed_planner")
        start_proc(node_cmd("plant_sim", scenario="stop_and_go", rate=10.0), name="plant_sim")
        got = listener.msgs[TOPIC_SETPOINT]

        def modes_since(t0: float) -> list[int]:
            return [m.mode for t, m in got if t >= t0]

        listener.wait(lambda: modes_since(0.0)[-5:] == [MODE_MPC] * 5, 60, "five MPC setpoints")
        first.send_signal(signal.SIGKILL)
        killed = time.monotonic()
        listener.wait(lambda: MODE_RULE in modes_since(killed), 10, "a rule setpoint after the kill")
        fallback_s = next(t for t, m in got if t >= killed and m.mode == MODE_RULE) - killed
        assert fallback_s <= 2.0, f"fallback after {fallback_s:.2f} s"
        listener.wait(lambda: modes_since(killed).count(MODE_RULE) >= 3, 10, "setpoints going on in the rule mode")
        # one decision per control period; a period whose inputs the plant re-sent (it waits for a late
        # setpoint under load) gets the same setpoint again, never a different one
        by_stamp: dict[int, tuple[float, float, int]] = {}
        for _, m in got:
            key = (m.engine_speed_rpm, m.generator_torque_nm, m.mode)
            assert by_stamp.setdefault(m.header.stamp.sec, key) == key, "two different setpoints for one period"
        stamps = [m.header.stamp.sec for _, m in got]
        assert stamps == sorted(stamps), "setpoint stamps go backwards"

        restarted = time.monotonic()
        start_proc(predictor, name="velocity_predictor_again")
        listener.wait(lambda: modes_since(restarted)[-3:] == [MODE_MPC] * 3, 60, "MPC setpoints after the restart")
        assert_setpoints_inside_limits([m for _, m in got])
        print(f"fallback {fallback_s:.2f} s after the kill; MPC back "
              f"{next(t for t, m in got if t >= restarted and m.mode == MODE_MPC) - restarted:.2f} s after the restart")
        for proc in start_proc.procs:
            if proc is not first:
                assert proc.alive(), f"{proc.args[0]} died:\n{proc.tail()}"
    finally:
        listener.close()


def test_stale_odometry_holds_then_ramps_to_safe_idle(start_proc) -> None:  # type: ignore[no-untyped-def]
    """The EMS on wall-clock time, fed by the test at 1 Hz: odometry stops -> after 2 periods the
    last safe setpoint is held, 3 periods later the setpoint ramps to safe idle."""
    from tracked_ems.ros import topics
    from tracked_ems_msgs.msg import GensetSetpoint

    MODE_HOLD, MODE_SAFE_IDLE = 3, 4
    listener = Listener({topics.TOPIC_SETPOINT: GensetSetpoint})
    try:
        cmd = node_cmd("ems")
        cmd[cmd.index("use_sim_time:=true")] = "use_sim_time:=false"
        start_proc(cmd, name="ems")
        inputs = WallClockFeed(listener)
        listener.wait(inputs.subscribed, 30, "the EMS subscribed")
        got = listener.msgs[topics.TOPIC_SETPOINT]
        feed = inputs.feed
        wait_for(lambda: [m.mode for _, m in got][-2:] == [MODE_MPC] * 2, 30, what="MPC setpoints",
                 step=lambda: feed(True))
        stopped = time.monotonic()
        wait_for(lambda: MODE_HOLD in [m.mode for t, m in got if t > stopped], 10, what="hold",
                 step=lambda: feed(False))
        held = next(m for t, m in got if t > stopped and m.mode == MODE_HOLD)
        last_mpc = [m for t, m in got if m.mode == MODE_MPC][-1]
        assert (held.engine_speed_rpm, held.generator_torque_nm) == (last_mpc.engine_speed_rpm,
                                                                      last_mpc.generator_torque_nm)
        wait_for(lambda: MODE_SAFE_IDLE in [m.mode for t, m in got if t > stopped], 10, what="safe idle",
                 step=lambda: feed(False))
        hold_s = next(t for t, m in got if t > stopped and m.mode == MODE_HOLD) - stopped
        assert 1.5 <= hold_s <= 4.5, f"hold after {hold_s:.1f} s (state timeout 2 periods)"
        idle = [m for t, m in got if m.mode == MODE_SAFE_IDLE]
        assert all(b.generator_torque_nm <= a.generator_torque_nm for a, b in zip(idle, idle[1:]))
        assert_setpoints_inside_limits([m for _, m in got])
    finally:
        listener.close()
