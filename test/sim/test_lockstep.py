"""sim.lockstep: the plant simulator's wait for the graph and its simulated vehicle, without ROS."""

from __future__ import annotations

import numpy as np
import pytest

from tracked_ems.ems.strategy import Mode
from tracked_ems.model.genset import GensetSetpoint
from tracked_ems.model.powertrain import load_powertrain
from tracked_ems.planning.resample import profile_from_speeds
from tracked_ems.sim.drivers import LocalPath, drive_scenario
from tracked_ems.sim.lockstep import (
    Action,
    LockstepTiming,
    LockstepVehicle,
    StepWait,
    WaitLimits,
    next_action,
    path_changed,
    publish_due_s,
)
from tracked_ems.sim.scenario import TraceScenario, load_scenario

LIMITS = WaitLimits(setpoint_timeout_s=2.0, republish_s=0.5, profile_wait_s=0.3)
TIMING = LockstepTiming(dt_s=1.0, rate=10.0, startup_wait_s=60.0, step_timeout_s=2.0, republish_s=0.5,
                        profile_wait_s=0.3)


@pytest.mark.parametrize(
    ("now_s", "last_send_s", "setpoint_at_s", "waiting_for_profile", "expected"),
    [
        (10.2, 10.0, None, False, (Action.WAIT, 10.5)),  # next re-send
        (11.9, 11.6, None, False, (Action.WAIT, 12.0)),  # the timeout comes before the next re-send
        (10.5, 10.0, None, False, (Action.RESEND, 10.5)),
        (12.0, 11.5, None, False, (Action.RESEND, 12.0)),  # at the timeout itself: still waiting
        (12.01, 11.5, None, False, (Action.TIMED_OUT, 12.01)),
        (10.4, 10.0, 10.3, True, (Action.WAIT_FOR_PROFILE, 10.6)),
        (10.7, 10.0, 10.3, True, (Action.ADVANCE, 10.7)),  # the profile is late: the driver's own plan
        (10.4, 10.0, 10.3, False, (Action.ADVANCE, 10.4)),
    ],
)
def test_next_action(now_s: float, last_send_s: float, setpoint_at_s: float | None, waiting_for_profile: bool,
                     expected: tuple[Action, float]) -> None:
    action, wake_at = next_action(now_s, 10.0, last_send_s, setpoint_at_s, waiting_for_profile, LIMITS)
    assert (action, wake_at) == (expected[0], pytest.approx(expected[1]))


def test_publish_due_follows_the_rate_from_step_zero() -> None:
    assert publish_due_s(100.0, 5.0, 1.0, 10.0, now_s=103.0) == pytest.approx(100.4)  # step 5 at 0.4 s
    assert publish_due_s(100.0, 5.0, 1.0, 0.0, now_s=103.0) == 103.0  # as fast as possible


def test_step_wait_schedules_records_and_clears() -> None:
    wait = StepWait(TIMING, started_s=49.0)
    assert wait.stepping_s(49.5) == 0.5
    wait.sent(50.0, first=True)
    assert wait.next_action(50.1, first_step=True, waiting_for_profile=False) == (Action.WAIT, 50.5)
    assert wait.next_action(70.0, first_step=True, waiting_for_profile=False)[0] is Action.RESEND  # 60 s startup
    assert wait.next_action(70.0, first_step=False, waiting_for_profile=False)[0] is Action.TIMED_OUT
    wait.setpoint_arrived(50.25)
    wait.advanced(50.3, sim_elapsed_s=1.0, ended=False)  # step 0 -> 1: step 1 is due at once
    assert wait.response_s == [pytest.approx(0.25)] and wait.anchor_s == 50.3
    assert wait.stepping_s(51.3) == pytest.approx(1.0)
    assert wait.next_action(50.31, first_step=False, waiting_for_profile=False) == (Action.PUBLISH, 50.31)
    wait.sent(50.31, first=True)
    assert wait.publish_at_s is None and wait.setpoint_at_s is None
    wait.advanced(50.32, sim_elapsed_s=2.0, ended=False)  # timed out: no response time; anchor kept
    assert len(wait.response_s) == 1 and wait.anchor_s == 50.3
    assert wait.next_action(50.35, first_step=False, waiting_for_profile=False) == (Action.WAIT, pytest.approx(50.4))
    wait.sent(50.35, first=True)
    wait.sent(50.9, first=False)  # a re-send keeps the step's start
    assert (wait.sent_at_s, wait.last_send_s) == (50.35, 50.9)
    wait.setpoint_arrived(50.95)
    wait.advanced(51.0, sim_elapsed_s=3.0, ended=True)
    assert wait.publish_at_s is None and wait.response_s[-1] == pytest.approx(0.6)


def _path(s_end_m: float, ends_at_stop: bool) -> LocalPath:
    s = np.array([s_end_m - 10.0, s_end_m])
    return LocalPath(s, np.zeros(2), s, np.zeros(2), None, np.zeros(2), ends_at_stop)


def test_path_changed() -> None:
    stop = _path(100.0, True)
    assert path_changed(None, stop, 0.0, 0.0, 50.0, 1e-6)
    assert not path_changed(stop, _path(100.0, True), 40.0, 0.0, 50.0, 1e-6)  # same stop: driven far, no news
    assert path_changed(stop, _path(180.0, True), 1.0, 0.0, 50.0, 1e-6)  # the next stop
    assert path_changed(stop, _path(300.0, False), 1.0, 0.0, 50.0, 1e-6)
    open_path = _path(300.0, False)
    assert not path_changed(open_path, _path(310.0, False), 49.0, 0.0, 50.0, 1e-6)
    assert path_changed(open_path, _path(310.0, False), 50.0, 0.0, 50.0, 1e-6)


def test_vehicle_on_its_own_plans_drives_as_the_offline_driver() -> None:
    """Stepped with no answers (the last setpoint held, the driver's own plan), the lockstep vehicle
    moves exactly as ``drive_scenario``; records one row per step; ends at the scenario's end."""
    scenario = load_scenario("stop_and_go")
    vehicle = LockstepVehicle(scenario, load_powertrain(), 1.0, 5, 0, 1, follow_planner=True)
    offline = drive_scenario(scenario, 1.0, 5, 0, 1)
    before = vehicle.reported()
    assert (before.p_batt_w, before.engine_torque_nm, before.fuel_rate_gps) == (0.0, 0.0, 0.0)
    assert vehicle.on_path and vehicle.follows_planner
    speeds = [vehicle.drive.v_mps]
    while not vehicle.ended(0.0, 1e-6):
        vehicle.step(None, None)
        speeds.append(vehicle.drive.v_mps)
    np.testing.assert_array_equal(speeds, offline.v_mps)
    assert len(vehicle.records) == offline.n_steps and vehicle.modes == [Mode.SAFE_IDLE] * offline.n_steps
    result = vehicle.result("mpc_graph", 1.0, 0.0)
    assert result.soc_final == vehicle.state.soc and result.fuel_g > 0.0


def test_vehicle_follows_a_received_profile_and_the_setpoint() -> None:
    """A trace scenario: the profile it publishes itself, fed back as the planner's, gives the same
    step as its own plan; the setpoint and mode received are the ones applied and recorded."""
    t = np.arange(0.0, 30.0, 1.0)
    trace = TraceScenario("ramp", t, np.minimum(0.5 * t, 6.0), np.zeros_like(t), "test")
    own = LockstepVehicle(trace, load_powertrain(), 1.0, 5, 0, 1, follow_planner=True)
    fed = LockstepVehicle(trace, load_powertrain(), 1.0, 5, 0, 1, follow_planner=True)
    assert not fed.on_path and not fed.follows_planner  # a trace is its own plan
    command = (GensetSetpoint(2000.0, -100.0), Mode.MPC)
    for _ in range(3):
        plan = fed.trace_plan_mps()
        assert plan is not None
        own.step(command, None)
        fed.step(command, (profile_from_speeds(plan, 1.0), fed.t_s))
        assert fed.drive == own.drive
    assert fed.mode is Mode.MPC and fed.setpoint == command[0] and fed.records == own.records
    assert fed.ended(3.0, 1e-6) and not fed.ended(4.0, 1e-6) and not fed.ended(0.0, 1e-6)
    reported = fed.reported()
    assert (reported.x_m, reported.y_m, reported.yaw_rad) == (fed.drive.s_m, 0.0, 0.0)
    assert reported.p_batt_w == fed.records[-1].p_batt_w
