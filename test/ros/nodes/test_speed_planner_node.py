"""The speed_planner node's planning, called in-process (no DDS): its plans from the plant
simulator's local path equal the offline driver's own plans, stop, dwell and all."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("tracked_ems_msgs.msg", reason="tracked_ems_msgs not built (run scripts/setup.sh)")

from tracked_ems.planning.resample import planned_speeds_mps  # noqa: E402
from tracked_ems.ros import convert  # noqa: E402


@pytest.fixture(scope="module")
def planner_node():
    import rclpy

    from tracked_ems.ros.nodes.speed_planner_node import SpeedPlannerNode

    rclpy.init(args=[])
    node = SpeedPlannerNode()
    node.start()
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def test_node_plans_equal_the_drivers_own(planner_node) -> None:  # type: ignore[no-untyped-def]
    """Through the messages plant_sim sends (path, attributes, odometry), the node's plans are the
    driver's own to float precision: a start, the first stop, its
    15 s dwell and the departure."""
    from tracked_ems.sim.drivers import PathDriver
    from tracked_ems.sim.scenario import load_scenario

    node = planner_node
    sent: list[object] = []
    node.publish = lambda _pub, msg: sent.append(msg)
    driver = PathDriver(load_scenario("stop_and_go"), horizon_steps=20)
    state, path, dwelt, worst = driver.initial_state(), None, 0, 0.0
    for _ in range(60):
        lp = driver.local_path(state, 300.0, 10.0)
        if path is None or (lp.s_end_m, lp.ends_at_stop) != (path.s_end_m, path.ends_at_stop):
            path = lp
            attrs = convert.PathAttributes(state.t_s, lp.s_m, lp.curvature_1pm, lp.v_max_mps, lp.grade_rad)
            node.on_attributes(convert.path_attributes_msg(attrs, "map"))
            node.on_path(convert.path_msg(lp.x_m, lp.y_m, state.t_s, "map", state.t_s + lp.wait_s))
        x, y, yaw = driver.pose_at(state.s_m)
        node.on_odom(convert.odom_msg(state.t_s, x, y, yaw, state.v_mps, state.yaw_rate_radps, "map", "base_link"))
        sample = convert.speed_profile_from_msg(sent[-1])
        assert sample.t_s == state.t_s
        own = driver.plan_speeds_mps(state)
        got = planned_speeds_mps(sample.profile, state.t_s - sample.t_s, 1.0, 20)
        worst = max(worst, float(np.max(np.abs(got - own))))
        dwelt += state.dwell_left_s > 0.0
        state = driver.step(state, own)
    assert dwelt >= 10, "the run should include the first stop's dwell"
    assert worst < 1e-9


def test_node_replans_only_when_its_inputs_changed(planner_node, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """A vehicle standing on its path: one plan, sent again every cycle (stamped anew, the same
    profile bit for bit); moving, or a new path, plans again."""
    import tracked_ems.planning.local_planner as local_planner

    calls: list[int] = []
    real = local_planner.plan_speed
    monkeypatch.setattr(local_planner, "plan_speed", lambda *a, **k: calls.append(1) or real(*a, **k))
    node = planner_node
    sent: list[object] = []
    node.publish = lambda _pub, msg: sent.append(msg)
    x = np.arange(0.0, 200.0, 2.0)

    def odom(t_s: float, x_m: float, v_mps: float = 0.0) -> object:
        return convert.odom_msg(t_s, x_m, 0.0, 0.0, v_mps, 0.0, "map", "base_link")

    node.on_path(convert.path_msg(x, np.zeros_like(x), 1000.0, "map"))
    for t in range(1000, 1006):
        node.on_odom(odom(float(t), 10.0))
    assert len(calls) == 1 and len(sent) == 6
    profiles = [convert.speed_profile_from_msg(msg) for msg in sent]
    assert [p.t_s for p in profiles] == [float(t) for t in range(1000, 1006)]
    assert len({(p.profile.v_mps.tobytes(), p.profile.t_s.tobytes(), p.profile.s_m.tobytes()) for p in profiles}) == 1
    node.on_odom(odom(1006.0, 12.0))  # moved
    assert len(calls) == 2
    node.on_odom(odom(1007.0, 12.0, 0.5))  # moving
    assert len(calls) == 3
    node.on_path(convert.path_msg(x, np.zeros_like(x), 1008.0, "map"))  # the same points, a new path
    node.on_odom(odom(1008.0, 12.0, 0.5))
    assert len(calls) == 4 and len(sent) == 9
