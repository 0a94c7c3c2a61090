import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from tracked_ems.errors import InputError
from tracked_ems.model.battery import (
    Battery,
    battery_power_from_dsoc_w,
    soc_next,
    soc_rate_per_s,
    terminal_voltage_v,
)
from tracked_ems.model.maps import interp_at
from tracked_ems.model.powertrain import load_powertrain

CAPACITY_AS = 96 * 3600.0


def test_eq5_soc_rate_by_hand():
    # I = (330 - sqrt(330^2 - 4*0.03*33000)) / (2*0.03) = 100.926 A; dSOC/dt = -I / C
    assert soc_rate_per_s(330.0, 0.03, 33000.0, CAPACITY_AS) == pytest.approx(-0.00029203126540151885, rel=1e-12)


def test_eq6_one_step_and_charging_sign():
    assert soc_next(0.7, 330.0, 0.03, 33000.0, CAPACITY_AS, 2.0) == pytest.approx(0.7 - 2 * 0.00029203126540151885)
    assert soc_next(0.7, 330.0, 0.03, -20000.0, CAPACITY_AS, 1.0) > 0.7


def test_eq12_inverts_eq6():
    dsoc = soc_next(0.7, 330.0, 0.03, 45000.0, CAPACITY_AS, 1.0) - 0.7
    assert battery_power_from_dsoc_w(dsoc, 330.0, 0.03, CAPACITY_AS, 1.0) == pytest.approx(45000.0, rel=1e-9)
    # by hand: dSOC = -1e-4 -> I = 34.56 A, P = 330*34.56 - 34.56^2*0.03 = 11404.8 - 35.831808
    assert battery_power_from_dsoc_w(-1e-4, 330.0, 0.03, CAPACITY_AS, 1.0) == pytest.approx(11368.968192, rel=1e-12)


def test_terminal_voltage_by_hand():
    # the eq. 5 current of test_eq5: 100.926 A; V = 330 - 0.03 * 100.926 = 326.972 V, and V I = P
    v = terminal_voltage_v(330.0, 0.03, 33000.0)
    assert v == pytest.approx(330.0 - 0.03 * 100.92600532276492, rel=1e-12)
    assert v * 100.92600532276492 == pytest.approx(33000.0, rel=1e-12)
    assert terminal_voltage_v(330.0, 0.02, -20000.0) > 330.0  # charging lifts it above Voc
    assert terminal_voltage_v(330.0, 0.03, 0.0) == 330.0
    with pytest.raises(ValueError, match="maximum"):
        terminal_voltage_v(330.0, 0.03, 330.0**2 / (4 * 0.03) * 1.01)


def test_power_beyond_pack_maximum_is_an_error():
    with pytest.raises(ValueError, match="maximum"):
        soc_rate_per_s(330.0, 0.03, 330.0**2 / (4 * 0.03) * 1.01, CAPACITY_AS)


def test_constant_power_discharge_matches_closed_form():
    pack = load_powertrain().battery
    flat = Battery(pack.params, np.array([0.0, 1.0]), np.array([330.0, 330.0]), np.array([0.03, 0.03]),
                   np.array([0.02, 0.02]))
    soc = 0.8
    for _ in range(600):
        soc = float(flat.soc_next(soc, 33000.0, 1.0))
    assert soc == pytest.approx(0.8 - 600 * 100.92600532276492 / CAPACITY_AS, rel=1e-12)


def test_pack_tables_and_resistance_by_sign():
    pack = load_powertrain().battery
    # 30 modules x 11.256 V at SOC 0.8 (ADVISOR Saft module table at 25 degC)
    assert pack.voc_v(0.8) == pytest.approx(30 * 11.256)
    assert pack.r_ohm(0.8, 1000.0) == pytest.approx(0.016572 * 30 / 16)
    assert pack.r_ohm(0.8, -1000.0) == pytest.approx(0.01749 * 30 / 16)
    assert pack.capacity_as == pytest.approx(CAPACITY_AS)


def test_hard_limits_stop_charge_and_discharge():
    pack = load_powertrain().battery
    assert pack.discharge_limit_w(pack.params.soc_hard_min) == 0.0
    assert pack.charge_limit_w(pack.params.soc_hard_max) == 0.0
    assert pack.charge_limit_w(0.7) == pack.params.p_charge_max_w


def _bits(x):
    return np.asarray(x, dtype=np.float64).view(np.int64)


def soc_next_ref(bat, soc, p_batt, dt):
    """The composition Battery.soc_next replaced: eq. (6) on voc_v and r_ohm, array by array."""
    return soc_next(soc, bat.voc_v(soc), bat.r_ohm(soc, p_batt), p_batt, bat.capacity_as, dt)


@settings(max_examples=300, deadline=None)
@example(soc=-0.0, p=[0.0], dt=1.0)  # -(0.0) / R is -0.0, and -0.0 + -0.0 stays -0.0
@given(soc=st.floats(-0.1, 1.1), p=st.lists(st.floats(-2e5, 2e5), min_size=1, max_size=50), dt=st.floats(0.01, 10.0))
def test_soc_next_from_one_soc_is_the_reference_to_the_bit(soc, p, dt):
    bat = load_powertrain().battery
    p_batt = np.array(p)
    try:
        expected = soc_next_ref(bat, np.array(soc), p_batt, dt)
    except InputError:
        with pytest.raises(InputError):
            bat.soc_next(soc, p_batt, dt)
        return
    assert np.array_equal(_bits(bat.soc_next(soc, p_batt, dt)), _bits(expected))
    assert np.array_equal(_bits([bat.soc_next(soc, float(x), dt) for x in p]), _bits(expected))
    assert np.array_equal(_bits(bat.soc_next(np.float64(soc), p_batt[:1], dt)), _bits(expected[:1]))


@settings(max_examples=200, deadline=None)
@given(socs=st.lists(st.floats(-0.1, 1.1), min_size=1, max_size=30),
       p=st.lists(st.floats(-2e5, 2e5), min_size=1, max_size=20), dt=st.floats(0.01, 10.0))
def test_soc_next_over_a_soc_grid_is_the_reference_to_the_bit(socs, p, dt):
    """As the DP lays it out: (demands, powers, 1) against a SOC grid, and (SOC, 1) against powers."""
    bat = load_powertrain().battery
    s, p_batt = np.array(socs), np.array(p)
    for soc_arr, p_arr in ((s[None, None, :], p_batt[None, :, None]), (s[:, None], p_batt[None, :]), (s, p_batt[0])):
        try:
            expected = soc_next_ref(bat, soc_arr, p_arr, dt)
        except InputError:
            with pytest.raises(InputError):
                bat.soc_next(soc_arr, p_arr, dt)
            continue
        assert np.array_equal(_bits(bat.soc_next(soc_arr, p_arr, dt)), _bits(expected))


@settings(max_examples=300, deadline=None)
@given(steps=st.lists(st.floats(1e-3, 10.0), min_size=1, max_size=12), start=st.floats(-10.0, 10.0),
       data=st.data())
def test_interp_at_is_np_interp_to_the_bit(steps, start, data):
    xp = start + np.cumsum([0.0, *steps])
    if not np.all(np.diff(xp) > 0):
        return
    fp = np.array(data.draw(st.lists(st.floats(-1e3, 1e3), min_size=xp.size, max_size=xp.size)))
    xs = data.draw(st.lists(st.one_of(st.floats(xp[0] - 1.0, xp[-1] + 1.0), st.sampled_from(xp.tolist())),
                            min_size=1, max_size=20))
    got = [interp_at(x, xp.tolist(), fp.tolist()) for x in xs]
    assert np.array_equal(_bits(got), _bits(np.interp(np.array(xs), xp, fp)))
    assert np.array_equal(_bits(got), _bits([np.interp(x, xp, fp) for x in xs]))  # one point: numpy's other branch
