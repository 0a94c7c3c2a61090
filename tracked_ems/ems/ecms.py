"""ECMS with a constant equivalence factor s (Paganelli style), the second baseline.

Each step it picks the genset power P on the fuel-optimal operating line minimising
fuel(P) dt + s lambda (SOC - SOC_next(P)), with SOC_next from eq. (14) + (6) and lambda
the fuel value of one unit of SOC; the speed then heads for the line's speed for P within
the rate limit, as the rule does. s is tuned per scenario for charge sustenance by the
caller (``sim.strategies.run_ecms``) and reported with the result.
"""

from __future__ import annotations

import numpy as np

from tracked_ems.ems.dp import DpEngine, DpGrid
from tracked_ems.ems.strategy import Decision, EmsInputs, Mode, best_effort
from tracked_ems.errors import InputError
from tracked_ems.model.powertrain import Powertrain


class Ecms:
    name = "ecms"

    def __init__(self, powertrain: Powertrain, equivalence_factor: float, charge_value_g_per_soc: float,
                 grid: DpGrid, dt_s: float = 1.0) -> None:
        if not equivalence_factor > 0:
            raise InputError(f"ECMS equivalence factor must be > 0, got {equivalence_factor}")
        self.engine = DpEngine(powertrain, grid, dt_s)
        self.equivalence_factor = equivalence_factor
        self.price_g_per_soc = equivalence_factor * charge_value_g_per_soc
        self.fuel_g = powertrain.genset.operating_line.fuel_for_power_gps(self.engine.power_grid_w) * dt_s

    def decide(self, inputs: EmsInputs, dt_s: float) -> Decision:
        genset = self.engine.powertrain.genset
        p_req = float(inputs.p_req_forecast_w[0]) if inputs.p_req_forecast_w.size else 0.0
        soc_next = self.engine.battery_step(np.array([inputs.soc]), p_req)[0]
        cost = self.fuel_g + self.price_g_per_soc * (inputs.soc - soc_next)
        cost = np.where(np.isnan(cost), np.inf, cost)
        best = int(np.argmin(cost))
        if not np.isfinite(cost[best]):
            return best_effort(genset, inputs.engine_speed_rpm, dt_s, "no feasible power level")
        target = float(self.engine.power_grid_w[best])
        return Decision(genset.setpoint_for_power(inputs.engine_speed_rpm, target, dt_s), Mode.ECMS, target,
                        cost_fuel_g=float(self.fuel_g[best]))
