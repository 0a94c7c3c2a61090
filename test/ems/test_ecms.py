"""ems/ecms.py: each step's power minimises fuel + s * lambda * (SOC drop) over the power levels."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tracked_ems.ems.dp import DpGrid
from tracked_ems.ems.ecms import Ecms
from tracked_ems.ems.mpc import charge_value_g_per_soc
from tracked_ems.ems.strategy import EmsInputs, Mode
from tracked_ems.model.powertrain import load_powertrain

PT = load_powertrain()
BAT = PT.battery
LIM = PT.params.limits
GRID = DpGrid(speed_points=12, power_points=41)
VALUE = charge_value_g_per_soc(PT)


def brute_force_power_w(ecms: Ecms, soc: float, p_req_w: float) -> tuple[float, float]:
    """Every power level through the operating line's fuel and the battery model: (cheapest P, its fuel)."""
    best = (np.inf, np.nan, np.nan)
    for p in ecms.engine.power_grid_w:
        p_batt = p_req_w - p
        brake_w = max(0.0, -p_req_w)  # regeneration the battery cannot take goes to the brakes
        if p_batt > BAT.params.p_discharge_max_w or p_batt < -BAT.params.p_charge_max_w - brake_w:
            continue
        p_batt = max(p_batt, -BAT.params.p_charge_max_w)
        fuel_g = float(PT.genset.operating_line.fuel_for_power_gps(p))
        soc_next = float(BAT.soc_next(soc, p_batt, 1.0))
        cost = fuel_g + ecms.equivalence_factor * VALUE * (soc - soc_next)
        if cost < best[0]:
            best = (cost, float(p), fuel_g)
    return best[1], best[2]


@settings(max_examples=40, deadline=None)
@given(
    factor=st.floats(0.2, 3.0),
    soc=st.floats(LIM.soc_min, LIM.soc_max),
    p_req_w=st.floats(-60e3, 100e3),
)
def test_choice_minimises_the_equivalent_cost(factor: float, soc: float, p_req_w: float) -> None:
    ecms = Ecms(PT, factor, VALUE, GRID)
    decision = ecms.decide(EmsInputs(0.0, soc, 2000.0, np.array([p_req_w])), 1.0)
    power, fuel = brute_force_power_w(ecms, soc, p_req_w)
    assert decision.mode == Mode.ECMS
    assert decision.p_gen_target_w == pytest.approx(power)
    assert decision.cost_fuel_g == pytest.approx(fuel)


def test_a_dearer_charge_makes_the_genset_work_harder() -> None:
    """Raising s prices SOC higher: the chosen power never falls (and spans the range over s)."""
    powers = [
        Ecms(PT, s, VALUE, GRID).decide(EmsInputs(0.0, 0.7, 2000.0, np.array([20e3])), 1.0).p_gen_target_w
        for s in (0.05, 0.3, 0.6, 1.0, 1.5, 3.0, 20.0)
    ]
    assert powers == sorted(powers)
    assert powers[0] < 20e3 < powers[-1]


def test_demand_beyond_genset_and_battery_is_best_effort() -> None:
    too_much = PT.genset.power_max_w + BAT.params.p_discharge_max_w + 10e3
    decision = Ecms(PT, 1.0, VALUE, GRID).decide(EmsInputs(0.0, 0.7, 2000.0, np.array([too_much])), 1.0)
    assert decision.mode == Mode.BEST_EFFORT


def test_factor_must_be_positive() -> None:
    with pytest.raises(ValueError, match="equivalence factor"):
        Ecms(PT, 0.0, VALUE, GRID)
