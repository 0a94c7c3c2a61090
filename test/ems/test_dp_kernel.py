"""ems/dp.py's vectorised kernel against a straightforward reference: the same numbers to the last bit.

The reference loops over every state and control in plain Python floats, with the same operations
in the same order as eq. (9)/(17) on the interpolated cost-to-go: ``w_fuel * fuel + (lo + w (hi - lo)
+ penalty)``. IEEE arithmetic then gives the same bits, so any reordering in the kernel that
changed a value (and so possibly a decision) fails here.
"""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tracked_ems.ems.dp import INFEASIBLE_COST, SOC_WINDOW_PENALTY_PER_SOC, DpEngine, DpGrid, StageCost
from tracked_ems.errors import InputError
from tracked_ems.model.powertrain import load_powertrain

PT = load_powertrain()
LIM = PT.params.limits
SMALL = DpEngine(PT, DpGrid(speed_points=7, power_points=7))  # 3 speed offsets, as the default has 5
DEFAULT = DpEngine(PT, DpGrid(speed_points=12, power_points=41))


def interp_ref(column, soc_grid, soc):
    """Cost-to-go column at ``soc``: linear inside the grid, boundary value + window penalty outside."""
    if math.isnan(soc):
        return math.inf
    x = min(max(soc, soc_grid[0]), soc_grid[-1])
    below = sum(1 for g in soc_grid if g < x)
    i = min(max(below - 1, 0), len(soc_grid) - 2)
    w = (x - soc_grid[i]) / (soc_grid[i + 1] - soc_grid[i])
    lo = column[i]
    return lo + w * (column[i + 1] - lo) + SOC_WINDOW_PENALTY_PER_SOC * abs(soc - x)


def choice_ref(engine, values_next, soc_grid, soc_next, tr, w_fuel):
    """The first cheapest (offset, power) in (offset, power) order, as argmin; None if none is feasible."""
    grid = [float(g) for g in soc_grid]
    best = None
    for d, end in enumerate(tr.end_index[0]):
        if end < 0:
            continue
        column = [float(v) for v in values_next[:, end]]
        for u in range(engine.power_grid_w.size):
            fuel = float(tr.fuel_g[0, d, u])
            if not math.isfinite(fuel):
                continue
            q = w_fuel * fuel + interp_ref(column, grid, float(soc_next[u]))
            if best is None or q < best[2]:
                best = (d, u, q)
    if best is None or not best[2] < INFEASIBLE_COST:
        return None
    d, u, q = best
    return (float(engine.speed_grid_rpm[tr.end_index[0, d]]), float(tr.generator_torque_nm[0, d, u]),
            float(engine.power_grid_w[u]), float(tr.fuel_g[0, d, u]), float(soc_next[u]), q)


def backward_ref(engine, demand, soc_grid, terminal, cost):
    tr = engine.grid_transitions
    n_speed = engine.speed_grid_rpm.size
    grid = [float(g) for g in soc_grid]
    values = np.empty((len(demand) + 1, len(grid), n_speed))
    values[-1] = terminal
    for k in range(len(demand) - 1, -1, -1):
        soc_next = engine.battery_step(soc_grid, demand[k])
        columns = [[float(v) for v in values[k + 1][:, b]] for b in range(n_speed)]
        for i, soc in enumerate(grid):
            soc_cost = cost.w_soc_per_s * (soc - cost.soc_target) ** 2 * engine.dt_s
            for a in range(n_speed):
                best = math.inf
                for d, end in enumerate(tr.end_index[a]):
                    for u in range(engine.power_grid_w.size):
                        fuel = float(tr.fuel_g[a, d, u])
                        if end < 0 or not math.isfinite(fuel):
                            continue
                        best = min(best, cost.w_fuel * fuel + interp_ref(columns[end], grid, float(soc_next[i, u])))
                values[k, i, a] = min(best, INFEASIBLE_COST) + soc_cost
    return values


def as_tuple(choice):
    return None if choice is None else (choice.end_speed_rpm, choice.generator_torque_nm, choice.p_gen_w,
                                        choice.fuel_g, choice.soc_next, choice.cost)


soc_grids = st.lists(st.floats(0.5, 0.9), min_size=2, max_size=7, unique=True).map(sorted).filter(
    lambda g: min(np.diff(g)) > 1e-4).map(np.array)
demands = st.lists(st.floats(-90e3, 180e3), min_size=1, max_size=4).map(np.array)
costs = st.builds(StageCost, st.sampled_from([1.0, 0.5, 2.0]), st.sampled_from([0.0, 2000.0]), st.floats(0.6, 0.8))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(demand=demands, soc_grid=soc_grids, cost=costs, same_speeds=st.booleans(), data=st.data())
def test_backward_equals_the_reference_to_the_bit(demand, soc_grid, cost, same_speeds, data):
    """Any terminal cost, and one over SOC only (as MPC and global DP give: the last stage's shortcut)."""
    n_speed = SMALL.speed_grid_rpm.size
    columns = 1 if same_speeds else n_speed
    terminal = np.array(data.draw(st.lists(st.floats(-1e4, 1e4), min_size=soc_grid.size * columns,
                                           max_size=soc_grid.size * columns))).reshape(soc_grid.size, columns)
    terminal = np.repeat(terminal, n_speed // columns, axis=1)
    ctg = SMALL.backward(demand, soc_grid, terminal, cost)
    np.testing.assert_array_equal(ctg.values, backward_ref(SMALL, demand, soc_grid, terminal, cost))
    if same_speeds:  # the same cost given over SOC alone
        np.testing.assert_array_equal(SMALL.backward(demand, soc_grid, terminal[:, 0], cost).values, ctg.values)


@settings(max_examples=60, deadline=None)
@given(soc_grid=soc_grids, p_req=st.floats(-90e3, 180e3), soc=st.floats(0.45, 0.95),
       speed=st.floats(LIM.engine_speed_min_rpm, LIM.engine_speed_max_rpm), on_grid=st.integers(-1, 6),
       w_fuel=st.sampled_from([1.0, 0.5]), data=st.data())
def test_decide_equals_the_reference_on_and_off_the_speed_grid(soc_grid, p_req, soc, speed, on_grid, w_fuel, data):
    if on_grid >= 0:
        speed = float(SMALL.speed_grid_rpm[on_grid])
    n_speed = SMALL.speed_grid_rpm.size
    values = np.array(data.draw(st.lists(st.floats(-1e4, 1e4), min_size=soc_grid.size * n_speed,
                                         max_size=soc_grid.size * n_speed))).reshape(soc_grid.size, n_speed)
    soc_next = SMALL.battery_step(np.array([soc]), p_req)[0]
    expected = choice_ref(SMALL, values, soc_grid, soc_next, SMALL.transitions_from(np.array([speed])), w_fuel)
    assert as_tuple(SMALL.decide(values, soc_grid, p_req, soc, speed, StageCost(w_fuel=w_fuel))) == expected


@settings(max_examples=20, deadline=None)
@given(demand=demands, soc_grid=soc_grids, soc=st.floats(0.5, 0.9), speed=st.floats(1511.0, 3200.0))
def test_rollout_is_decide_stage_after_stage(demand, soc_grid, soc, speed):
    terminal = np.repeat((3e3 * (0.7 - soc_grid))[:, None], SMALL.speed_grid_rpm.size, axis=1)
    ctg = SMALL.backward(demand, soc_grid, terminal)
    path = SMALL.rollout(ctg, demand, soc, speed)
    s, n = soc, speed
    for k in range(demand.size):
        choice = SMALL.decide(ctg.values[k + 1], soc_grid, float(demand[k]), s, n)
        if choice is None:
            assert not path.feasible
            return
        assert (path.soc[k + 1], path.engine_speed_rpm[k + 1], path.p_gen_w[k], path.fuel_g[k]) == (
            choice.soc_next, choice.end_speed_rpm, choice.p_gen_w, choice.fuel_g)
        s, n = choice.soc_next, choice.end_speed_rpm
    assert path.feasible


@settings(max_examples=40, deadline=None)
@given(p_req=st.floats(-150e3, 180e3), soc=st.floats(0.45, 0.95), speed=st.floats(1400.0, 4000.0),
       on_grid=st.integers(-1, 11), w_fuel=st.sampled_from([1.0, 0.5]), data=st.data())
def test_default_grid_decide_equals_the_reference(p_req, soc, speed, on_grid, w_fuel, data):
    """The default grid, demands beyond the battery's limits (NaN next SOC), speeds off the grid's ends."""
    if on_grid >= 0:
        speed = float(DEFAULT.speed_grid_rpm[on_grid])
    soc_grid = np.linspace(0.6, 0.8, 9)
    values = np.array(data.draw(st.lists(st.floats(-1e4, 1e4), min_size=9 * 12, max_size=9 * 12))).reshape(9, 12)
    soc_next = DEFAULT.battery_step(np.array([soc]), p_req)[0]
    expected = choice_ref(DEFAULT, values, soc_grid, soc_next, DEFAULT.transitions_from(np.array([speed])), w_fuel)
    assert as_tuple(DEFAULT.decide(values, soc_grid, p_req, soc, speed, StageCost(w_fuel=w_fuel))) == expected


def test_default_grid_backward_equals_the_reference_on_a_real_demand():
    """The default speed x power grid (12 x 41), a non-uniform SOC grid and two stages of drive demand."""
    soc_grid = np.union1d(np.linspace(0.62, 0.78, 13), [0.7013])
    terminal = np.repeat((2e5 * np.abs(soc_grid - 0.7))[:, None], 12, axis=1)
    demand = np.array([38e3, -12e3])
    cost = StageCost(1.0, 2000.0, 0.7)
    np.testing.assert_array_equal(DEFAULT.backward(demand, soc_grid, terminal, cost).values,
                                  backward_ref(DEFAULT, demand, soc_grid, terminal, cost))


def test_off_grid_transitions_are_the_grid_formula_at_that_speed():
    """Evaluating the genset maps only at reachable, feasible points gives the full table's values."""
    tr = DEFAULT.transitions_from(DEFAULT.speed_grid_rpm)
    used = DEFAULT.grid_transitions.fuel_g.shape[1]
    margin = (tr.fuel_g.shape[1] - used) // 2
    assert np.all(np.isinf(tr.fuel_g[:, :margin])) and np.all(np.isinf(tr.fuel_g[:, margin + used:]))
    np.testing.assert_array_equal(tr.fuel_g[:, margin:margin + used], DEFAULT.grid_transitions.fuel_g)
    np.testing.assert_array_equal(tr.generator_torque_nm[:, margin:margin + used],
                                  DEFAULT.grid_transitions.generator_torque_nm)


def test_non_finite_terminal_cost_is_refused():
    soc_grid = np.linspace(0.6, 0.8, 5)
    terminal = np.zeros((5, SMALL.speed_grid_rpm.size))
    terminal[2, 1] = np.nan
    with pytest.raises(InputError, match="terminal cost must be finite"):
        SMALL.backward(np.array([1e4]), soc_grid, terminal)
