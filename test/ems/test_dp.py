import numpy as np
import pytest

from tracked_ems.ems.dp import INFEASIBLE_COST, DpEngine, DpGrid, StageCost
from tracked_ems.model.powertrain import load_powertrain

PT = load_powertrain()
GRID = DpGrid(speed_points=12, power_points=41)
ENGINE = DpEngine(PT, GRID)
SOC_GRID = np.linspace(0.6, 0.8, 21)


def brute_force_one_stage(soc, speed_rpm, p_req_w, price_g_per_soc):
    """Every (end speed, power) pair through the plant's genset step and battery: the cheapest cost."""
    gs, bat, lim = PT.genset, PT.battery, PT.params.limits
    best = np.inf
    for end in ENGINE.speed_grid_rpm:
        if abs(end - speed_rpm) > lim.engine_speed_rate_max_rpm_per_s + 1e-6:
            continue
        mean = 0.5 * (speed_rpm + end)
        for p in ENGINE.power_grid_w:
            torque = gs.generator_torque_for_power_nm(mean, p)[0, 0]
            if not np.isfinite(torque):
                continue
            step = gs.step(speed_rpm, end, torque, 1.0)
            if step.limited:
                continue
            p_batt = p_req_w - p
            if p_batt < -bat.params.p_charge_max_w or p_batt > bat.params.p_discharge_max_w:
                continue
            soc_next = float(bat.soc_next(soc, p_batt, 1.0))
            best = min(best, step.fuel_rate_gps + price_g_per_soc * (0.7 - soc_next))
    return best


@pytest.mark.parametrize(("soc", "speed", "p_req"), [(0.7, 1511.0, 20e3), (0.65, 2432.0, 45e3), (0.75, 3200.0, 5e3)])
def test_one_stage_equals_brute_force(soc, speed, p_req):
    price = 5000.0
    values = np.repeat((price * (0.7 - SOC_GRID))[:, None], GRID.speed_points, axis=1)
    choice = ENGINE.decide(values, SOC_GRID, p_req, soc, speed)
    assert choice is not None
    assert choice.cost == pytest.approx(brute_force_one_stage(soc, speed, p_req, price), rel=2e-3)


def test_backward_one_stage_by_hand():
    # zero terminal cost, zero SOC weight: V_0 at a grid state is the cheapest feasible fuel of one step
    values = np.zeros((SOC_GRID.size, GRID.speed_points))
    ctg = ENGINE.backward(np.array([20e3]), SOC_GRID, values, StageCost())
    a = 4
    expected = brute_force_one_stage(0.7, ENGINE.speed_grid_rpm[a], 20e3, 0.0)
    assert ctg.values[0, 10, a] == pytest.approx(expected, rel=2e-3)


def test_infeasible_demand_has_no_control():
    values = np.zeros((SOC_GRID.size, GRID.speed_points))
    too_much = PT.genset.power_max_w + PT.battery.params.p_discharge_max_w + 10e3
    ctg = ENGINE.backward(np.array([too_much]), SOC_GRID, values)
    assert np.all(ctg.values[0] >= INFEASIBLE_COST)
    assert ENGINE.decide(values, SOC_GRID, too_much, 0.7, 2000.0) is None


def test_transitions_respect_envelopes_and_rate_limit():
    tr = ENGINE.grid_transitions
    lim = PT.params.limits
    for a, start in enumerate(ENGINE.speed_grid_rpm):
        for d, end_index in enumerate(tr.end_index[a]):
            finite = np.isfinite(tr.fuel_g[a, d])
            if end_index < 0:
                assert not finite.any()
                continue
            end = ENGINE.speed_grid_rpm[end_index]
            if finite.any():
                assert abs(end - start) <= lim.engine_speed_rate_max_rpm_per_s + 1e-6
                mean = 0.5 * (start + end)
                t_gen = tr.generator_torque_nm[a, d, finite]
                t_eng = t_gen + np.pi / 30 * PT.genset.inertia_kgm2 * (end - start)
                assert np.all(t_gen <= PT.maps.generator_max_torque_nm(mean) + 1e-6)
                assert np.all((t_eng >= -1e-6) & (t_eng <= PT.maps.engine_max_torque_nm(mean) + 1e-6))


def test_bad_inputs_raise():
    values = np.zeros((SOC_GRID.size, GRID.speed_points))
    with pytest.raises(ValueError, match="finite"):
        ENGINE.backward(np.array([np.nan]), SOC_GRID, values)
    with pytest.raises(ValueError, match="increasing"):
        ENGINE.backward(np.array([1.0]), SOC_GRID[::-1], values)
    with pytest.raises(ValueError, match="grid"):
        DpGrid(speed_points=1)


def test_refining_the_grid_converges_on_a_short_drive():
    rng = np.random.default_rng(3)
    demand = np.clip(25e3 + 20e3 * np.sin(np.arange(120) / 15.0) + rng.normal(0, 8e3, 120), -30e3, 90e3)

    def realised_fuel(grid, soc_points):
        engine = DpEngine(PT, grid)
        soc_grid = np.linspace(0.6, 0.8, soc_points)
        terminal = 2e5 * np.abs(soc_grid - 0.7)[:, None] * np.ones((1, grid.speed_points))
        ctg = engine.backward(demand, soc_grid, terminal)
        path = engine.rollout(ctg, demand, 0.7, PT.params.limits.engine_speed_min_rpm)
        assert path.feasible and path.soc[-1] == pytest.approx(0.7, abs=2e-4)
        return path.fuel_g.sum()

    coarse = realised_fuel(DpGrid(6, 21), 41)
    default = realised_fuel(DpGrid(12, 41), 81)  # the default grid (config/ems.yaml)
    fine = realised_fuel(DpGrid(23, 81), 161)
    assert abs(default - fine) < abs(coarse - default)  # differences shrink as the grid is refined
    assert abs(default - fine) / fine < 0.01
