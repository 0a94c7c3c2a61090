"""EMS fallbacks over real DDS: the predictor killed mid-run -> setpoints go on in the rule
mode within 2 s; the predictor restarted -> the MPC mode comes back."""

from __future__ import annotations

import signal
import time

import pytest
from graph_helpers import Listener, assert_setpoints_inside_limits, node_cmd

pytestmark = pytest.mark.integration
pytest.importorskip("tracked_ems_msgs.msg", reason="tracked_ems_msgs not built (run scripts/setup.sh)")

MODE_MPC, MODE_RULE = 0, 1


def test_predictor_killed_then_restarted(start_proc) -> None:  # type: ignore[no-untyped-def]
    from tracked_ems.nodes.common import TOPIC_SETPOINT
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
        stamps = [m.header.stamp.sec for _, m in got]
        assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps), "one setpoint per control period"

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
