"""ems/plausibility.py: readings no vehicle of this model makes are refused; real ones are not."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tracked_ems.ems.plausibility import PlausibilityLimits, SocTracker, check_genset, check_odometry
from tracked_ems.errors import InputError
from tracked_ems.model.powertrain import load_powertrain


@pytest.fixture(scope="module")
def limits() -> PlausibilityLimits:
    return PlausibilityLimits.from_powertrain(load_powertrain(), v_max_mps=8.0)


def test_absurd_genset_readings_are_refused(limits: PlausibilityLimits) -> None:
    for speed in (1e300, 5000.0, -1.0, math.inf):
        with pytest.raises(InputError, match="engine_speed_rpm"):
            check_genset(speed, 1e4, limits)
    with pytest.raises(InputError, match="genset_power_w"):
        check_genset(2000.0, 1e12, limits)
    check_genset(3200.0, 60e3, limits)  # the engine at its maximum is fine
    check_genset(0.0, 0.0, limits)


def test_reversing_and_pivot_turns_are_plausible_500_kmh_is_not(limits: PlausibilityLimits) -> None:
    check_odometry(-3.0, 0.0, limits.v_max_mps)
    check_odometry(0.0, 1.5, limits.v_max_mps)
    with pytest.raises(InputError, match="speed"):
        check_odometry(139.0, 0.0, limits.v_max_mps)
    with pytest.raises(InputError, match="yaw rate"):
        check_odometry(1.0, 100.0, limits.v_max_mps)


def test_an_soc_jump_is_refused_and_the_last_good_one_stays(limits: PlausibilityLimits) -> None:
    tracker = SocTracker(limits)
    tracker.check(0.0, 0.70, 5e3)
    tracker.check(1.0, 0.7005, 5e3)
    with pytest.raises(InputError, match="implausible"):
        tracker.check(2.0, 0.30, 5e3)
    assert tracker.last == (1.0, 0.7005)
    tracker.check(3.0, 0.7001, 5e3)  # the stream goes on from the good value
    with pytest.raises(InputError, match="battery power"):
        tracker.check(4.0, 0.70, 1e300)


def test_a_real_recalibration_is_taken_after_agreeing_readings(limits: PlausibilityLimits) -> None:
    tracker = SocTracker(limits)
    tracker.check(0.0, 0.70, None)
    refused = 0
    for t in range(1, 6):
        try:
            tracker.check(float(t), 0.55, None)
        except InputError:
            refused += 1
    assert refused == limits.reanchor_after - 1 and tracker.last == (5.0, 0.55)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-60e3, 60e3), min_size=2, max_size=50))
def test_any_physical_drive_is_accepted(powers: list[float]) -> None:
    """SOC integrated from powers within the battery's limits is never refused."""
    powertrain = load_powertrain()
    tracker = SocTracker(PlausibilityLimits.from_powertrain(powertrain, v_max_mps=8.0))
    soc = 0.7
    for t, power in enumerate(powers):
        tracker.check(float(t), soc, power)
        soc = float(powertrain.battery.soc_next(soc, power, 1.0))
