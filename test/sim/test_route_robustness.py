"""A wrong route still pays: the route-aware MPC on a drive whose terrain and stops differ from the route.

The vehicle drives a course whose ground resistance is 1.5x the scenario's over its middle third
and whose stops last twice as long; the route it was sent along (and plans charge over) is the
scenario as written. The route never holds the ground resistance (the EMS estimates it), so the
third tests the estimate and the stops test the assumed dwell.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from tracked_ems.ems.mpc import load_mpc_params
from tracked_ems.experiments.strategy_eval import exact_dp_fuel_g
from tracked_ems.model.powertrain import load_powertrain
from tracked_ems.sim.drivers import drive_scenario, driver_for
from tracked_ems.sim.scenario import PathScenario, load_scenario
from tracked_ems.sim.strategies import run_mpc, run_rule

PT = load_powertrain()
TERRAIN_FACTOR = 1.5
DWELL_FACTOR = 2.0


def wrong_world(scenario: PathScenario) -> PathScenario:
    """The course as driven: resistance x1.5 over the middle third of its points, stops twice as long."""
    n = scenario.n_points
    rolling = (scenario.rolling_resistance if scenario.rolling_resistance is not None
               else np.full(n, PT.params.vehicle.rolling_resistance)).copy()
    rolling[n // 3: 2 * n // 3] *= TERRAIN_FACTOR
    return replace(scenario, rolling_resistance=rolling, stop_s=DWELL_FACTOR * scenario.stop_s)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["stop_and_go"])
def test_route_cost_closes_most_of_the_gap_on_a_wrong_route(name: str) -> None:
    scenario = load_scenario(name)
    assert isinstance(scenario, PathScenario) and scenario.stop_s.any()
    route = driver_for(scenario, 1.0, 5, 0, 1).route()  # what the mission plan says
    world = wrong_world(scenario)
    np.testing.assert_allclose(driver_for(world, 1.0, 5, 0, 1).route().dwell_s, DWELL_FACTOR * route.dwell_s)
    drive = replace(drive_scenario(world), route=route)
    rule = run_rule(drive, PT)
    mpc = run_mpc(drive, PT, "cnn_lstm", replace(load_mpc_params(), cost="route"))
    assert int(mpc.extra["charge_plans"]) > drive.duration_s / 60.0  # replanned as the drive departed
    rule_excess = rule.fuel_g - exact_dp_fuel_g(drive, PT, rule.soc_final)
    excess = mpc.fuel_g - exact_dp_fuel_g(drive, PT, mpc.soc_final)
    closed = 100.0 * (rule_excess - excess) / rule_excess
    print(f"{name}, wrong route: closes {closed:.1f} % of the rule->DP gap, SOC end {mpc.soc_final:.4f}")
    assert closed >= 90.0  # measured: 98.3 % (the route as written: 97.8 %)
