"""ECMS with a constant equivalence factor: each step minimises fuel + s * lambda * (-dSOC).

lambda is the fuel value of one unit of SOC (``mpc.charge_value_g_per_soc``); the factor s
is tuned per scenario for charge sustenance by the caller (see ``sim.evaluate``), and every
report says so. The one-step minimisation runs on the DP engine with a linear cost-to-go.
"""

from __future__ import annotations

import numpy as np

from tracked_ems.ems.dp import DpEngine, DpGrid
from tracked_ems.ems.strategy import Decision, EmsInputs, Mode
from tracked_ems.model.genset import GensetSetpoint
from tracked_ems.model.powertrain import Powertrain


class Ecms:
    name = "ecms"

    def __init__(self, powertrain: Powertrain, equivalence_factor: float, charge_value_g_per_soc: float,
                 grid: DpGrid, dt_s: float = 1.0) -> None:
        if not equivalence_factor > 0:
            raise ValueError(f"ECMS equivalence factor must be > 0, got {equivalence_factor}")
        self.engine = DpEngine(powertrain, grid, dt_s)
        self.equivalence_factor = equivalence_factor
        lim = powertrain.params.limits
        self.soc_grid = np.array([lim.soc_min, lim.soc_max])
        price = equivalence_factor * charge_value_g_per_soc
        self.values = np.repeat((-price * (self.soc_grid - lim.soc_target))[:, None],
                                self.engine.speed_grid_rpm.size, axis=1)

    def decide(self, inputs: EmsInputs, dt_s: float) -> Decision:
        p_req = float(inputs.p_req_forecast_w[0]) if inputs.p_req_forecast_w.size else 0.0
        choice = self.engine.decide(self.values, self.soc_grid, p_req, inputs.soc, inputs.engine_speed_rpm)
        if choice is None:
            gs = self.engine.powertrain.genset
            setpoint = gs.setpoint_for_power(inputs.engine_speed_rpm, gs.power_max_w, dt_s)
            return Decision(setpoint, Mode.BEST_EFFORT, gs.power_max_w, reason="no feasible control")
        return Decision(GensetSetpoint(choice.end_speed_rpm, choice.generator_torque_nm), Mode.MPC, choice.p_gen_w,
                        cost_fuel_g=choice.fuel_g)
