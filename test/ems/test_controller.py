"""The EMS control step: supervisor fallbacks, horizon assembly, road estimate, solve budget."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from tracked_ems.ems.charge_plan import ChargePlan
from tracked_ems.ems.controller import (
    BatteryInput,
    ControllerInputs,
    EmsController,
    ForecastInput,
    GensetInput,
    GridPlan,
    OdometryInput,
    plan_horizon_steps,
)
from tracked_ems.ems.dp import load_dp_grid
from tracked_ems.ems.forecast import RoadEstimate, demand_forecast_w, estimate_road
from tracked_ems.ems.mpc import Mpc, load_mpc_params
from tracked_ems.ems.rule import PowerFollowingRule, RuleParams
from tracked_ems.ems.strategy import Decision, EmsInputs, Mode, RouteReference
from tracked_ems.ems.supervisor import SupervisorParams
from tracked_ems.model.genset import GensetSetpoint
from tracked_ems.model.powertrain import load_powertrain
from tracked_ems.prediction.params import load_predictor_params

PT = load_powertrain()
VEHICLE = PT.params.vehicle
H = 5
SETPOINT = GensetSetpoint(2000.0, 100.0)


class Recorder:
    """A strategy that keeps what it was asked and answers a fixed setpoint."""

    name = "recorder"

    def __init__(self, solve_time_s: float = 0.001) -> None:
        self.seen: list[EmsInputs] = []
        self.solve_time_s = solve_time_s

    def decide(self, inputs: EmsInputs, dt_s: float) -> Decision:
        self.seen.append(inputs)
        return Decision(SETPOINT, Mode.MPC, 20e3, solve_time_s=self.solve_time_s)


def controller(strategy: Recorder | None = None, flag_slow_solves: bool = True) -> tuple[EmsController, Recorder]:
    rec = strategy if strategy is not None else Recorder()
    return EmsController(PT, rec, PowerFollowingRule(PT.genset, RuleParams()), SupervisorParams(), H,
                         flag_slow_solves=flag_slow_solves), rec


def inputs(t_s: float, state_t_s: float | None = None, v_mps: float = 5.0, p_batt_w: float | None = 10e3,
           p_gen_w: float = 20e3, forecast: ForecastInput | None = None, plan: GridPlan | None = None,
           forecast_error: str = "") -> ControllerInputs:
    ts = t_s if state_t_s is None else state_t_s
    return ControllerInputs(t_s, OdometryInput(ts, v_mps, 0.0), BatteryInput(ts, 0.7, p_batt_w),
                            GensetInput(ts, 1800.0, p_gen_w), forecast, plan, forecast_error)


def forecast(t_s: float, *v: float) -> ForecastInput:
    return ForecastInput(t_s, np.array(v), "test")


def test_stale_state_holds_the_last_safe_setpoint_then_ramps_to_safe_idle() -> None:
    ctl, rec = controller()
    first = ctl.step(inputs(0.0, forecast=forecast(0.0, 5.0)))
    assert first.decision.mode == Mode.MPC and first.decision.setpoint == SETPOINT
    held = ctl.step(inputs(3.0, state_t_s=0.0, forecast=forecast(0.0, 5.0)))  # 3 periods > the 2 allowed
    assert held.decision.mode == Mode.HOLD and held.decision.setpoint == SETPOINT
    assert held.p_req_forecast_w.size == 0 and len(rec.seen) == 1
    idle = ctl.step(inputs(6.0, state_t_s=0.0))  # > 2 + 3 periods: safe idle, one period of ramp
    assert idle.decision.mode == Mode.SAFE_IDLE
    assert idle.decision.setpoint.generator_torque_nm == pytest.approx(100.0 - 50.0)
    lim = PT.params.limits
    assert idle.decision.setpoint.engine_speed_rpm == pytest.approx(
        max(2000.0 - lim.engine_speed_rate_max_rpm_per_s, lim.engine_speed_min_rpm))
    sp = idle.decision.setpoint
    assert idle.genset_power_w == pytest.approx(
        float(PT.genset.electric_power_w(sp.engine_speed_rpm, sp.generator_torque_nm)))


def test_no_state_at_all_is_safe_idle() -> None:
    ctl, _ = controller()
    out = ctl.step(ControllerInputs(0.0, None, None, None))
    assert out.decision.mode == Mode.SAFE_IDLE
    assert out.decision.setpoint == GensetSetpoint(PT.params.limits.engine_speed_min_rpm, 0.0)
    assert math.isfinite(out.genset_power_w)


def test_missing_forecast_falls_back_to_the_rule_on_the_plan() -> None:
    ctl, rec = controller()
    plan = GridPlan(0.0, np.array([6.0, 7.0, 7.0, 7.0, 7.0, 7.0]))
    out = ctl.step(inputs(0.0, plan=plan))
    assert out.decision.mode == Mode.FALLBACK_RULE and out.decision.reason == "no forecast yet"
    assert not rec.seen
    expected = demand_forecast_w(5.0, [6.0], 1.0, RoadEstimate(VEHICLE.rolling_resistance), VEHICLE)
    np.testing.assert_array_equal(out.p_req_forecast_w, expected)


def test_malformed_forecast_without_a_plan_follows_the_last_bus_power() -> None:
    ctl, rec = controller()
    out = ctl.step(inputs(0.0, forecast=forecast(0.0, 5.0), forecast_error="dt_s 0.5 s != 1 s"))
    assert out.decision.mode == Mode.FALLBACK_RULE and "malformed" in out.decision.reason
    np.testing.assert_array_equal(out.p_req_forecast_w, [10e3 + 20e3])
    assert not rec.seen


def test_horizon_is_the_forecast_then_the_plan_beyond_it() -> None:
    ctl, rec = controller()
    plan = GridPlan(0.0, np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]))
    out = ctl.step(inputs(0.0, forecast=forecast(0.0, 9.0, 8.0), plan=plan))
    road = RoadEstimate(VEHICLE.rolling_resistance)
    expected = demand_forecast_w(5.0, [9.0, 8.0, 3.0, 4.0, 5.0], 1.0, road, VEHICLE)
    np.testing.assert_array_equal(rec.seen[0].p_req_forecast_w, expected)
    np.testing.assert_array_equal(out.p_req_forecast_w, expected)
    assert out.decision.mode == Mode.MPC and out.decision.reason == ""


def test_an_old_forecast_is_shifted_and_says_so() -> None:
    ctl, rec = controller()
    plan = GridPlan(1.0, np.array([1.0, 2.0, 3.0, 4.0, 5.0]))
    out = ctl.step(inputs(1.0, forecast=forecast(0.0, 9.0, 8.0, 7.0), plan=plan))
    # one period old: its own steps 2 and 3 remain, the plan (made now) gives the rest
    speeds = [8.0, 7.0, 3.0, 4.0, 5.0]
    expected = demand_forecast_w(5.0, speeds, 1.0, RoadEstimate(VEHICLE.rolling_resistance), VEHICLE)
    np.testing.assert_array_equal(rec.seen[0].p_req_forecast_w, expected)
    assert out.decision.reason == "forecast 1 period(s) old, shifted"


def test_road_estimate_updates_only_on_consecutive_steps() -> None:
    ctl, _ = controller()
    default = RoadEstimate(VEHICLE.rolling_resistance)
    ctl.step(inputs(0.0, v_mps=5.0, forecast=forecast(0.0, 6.0)))
    assert ctl.road == default  # nothing measured yet
    ctl.step(inputs(1.0, v_mps=6.0, forecast=forecast(1.0, 6.0)))
    first = estimate_road(30e3, 5.0, 6.0, 1.0, 0.0, VEHICLE, default)
    assert ctl.road == first and first != default
    ctl.step(inputs(3.0, v_mps=4.0, p_batt_w=40e3, forecast=forecast(3.0, 6.0)))  # a period was skipped
    assert ctl.road == first
    ctl.step(inputs(4.0, v_mps=5.0, p_batt_w=15e3, forecast=forecast(4.0, 6.0)))
    assert ctl.road == estimate_road(35e3, 4.0, 5.0, 1.0, 0.0, VEHICLE, first)
    ctl.step(inputs(5.0, v_mps=6.0, p_batt_w=None, forecast=forecast(5.0, 6.0)))  # battery power unknown
    assert ctl.road == estimate_road(35e3, 4.0, 5.0, 1.0, 0.0, VEHICLE, first)


def test_the_oracle_demand_is_used_as_is() -> None:
    ctl, rec = controller()
    demand = np.array([1e3, 2e3, 3e3, 4e3, 5e3])
    ctl.step(inputs(0.0, forecast=ForecastInput(0.0, np.zeros(0), "oracle", p_req_w=demand)))
    np.testing.assert_array_equal(rec.seen[0].p_req_forecast_w, demand)


@pytest.mark.parametrize("flag", [True, False])
def test_a_slow_solve_is_flagged_only_when_asked(flag: bool) -> None:
    ctl, _ = controller(Recorder(solve_time_s=1.0), flag_slow_solves=flag)
    out = ctl.step(inputs(0.0, forecast=forecast(0.0, 5.0)))
    assert out.over_budget is flag
    assert out.decision.mode == (Mode.BEST_EFFORT if flag else Mode.MPC)


def test_plan_horizon_covers_the_predictor_and_the_mpc() -> None:
    assert plan_horizon_steps(10, 5) == 10 and plan_horizon_steps(3, 8) == 8
    configured = plan_horizon_steps()
    assert configured == max(load_predictor_params().horizon_steps, load_mpc_params().horizon_steps)
    assert plan_horizon_steps(mpc_horizon_steps=configured + 7) == configured + 7


def _plan(t_s: float, vehicle_s_m: float = 100.0) -> ChargePlan:
    s = np.array([0.0, 100.0, 200.0, 300.0])
    soc = np.array([0.6, 0.7, 0.8])
    cost = np.array([[10.0, 5.0, 1.0], [20.0, 10.0, 2.0], [40.0, 20.0, 4.0], [80.0, 40.0, 8.0]])
    return ChargePlan("route", t_s, t_s + 90.0, vehicle_s_m, s, soc, cost, np.full(4, 0.7))


def test_a_fresh_charge_plan_is_looked_up_where_the_horizon_ends() -> None:
    ctl, rec = controller()
    plan = _plan(0.0)
    ctl.step(replace(inputs(0.0, forecast=forecast(0.0, 5.0, 5.0, 5.0, 5.0, 5.0)), charge_plan=plan))
    # 10 m driven over the next step, then the horizon's 5 steps at 5 m/s: 100 + 10 + 25 m
    out = ctl.step(replace(inputs(1.0, forecast=forecast(1.0, 5.0, 5.0, 5.0, 5.0, 5.0), v_mps=15.0),
                           charge_plan=plan))
    seen = rec.seen[-1]
    assert seen.route is not None and seen.route_note == ""
    s_end = 100.0 + 0.5 * (5.0 + 15.0) + 0.5 * (15.0 + 5.0) + 4 * 5.0
    assert seen.route.s_m == pytest.approx(s_end) and seen.route.soc == pytest.approx(plan.planned_soc_at(s_end))
    assert out.decision.mode == Mode.MPC


def test_a_stale_or_missing_charge_plan_leaves_the_terminal_cost_and_says_why() -> None:
    ctl, rec = controller()
    ctl.step(inputs(0.0, forecast=forecast(0.0, 5.0)))
    assert rec.seen[-1].route is None and rec.seen[-1].route_note == "no charge plan"
    ctl.step(replace(inputs(100.0, forecast=forecast(100.0, 5.0)), charge_plan=_plan(0.0)))
    assert rec.seen[-1].route is None and "stale" in rec.seen[-1].route_note
    ctl.step(replace(inputs(101.0, forecast=forecast(101.0, 5.0)), charge_plan=_plan(50.0)))
    assert rec.seen[-1].route is None and "odometry" in rec.seen[-1].route_note


def test_mpc_route_cost_says_which_terminal_cost_it_used() -> None:
    params = replace(load_mpc_params(), cost="route", report_plan=False)
    mpc = Mpc(PT, params, load_dp_grid(), 1.0)
    demand = np.full(params.horizon_steps, 30e3)
    plain = mpc.decide(EmsInputs(0.0, 0.7, 1800.0, demand, None, "no charge plan"), 1.0)
    assert plain.mode == Mode.MPC and plain.reason == "terminal cost: no charge plan"
    # a plan that expects more charge where the horizon ends: the MPC charges harder than towards the target
    ahead = RouteReference(100.0, 0.72)
    routed = mpc.decide(EmsInputs(0.0, 0.7, 1800.0, demand, ahead), 1.0)
    assert routed.reason == "" and routed.p_gen_target_w > plain.p_gen_target_w
