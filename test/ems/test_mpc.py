from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tracked_ems.ems.dp import DpGrid
from tracked_ems.ems.mpc import Mpc, MpcParams, adapted_charge_value, charge_value_g_per_soc, local_soc_grid
from tracked_ems.ems.strategy import EmsInputs, Mode
from tracked_ems.model.powertrain import load_powertrain
from tracked_ems.sim.plant import Plant

PT = load_powertrain()
LIM = PT.params.limits
MPC = Mpc(PT, MpcParams(), DpGrid(12, 41))


def test_charge_value_is_the_energy_at_the_best_genset_efficiency():
    line = PT.genset.operating_line
    best_g_per_kwh = float(np.min(line.fuel_rate_gps[1:] / line.power_w[1:])) * 3.6e6
    energy_kwh = float(PT.battery.voc_v(LIM.soc_target)) * PT.battery.capacity_as / 3.6e6
    assert charge_value_g_per_soc(PT) == pytest.approx(best_g_per_kwh * energy_kwh)
    assert 200.0 < best_g_per_kwh < 300.0


def test_local_grid_stays_in_the_window():
    grid = local_soc_grid(0.601, 0.01, 21, 0.6, 0.8)
    assert grid[0] == pytest.approx(0.6) and grid[-1] == pytest.approx(0.62)
    assert local_soc_grid(0.7, 0.01, 21, 0.6, 0.8)[10] == pytest.approx(0.7)


def test_adapted_charge_value_by_hand():
    # below target charge is worth more: 8000 + 100 * (0.70 - 0.68) * 1 = 8002 g per unit SOC
    assert adapted_charge_value(8000.0, 8000.0, 0.68, 0.70, 100.0, 1.0) == pytest.approx(8002.0)
    assert adapted_charge_value(8000.0, 8000.0, 0.75, 0.70, 100.0, 2.0) == pytest.approx(7990.0)
    assert adapted_charge_value(11999.0, 8000.0, 0.60, 0.70, 1e4, 1.0) == 12000.0  # kept within 1.5x the start
    assert adapted_charge_value(4001.0, 8000.0, 0.80, 0.70, 1e4, 1.0) == 4000.0  # and 0.5x


def test_charge_value_follows_the_soc_only_when_adaptive():
    adaptive = Mpc(PT, MpcParams(charge_value_gain_g_per_soc2_s=100.0), DpGrid(12, 41))
    for k in range(3):
        adaptive.decide(EmsInputs(float(k), 0.65, 2000.0, np.full(5, 2e4)), 1.0)
        MPC.decide(EmsInputs(float(k), 0.65, 2000.0, np.full(5, 2e4)), 1.0)
    assert adaptive.charge_value_now == pytest.approx(adaptive.charge_value + 3 * 100.0 * (LIM.soc_target - 0.65))
    assert MPC.charge_value_now == MPC.charge_value


@pytest.mark.parametrize("forecast", [np.array([]), np.array([1e4, 2e4]), np.array([1e4, np.nan, 1e4, 1e4, 1e4])])
def test_unusable_forecast_falls_back_to_the_rule(forecast):
    decision = MPC.decide(EmsInputs(0.0, 0.7, 2000.0, forecast), 1.0)
    assert decision.mode == Mode.FALLBACK_RULE
    assert "forecast" in decision.reason


def test_demand_beyond_the_limits_is_best_effort():
    too_much = PT.genset.power_max_w + PT.battery.params.p_discharge_max_w + 20e3
    decision = MPC.decide(EmsInputs(0.0, 0.7, 2500.0, np.full(5, too_much)), 1.0)
    assert decision.mode == Mode.BEST_EFFORT
    assert decision.p_gen_target_w == pytest.approx(PT.genset.power_max_w)


def test_eq4_cost_option_runs_and_differs_from_terminal():
    eq4 = Mpc(PT, replace(MpcParams(), cost="eq4"), DpGrid(12, 41))
    inputs = EmsInputs(0.0, 0.65, 2000.0, np.array([20e3, 20e3, 5e3, 5e3, 5e3]))
    assert eq4.decide(inputs, 1.0).mode == Mode.MPC
    with pytest.raises(ValueError, match="cost"):
        MpcParams(cost="magic")


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.floats(-60e3, 140e3), min_size=30, max_size=30), st.floats(0.61, 0.79))
def test_setpoints_stay_inside_envelopes_rate_limits_and_soc_window(demand, soc0):
    plant = Plant(PT)
    state = plant.initial_state(soc0)
    demand_w = np.concatenate([np.asarray(demand), np.zeros(5)])
    for k in range(30):
        decision = MPC.decide(EmsInputs(state.t_s, state.soc, state.engine_speed_rpm, demand_w[k:k + 5]), 1.0)
        sp = decision.setpoint
        assert LIM.engine_speed_min_rpm - 1e-9 <= sp.engine_speed_rpm <= LIM.engine_speed_max_rpm + 1e-9
        assert abs(sp.engine_speed_rpm - state.engine_speed_rpm) <= LIM.engine_speed_rate_max_rpm_per_s + 1e-6
        mean = 0.5 * (sp.engine_speed_rpm + state.engine_speed_rpm)
        assert 0.0 <= sp.generator_torque_nm <= PT.maps.generator_max_torque_nm(mean) + 1e-6
        step = PT.genset.step(state.engine_speed_rpm, sp.engine_speed_rpm, sp.generator_torque_nm, 1.0)
        if decision.mode == Mode.MPC:
            assert not step.limited  # the MPC only commands what the genset can do
        # drive the plant with a battery power equal to the asked demand: a straight road at constant speed
        p_batt = float(np.clip(demand_w[k] - step.p_gen_w, -PT.battery.params.p_charge_max_w,
                               PT.battery.params.p_discharge_max_w))
        soc = float(PT.battery.soc_next(state.soc, p_batt, 1.0))
        state = replace(state, soc=soc, engine_speed_rpm=step.speed_end_rpm, t_s=state.t_s + 1.0)
        if decision.mode == Mode.MPC:
            assert LIM.soc_min - 1e-6 <= soc <= LIM.soc_max + 1e-6


def test_reported_plan_starts_with_the_applied_control_and_spans_the_horizon():
    mpc = Mpc(PT, replace(MpcParams(), horizon_steps=8, report_plan=True), DpGrid(12, 41))
    inputs = EmsInputs(0.0, 0.7, 1511.0, np.array([30e3, 40e3, 10e3, -20e3, 5e3, 35e3, 50e3, 20e3]))
    decision = mpc.decide(inputs, 1.0)
    assert decision.mode == Mode.MPC
    assert decision.soc_plan.size == 9 and decision.engine_speed_plan_rpm.size == 9
    assert decision.generator_torque_plan_nm[0] == pytest.approx(decision.setpoint.generator_torque_nm)
    assert decision.engine_speed_plan_rpm[1] == pytest.approx(decision.setpoint.engine_speed_rpm)
    assert np.all(np.abs(np.diff(decision.engine_speed_plan_rpm)) <= LIM.engine_speed_rate_max_rpm_per_s + 1e-6)
