"""Offline closed loop: a driven scenario, a demand forecast, an EMS strategy and the plant.

The drive (what the vehicle does: planner + motion controller) does not depend on the
EMS (the traction motors' limit equals the battery's discharge limit, so any EMS can carry
the demand), so it is computed once per scenario and every strategy is scored on it.
Per step, the same core calls the node graph makes: forecast -> demand (eq. 13) ->
strategy -> plant.
"""

from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from tracked_ems.ems.forecast import RoadEstimate, demand_forecast_w, estimate_road
from tracked_ems.ems.strategy import EmsInputs, Mode, Strategy
from tracked_ems.errors import InputError
from tracked_ems.model.powertrain import Powertrain
from tracked_ems.model.vehicle import step_demand_w
from tracked_ems.prediction.base import Predictor
from tracked_ems.prediction.windows import history_matrix_mps
from tracked_ems.sim.drivers import Drive
from tracked_ems.sim.plant import Plant, RoadStep, StepRecord

FloatArray = NDArray[np.float64]


class DemandSource(Protocol):
    horizon_steps: int

    def demand_w(self, k: int, v_now_mps: float, road: RoadEstimate, powertrain: Powertrain,
                 dt_s: float, s_now_m: float = 0.0) -> FloatArray: ...


def drive_demand_w(drive: Drive, powertrain: Powertrain) -> FloatArray:
    """The bus demand of every step of the drive (what the plant will ask, eq. 13 at motor limits)."""
    return np.asarray(step_demand_w(drive.v_mps[:-1], drive.v_mps[1:], drive.dt_s, drive.grade_rad,
                                    drive.curvature_1pm, drive.rolling_resistance, powertrain.params.vehicle))


class OracleDemand:
    """The true future demand (perfect forecast), zero-padded past the end of the drive."""

    def __init__(self, drive: Drive, powertrain: Powertrain, horizon_steps: int) -> None:
        self.horizon_steps = horizon_steps
        self._padded = np.concatenate([drive_demand_w(drive, powertrain), np.zeros(horizon_steps)])

    def demand_w(self, k: int, v_now_mps: float, road: RoadEstimate, powertrain: Powertrain,
                 dt_s: float, s_now_m: float = 0.0) -> FloatArray:
        return self._padded[k:k + self.horizon_steps]


class PredictedDemand:
    """Demand from a velocity forecast: the predictor for its H_p steps, the plan beyond them.

    Forecasts depend only on the drive (speed history and plans), so they are computed in one
    batch; the live predictor node computes the same numbers one step at a time.
    """

    def __init__(self, drive: Drive, predictor: Predictor, horizon_steps: int) -> None:
        if drive.horizon_steps < max(horizon_steps, predictor.horizon_steps):
            raise InputError(f"drive has plans of {drive.horizon_steps} steps, need {horizon_steps} "
                             f"(MPC) and {predictor.horizon_steps} (predictor)")
        self.horizon_steps = horizon_steps
        self.predictor_name = predictor.name
        n_pred = predictor.horizon_steps
        history = history_matrix_mps(drive.v_mps, predictor.history_steps, drive.n_steps)
        speeds = predictor.predict_batch(history, drive.plan_mps[:, :n_pred])
        self.speeds_mps = np.concatenate([speeds, drive.plan_mps[:, n_pred:horizon_steps]], axis=1)[:, :horizon_steps]
        self.preview = drive.preview

    def demand_w(self, k: int, v_now_mps: float, road: RoadEstimate, powertrain: Powertrain,
                 dt_s: float, s_now_m: float = 0.0) -> FloatArray:
        return demand_forecast_w(v_now_mps, self.speeds_mps[k], dt_s, road, powertrain.params.vehicle,
                                 self.preview, s_now_m)


@dataclass
class RunResult:
    scenario: str
    strategy: str
    records: list[StepRecord]
    modes: list[Mode]
    solve_times_s: list[float]
    soc_final: float
    wall_s: float
    charge_value_g_per_soc: float
    extra: dict[str, object] = field(default_factory=dict)

    def column(self, name: str) -> FloatArray:
        return np.array([getattr(r, name) for r in self.records], dtype=float)

    @property
    def fuel_g(self) -> float:
        return float(np.sum(self.column("fuel_rate_gps") * self.column("dt_s")))

    @property
    def soc_initial(self) -> float:
        return self.records[0].soc

    def summary(self) -> dict[str, object]:
        soc = np.append(self.column("soc"), self.soc_final)
        balance = (self.column("p_gen_w") + self.column("p_batt_w") - self.column("p_req_w")
                   - self.column("p_brake_w"))
        solve = np.array(self.solve_times_s)
        return {
            "scenario": self.scenario,
            "strategy": self.strategy,
            "fuel_g": self.fuel_g,
            "fuel_equiv_g": fuel_equivalent_g(self.fuel_g, self.soc_initial, self.soc_final,
                                              self.charge_value_g_per_soc),
            "charge_value_g_per_soc": self.charge_value_g_per_soc,
            "soc_initial": self.soc_initial,
            "soc_final": self.soc_final,
            "soc_min": float(soc.min()),
            "soc_max": float(soc.max()),
            "distance_m": float(np.sum(self.column("v_mps") * self.column("dt_s"))),
            "duration_s": float(np.sum(self.column("dt_s"))),
            "steps": len(self.records),
            "wall_s": self.wall_s,
            "modes": {Mode(m).name.lower(): c for m, c in sorted(Counter(self.modes).items())},
            "speed_limited_steps": int(sum(r.speed_limited for r in self.records)),
            "power_balance_max_error_w": float(np.max(np.abs(balance))) if balance.size else 0.0,
            "solve_time_p50_s": float(np.median(solve)) if solve.size else 0.0,
            "solve_time_p99_s": float(np.percentile(solve, 99)) if solve.size else 0.0,
            **self.extra,
        }


def fuel_equivalent_g(fuel_g: float, soc_initial: float, soc_final: float, charge_value_g_per_soc: float) -> float:
    """SOC-corrected fuel: fuel + lambda (SOC_initial - SOC_final), lambda = fuel value of one unit of SOC."""
    return fuel_g + charge_value_g_per_soc * (soc_initial - soc_final)


def run_drive(drive: Drive, strategy: Strategy, demand: DemandSource, powertrain: Powertrain,
              charge_value_g_per_soc: float, soc_initial: float | None = None) -> RunResult:
    """Step the plant through the drive under ``strategy``."""
    started = time.perf_counter()
    dt = drive.dt_s
    plant = Plant(powertrain, dt)
    vehicle = powertrain.params.vehicle
    state = plant.initial_state(soc_initial, v_mps=float(drive.v_mps[0]))
    road = RoadEstimate(vehicle.rolling_resistance, 0.0)
    records: list[StepRecord] = []
    modes: list[Mode] = []
    solve: list[float] = []
    for k in range(drive.n_steps):
        forecast = demand.demand_w(k, state.v_mps, road, powertrain, dt, state.distance_m)
        tick = time.perf_counter()
        decision = strategy.decide(EmsInputs(state.t_s, state.soc, state.engine_speed_rpm, forecast), dt)
        solve.append(time.perf_counter() - tick)
        actual = RoadStep(float(drive.grade_rad[k]), float(drive.rolling_resistance[k]), float(drive.curvature_1pm[k]))
        v_start = state.v_mps
        state, record = plant.step(state, actual, float(drive.v_mps[k + 1]), decision.setpoint)
        # what an EMS on the vehicle can measure: genset + battery power (demand + friction braking)
        measured_bus_w = record.p_gen_w + record.p_batt_w
        road = estimate_road(measured_bus_w, v_start, state.v_mps, dt, record.yaw_rate_radps, vehicle, road)
        records.append(record)
        modes.append(decision.mode)
    if not records:
        raise InputError(f"{drive.name}: the drive has no steps")
    return RunResult(drive.name, strategy.name, records, modes, solve, state.soc, time.perf_counter() - started,
                     charge_value_g_per_soc)
