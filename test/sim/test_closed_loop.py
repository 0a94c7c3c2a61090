"""The offline closed loop is the EMS controller stepped on what the plant measures."""

from __future__ import annotations

from dataclasses import replace

from tracked_ems.ems.controller import (
    BatteryInput,
    ControllerInputs,
    EmsController,
    ForecastInput,
    GensetInput,
    GridPlan,
    OdometryInput,
    RoutePosition,
    plan_horizon_steps,
)
from tracked_ems.ems.dp import load_dp_grid
from tracked_ems.ems.forecast import RoadEstimate
from tracked_ems.ems.mpc import Mpc, load_mpc_params
from tracked_ems.ems.rule import PowerFollowingRule
from tracked_ems.ems.supervisor import SupervisorParams
from tracked_ems.model.powertrain import load_powertrain
from tracked_ems.prediction.registry import load_predictor
from tracked_ems.prediction.windows import history_matrix_mps
from tracked_ems.sim.drivers import Drive, drive_scenario
from tracked_ems.sim.plant import Plant, RoadStep, StepRecord
from tracked_ems.sim.scenario import load_scenario
from tracked_ems.sim.strategies import run_mpc

PT = load_powertrain()
STEPS = 40


def short_drive() -> Drive:
    predictor = load_predictor("planned")
    horizon = plan_horizon_steps(predictor.horizon_steps, load_mpc_params().horizon_steps)
    drive = drive_scenario(load_scenario("stop_and_go"), horizon_steps=horizon)
    n = STEPS
    return replace(drive, t_s=drive.t_s[:n + 1], v_mps=drive.v_mps[:n + 1], s_m=drive.s_m[:n + 1],
                   grade_rad=drive.grade_rad[:n], rolling_resistance=drive.rolling_resistance[:n],
                   yaw_rate_radps=drive.yaw_rate_radps[:n], curvature_1pm=drive.curvature_1pm[:n],
                   plan_mps=drive.plan_mps[:n])


def test_offline_loop_equals_the_controller_called_step_by_step() -> None:
    drive = short_drive()
    assert drive.preview is not None  # a path: the route's road is previewed
    result = run_mpc(drive, PT, "planned", replace(load_mpc_params(), cost="terminal"))
    params = replace(load_mpc_params(), report_plan=False, cost="terminal")
    dt = drive.dt_s
    ctl = EmsController(PT, Mpc(PT, params, load_dp_grid(), dt), PowerFollowingRule(PT.genset),
                        SupervisorParams(control_period_s=dt), params.horizon_steps, flag_slow_solves=False)
    predictor = load_predictor("planned")
    history = history_matrix_mps(drive.v_mps, predictor.history_steps, drive.n_steps)
    plant = Plant(PT, dt)
    state = plant.initial_state(v_mps=float(drive.v_mps[0]))
    last: StepRecord | None = None
    for k in range(drive.n_steps):
        t = state.t_s
        v_forecast = predictor.predict_batch(history[k:k + 1], drive.plan_mps[k:k + 1, :predictor.horizon_steps])[0]
        inputs = ControllerInputs(
            t, OdometryInput(t, state.v_mps, 0.0 if last is None else last.yaw_rate_radps),
            BatteryInput(t, state.soc, None if last is None else last.p_batt_w),
            GensetInput(t, state.engine_speed_rpm, 0.0 if last is None else last.p_gen_w),
            ForecastInput(t, v_forecast, predictor.name), GridPlan(t, drive.plan_mps[k]),
            route=RoutePosition(drive.preview, state.distance_m))
        decision = ctl.step(inputs).decision
        assert decision.mode == result.modes[k], k
        road = RoadStep(float(drive.grade_rad[k]), float(drive.rolling_resistance[k]), float(drive.curvature_1pm[k]))
        state, last = plant.step(state, road, float(drive.v_mps[k + 1]), decision.setpoint)
        assert last == result.records[k], k
    assert state.soc == result.soc_final
    assert ctl.road != RoadEstimate(PT.params.vehicle.rolling_resistance)  # the estimate did move
