"""Scoring invariants: global DP is a lower bound at equal final SOC; MPC with the whole future = DP."""

from dataclasses import replace

import numpy as np
import pytest

from tracked_ems.ems.mpc import load_mpc_params
from tracked_ems.experiments.strategy_eval import exact_dp_fuel_g, score_scenario
from tracked_ems.model.powertrain import load_powertrain
from tracked_ems.sim.drivers import drive_scenario
from tracked_ems.sim.scenario import TraceScenario, load_scenario
from tracked_ems.sim.strategies import ORACLE, run_global_dp, run_mpc

PT = load_powertrain()
DP_GRID_TOLERANCE = 0.003  # refining the DP grid 2x changes fuel by less than this (README)


def short_trace(seconds: int = 150) -> TraceScenario:
    t = np.arange(seconds, dtype=float)
    v = np.clip(4.0 + 3.0 * np.sin(t / 12.0), 0.0, None) * (t > 5) * (t < seconds - 8)
    return TraceScenario("short", t, v, np.full_like(t, 0.02), "generated in test")


@pytest.fixture(scope="module")
def stop_and_go_score():
    # rule, ECMS, MPC with persistence and with the oracle, the route MPC, global DP: every kind of
    # run (another MPC predictor added ~8 s and checks nothing these do not). ECMS with 6 of its 12
    # bisections: its factor is not what these tests check (~8 s less).
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr("tracked_ems.sim.strategies.ECMS_BISECTIONS", 6)
        return score_scenario(load_scenario("stop_and_go"), PT, predictors=("persistence",),
                              route_predictors=(ORACLE,))


def test_global_dp_is_a_lower_bound_at_equal_final_soc(stop_and_go_score):
    for name, run in stop_and_go_score.runs.items():
        dp_fuel = stop_and_go_score.dp_fuel_at_soc[round(run.soc_final, 6)]
        assert dp_fuel <= run.fuel_g * (1 + DP_GRID_TOLERANCE), name


def test_every_run_holds_the_dc_bus_balance(stop_and_go_score):
    for name, run in stop_and_go_score.runs.items():
        assert run.summary()["power_balance_max_error_w"] < 1e-6, name


def test_table_scores_the_rule_and_dp_consistently(stop_and_go_score):
    table = stop_and_go_score.table()
    assert table["rule"]["gap_closed_pct"] == pytest.approx(0.0)
    assert table["global_dp"]["gap_to_dp_exact_pct"] == pytest.approx(0.0, abs=0.1)
    assert table["global_dp"]["gap_closed_pct"] == pytest.approx(100.0, abs=2.0)
    assert table["rule"]["gap_to_dp_exact_pct"] > 2.0  # stop-and-go leaves the rule well above the optimum
    for row in table.values():
        assert 0.6 <= row["soc_min"] <= row["soc_max"] <= 0.8
    assert table["mpc_route_oracle"]["cost"] == "route" and table["mpc_oracle"]["cost"] == "terminal"
    assert table["mpc_route_oracle"]["charge_plans"] >= stop_and_go_score.drive.duration_s / 30.0


def test_mpc_with_the_whole_future_equals_global_dp():
    # 100 s: more than one period of the speed wave; the MPC solves over the whole rest each step (n^2)
    drive = drive_scenario(short_trace(100), horizon_steps=5)
    dp = run_global_dp(drive, PT)
    mpc = run_mpc(drive, PT, "oracle", replace(load_mpc_params(), horizon_steps=drive.n_steps, soc_points=41))
    dp_at_mpc_soc = exact_dp_fuel_g(drive, PT, mpc.soc_final)
    assert mpc.fuel_g == pytest.approx(dp_at_mpc_soc, rel=0.01)
    assert dp.soc_final == pytest.approx(PT.params.limits.soc_initial, abs=2e-4)
