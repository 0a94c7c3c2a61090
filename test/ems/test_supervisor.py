"""The EMS fallback state machine: stale / malformed forecasts, stale vehicle state, solver budget."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from tracked_ems.ems.strategy import Decision, Mode
from tracked_ems.ems.supervisor import (
    Supervisor,
    SupervisorParams,
    forecast_horizon_mps,
    load_supervisor_params,
    ramp_towards,
    shift_forecast_mps,
)
from tracked_ems.model.genset import GensetSetpoint

IDLE_RPM = 1500.0
RATE_RPM_PER_S = 400.0


def make(**changes: float) -> Supervisor:
    return Supervisor(SupervisorParams(**changes), IDLE_RPM, RATE_RPM_PER_S)


def mpc_decision(speed: float = 2500.0, torque: float = 200.0, solve_s: float = 0.001) -> Decision:
    return Decision(GensetSetpoint(speed, torque), Mode.MPC, 50e3, solve_time_s=solve_s)


def test_config_section_loads():
    params = load_supervisor_params()
    assert params.forecast_timeout_periods == 2.0
    assert params.state_timeout_periods == 2.0


@pytest.mark.parametrize("name", ["control_period_s", "solve_budget_s", "idle_torque_ramp_nm_per_s"])
def test_non_positive_parameters_are_rejected(name):
    with pytest.raises(ValueError, match=name):
        SupervisorParams(**{name: 0.0})
    with pytest.raises(ValueError, match=name):
        SupervisorParams(**{name: math.nan})


def test_fresh_forecast_runs_the_mpc_unshifted():
    d = make().directive(10.0, state_t_s=10.0, forecast_t_s=10.0)
    assert (d.mode, d.forecast_age_steps, d.reason) == (Mode.MPC, 0, "")


def test_forecast_up_to_two_periods_old_is_shifted_then_rule():
    sup = make()
    assert sup.directive(11.0, 11.0, 10.0).forecast_age_steps == 1
    two = sup.directive(12.0, 12.0, 10.0)
    assert (two.mode, two.forecast_age_steps) == (Mode.MPC, 2)
    three = sup.directive(13.0, 13.0, 10.0)
    assert three.mode == Mode.FALLBACK_RULE
    assert "stale" in three.reason


def test_malformed_forecast_falls_back_and_a_good_one_brings_mpc_back():
    sup = make()
    bad = sup.directive(5.0, 5.0, 4.0, forecast_error="v_mps[2] is nan")
    assert bad.mode == Mode.FALLBACK_RULE and "nan" in bad.reason
    assert sup.directive(6.0, 6.0, 6.0).mode == Mode.MPC


def test_no_forecast_yet_is_rule():
    assert make().directive(0.0, 0.0, None).mode == Mode.FALLBACK_RULE


def test_forecast_from_the_future_is_not_trusted():
    assert make().directive(0.0, 0.0, 3.0).mode == Mode.FALLBACK_RULE


def test_stale_state_holds_the_last_safe_setpoint_then_ramps_to_idle():
    sup = make(hold_periods=3.0, idle_torque_ramp_nm_per_s=50.0)
    decision, over = sup.accept(mpc_decision(2500.0, 200.0), 10.0)
    assert not over and decision.mode == Mode.MPC
    # state last seen at t = 10: 2 periods later still fine, 3 periods -> hold
    assert sup.directive(12.0, 10.0, 12.0).mode == Mode.MPC
    hold = sup.directive(13.0, 10.0, 13.0)
    assert hold.mode == Mode.HOLD
    held = sup.command_without_controller(hold, 13.0)
    assert held.setpoint == GensetSetpoint(2500.0, 200.0) and held.mode == Mode.HOLD
    assert sup.directive(15.0, 10.0, 15.0).mode == Mode.HOLD  # 5 periods = timeout + hold
    idle = sup.directive(16.0, 10.0, 16.0)
    assert idle.mode == Mode.SAFE_IDLE
    first = sup.command_without_controller(idle, 16.0)
    # one period at 50 N m/s and 400 rpm/s from (2500 rpm, 200 N m)
    assert first.setpoint.generator_torque_nm == pytest.approx(150.0)
    assert first.setpoint.engine_speed_rpm == pytest.approx(2100.0)
    second = sup.command_without_controller(idle, 17.0)
    assert second.setpoint.generator_torque_nm == pytest.approx(100.0)
    assert second.setpoint.engine_speed_rpm == pytest.approx(1700.0)
    later = [sup.command_without_controller(idle, 18.0 + k) for k in range(5)]
    assert later[-1].setpoint == GensetSetpoint(IDLE_RPM, 0.0)


def test_never_seen_state_is_safe_idle_and_hold_without_a_safe_setpoint_is_idle():
    sup = make()
    d = sup.directive(0.0, None, None)
    assert d.mode == Mode.SAFE_IDLE
    assert sup.command_without_controller(d, 0.0).setpoint == GensetSetpoint(IDLE_RPM, 0.0)
    hold = sup.directive(3.0, 0.0, None)
    assert hold.mode == Mode.HOLD
    assert sup.command_without_controller(hold, 3.0).setpoint == GensetSetpoint(IDLE_RPM, 0.0)


def test_controller_modes_need_a_controller():
    sup = make()
    with pytest.raises(ValueError, match="MPC"):
        sup.command_without_controller(sup.directive(0.0, 0.0, 0.0), 0.0)


def test_solve_over_budget_is_flagged_best_effort_with_the_same_setpoint():
    sup = make(solve_budget_s=0.05)
    decision, over = sup.accept(mpc_decision(solve_s=0.08), 1.0)
    assert over and decision.mode == Mode.BEST_EFFORT
    assert decision.setpoint == GensetSetpoint(2500.0, 200.0)
    assert "budget" in decision.reason
    ok, over_ok = sup.accept(mpc_decision(solve_s=0.01), 2.0)
    assert not over_ok and ok.mode == Mode.MPC


def test_rule_decisions_are_never_flagged():
    sup = make(solve_budget_s=0.001)
    rule = Decision(GensetSetpoint(2000.0, 50.0), Mode.FALLBACK_RULE, 10e3, solve_time_s=1.0)
    decision, over = sup.accept(rule, 0.0)
    assert not over and decision.mode == Mode.FALLBACK_RULE


def test_shift_forecast_by_hand():
    v = [1.0, 2.0, 3.0, 4.0, 5.0]
    assert shift_forecast_mps(v, 0, 5).tolist() == v
    assert shift_forecast_mps(v, 2, 5).tolist() == [3.0, 4.0, 5.0, 5.0, 5.0]
    assert shift_forecast_mps(v, 9, 3).tolist() == [5.0, 5.0, 5.0]
    assert shift_forecast_mps(v, 0, 7).tolist() == [1.0, 2.0, 3.0, 4.0, 5.0, 5.0, 5.0]
    with pytest.raises(ValueError, match="empty"):
        shift_forecast_mps([], 0, 5)


@given(st.floats(-1e4, 1e4), st.floats(-1e4, 1e4), st.floats(0.0, 1e3))
def test_ramp_never_overshoots(value, target, step):
    out = ramp_towards(value, target, step)
    assert abs(out - value) <= step + 1e-9
    assert abs(out - target) <= abs(value - target) + 1e-9


@given(st.lists(st.floats(0.0, 20.0), min_size=1, max_size=10), st.integers(0, 12), st.integers(1, 12))
def test_shifted_forecast_has_the_horizon_and_only_forecast_values(v, age, n):
    out = shift_forecast_mps(v, age, n)
    assert out.shape == (n,)
    assert set(np.unique(out)) <= set(v)


def test_forecast_horizon_uses_the_plan_beyond_the_predictor():
    forecast, plan = [1.0, 2.0, 3.0], [9.0, 9.5, 10.0, 10.5, 11.0, 11.5]
    assert forecast_horizon_mps(forecast, 0, 5, plan).tolist() == [1.0, 2.0, 3.0, 10.5, 11.0]
    assert forecast_horizon_mps(forecast, 1, 5, plan).tolist() == [2.0, 3.0, 10.0, 10.5, 11.0]
    assert forecast_horizon_mps(forecast, 0, 3, plan).tolist() == [1.0, 2.0, 3.0]
    assert forecast_horizon_mps(forecast, 0, 5).tolist() == [1.0, 2.0, 3.0, 3.0, 3.0]
    with pytest.raises(ValueError, match="plan"):
        forecast_horizon_mps(forecast, 0, 5, plan[:4])
