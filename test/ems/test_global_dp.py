"""ems/global_dp.py: the lower bound. Hand-computed cases and DP <= rule, ECMS at the same final SOC."""

import numpy as np
import pytest

from tracked_ems.ems.dp import DpGrid
from tracked_ems.ems.global_dp import GlobalDp, GlobalDpParams, soc_grid_with
from tracked_ems.ems.strategy import EmsInputs
from tracked_ems.model.powertrain import load_powertrain
from tracked_ems.sim.drivers import drive_scenario
from tracked_ems.sim.scenario import TraceScenario
from tracked_ems.sim.strategies import run_ecms, run_global_dp, run_rule

PT = load_powertrain()
LIM = PT.params.limits
GRID = DpGrid(speed_points=12, power_points=41)
PARAMS = GlobalDpParams(soc_points=41, coarse_soc_points=11)
DP_GRID_TOLERANCE = 0.003  # refining the DP grid 2x changes fuel by less than this (README)


def test_soc_grid_holds_the_final_soc_as_a_node() -> None:
    np.testing.assert_allclose(soc_grid_with(0.6, 0.8, 5, 0.72), [0.6, 0.65, 0.7, 0.72, 0.75, 0.8])
    np.testing.assert_allclose(soc_grid_with(0.6, 0.8, 5, 0.7), [0.6, 0.65, 0.7, 0.75, 0.8])  # merged
    np.testing.assert_allclose(soc_grid_with(0.6, 0.8, 3, 0.9), [0.6, 0.7, 0.8])  # clamped into the window


@pytest.mark.parametrize(
    "bad",
    [{"soc_points": 2}, {"coarse_soc_points": 2}, {"band_margin_soc": 0.0}, {"terminal_penalty_g_per_soc": 0.0}],
)
def test_bad_params_are_refused(bad: dict[str, float]) -> None:
    with pytest.raises(ValueError):
        GlobalDpParams(**bad)  # type: ignore[arg-type]


def test_final_soc_outside_the_window_is_refused() -> None:
    with pytest.raises(ValueError, match="outside the window"):
        GlobalDp(PT, np.zeros(5), LIM.soc_max + 0.01, grid=GRID, params=PARAMS)


def test_no_demand_at_equal_soc_idles_the_whole_way() -> None:
    """Nothing to deliver, SOC to end where it started: charging then discharging only loses energy,
    so the optimum idles at the lowest speed; fuel = N x the fuel rate there at zero torque."""
    n = 20
    dp = GlobalDp(PT, np.zeros(n), LIM.soc_initial, grid=GRID, params=PARAMS)
    idle_gps = float(PT.genset.fuel_rate_gps(LIM.engine_speed_min_rpm, 0.0))
    assert dp.path.feasible
    np.testing.assert_allclose(dp.path.p_gen_w, 0.0, atol=1e-6)
    np.testing.assert_allclose(dp.path.engine_speed_rpm, LIM.engine_speed_min_rpm)
    assert float(np.sum(dp.path.fuel_g)) == pytest.approx(n * idle_gps, rel=1e-6)
    assert dp.path.soc[-1] == pytest.approx(LIM.soc_initial, abs=1e-9)
    decision = dp.decide(EmsInputs(0.0, LIM.soc_initial, LIM.engine_speed_min_rpm, np.zeros(1)), 1.0)
    assert decision.p_gen_target_w == pytest.approx(0.0, abs=1e-6)


def test_each_final_soc_is_met_and_more_charge_costs_more_fuel() -> None:
    demand = np.full(30, 15e3)
    targets = (LIM.soc_initial - 0.002, LIM.soc_initial, LIM.soc_initial + 0.002)
    runs = [GlobalDp(PT, demand, target, grid=GRID, params=PARAMS) for target in targets]
    for target, dp in zip(targets, runs):
        assert dp.path.soc[-1] == pytest.approx(target, abs=2e-4)
    fuel = [float(np.sum(dp.path.fuel_g)) for dp in runs]
    assert fuel[0] < fuel[1] < fuel[2]


def short_trace(seconds: int = 100) -> TraceScenario:
    t = np.arange(seconds, dtype=float)
    v = np.clip(4.0 + 3.0 * np.sin(t / 9.0), 0.0, None) * (t > 5) * (t < seconds - 8)
    return TraceScenario("short", t, v, np.full_like(t, 0.02), "generated in test")


@pytest.fixture(scope="module")
def drive():  # type: ignore[no-untyped-def]
    return drive_scenario(short_trace(), horizon_steps=5)


@pytest.mark.parametrize("baseline", [run_rule, run_ecms])
def test_global_dp_uses_no_more_fuel_than_a_baseline_at_its_final_soc(drive, baseline) -> None:  # type: ignore[no-untyped-def]
    run = baseline(drive, PT)
    dp = run_global_dp(drive, PT, soc_final=run.soc_final, grid=GRID, params=PARAMS)
    assert dp.soc_final == pytest.approx(run.soc_final, abs=5e-4)
    assert dp.fuel_g <= run.fuel_g * (1 + DP_GRID_TOLERANCE)
