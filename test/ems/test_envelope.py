"""ems/envelope.py: every setpoint that leaves the EMS is inside the genset's envelope, whatever it
was given (NaN, inf, 1e308, negative), and a setpoint already inside passes unchanged."""

from __future__ import annotations

import math

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from tracked_ems.ems.envelope import POWER_TOLERANCE_W, TORQUE_TOLERANCE_NM, SetpointEnvelope
from tracked_ems.model.genset import GensetSetpoint
from tracked_ems.model.powertrain import load_powertrain


@pytest.fixture(scope="module")
def envelope() -> SetpointEnvelope:
    return SetpointEnvelope(load_powertrain().genset)


any_float = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([1e300, -1e300, 5e-324]))


def assert_inside(env: SetpointEnvelope, setpoint: GensetSetpoint, power_w: float, last: float | None,
                  elapsed_s: float) -> None:
    speed, torque = setpoint.engine_speed_rpm, setpoint.generator_torque_nm
    inside_last = None if last is None or not math.isfinite(last) else \
        min(max(last, env.speed_min_rpm), env.speed_max_rpm)
    assert math.isfinite(speed) and math.isfinite(torque) and math.isfinite(power_w)
    assert env.speed_min_rpm - 1e-6 <= speed <= env.speed_max_rpm + 1e-6
    if last is not None and math.isfinite(last) and env.speed_min_rpm <= last <= env.speed_max_rpm \
            and math.isfinite(elapsed_s) and elapsed_s >= 0.0:
        assert abs(speed - last) <= env.rate_rpm_per_s * elapsed_s + 1e-6
    assert -TORQUE_TOLERANCE_NM <= torque <= env.torque_max_nm(speed, inside_last) + TORQUE_TOLERANCE_NM
    assert -POWER_TOLERANCE_W <= power_w <= env.power_max_w + POWER_TOLERANCE_W
    assert env.power_w(setpoint, inside_last) <= env.power_max_w + POWER_TOLERANCE_W


@settings(max_examples=1500, deadline=None)
@given(speed=any_float, torque=any_float, power=any_float,
       last=st.one_of(st.none(), any_float, st.floats(1000.0, 3000.0)),
       elapsed=st.one_of(st.just(1.0), any_float))
@example(speed=0.0, torque=286.0, power=0.0, last=2657.0, elapsed=1.0)  # CI found it: 60034 W at 2457 rpm
def test_any_setpoint_comes_out_inside(envelope: SetpointEnvelope, speed: float, torque: float, power: float,
                                       last: float | None, elapsed: float) -> None:
    result = envelope.enforce(GensetSetpoint(speed, torque), power, last, elapsed)
    assert_inside(envelope, result.setpoint, result.genset_power_w, last, elapsed)
    assert bool(result.clamped) == bool(result.note)


@settings(max_examples=1000, deadline=None)
@given(frac_speed=st.floats(0.0, 1.0), frac_torque=st.floats(0.0, 1.0))
def test_a_setpoint_inside_passes_unchanged(envelope: SetpointEnvelope, frac_speed: float, frac_torque: float) -> None:
    speed = envelope.speed_min_rpm + frac_speed * (envelope.speed_max_rpm - envelope.speed_min_rpm)
    torque = frac_torque * envelope.torque_max_nm(speed, None)
    power = float(envelope.genset.electric_power_w(speed, torque))
    setpoint = GensetSetpoint(speed, torque)
    result = envelope.enforce(setpoint, power, None, 1.0)
    assert result.setpoint is setpoint and result.genset_power_w == power and not result.clamped


def test_an_absurd_speed_is_rate_limited_from_the_last_command(envelope: SetpointEnvelope) -> None:
    last = envelope.speed_min_rpm + 100.0
    result = envelope.enforce(GensetSetpoint(1e308, math.nan), math.nan, last, 1.0)
    assert result.setpoint.engine_speed_rpm == pytest.approx(last + envelope.rate_rpm_per_s)
    assert result.setpoint.generator_torque_nm == 0.0
    assert result.genset_power_w == pytest.approx(0.0, abs=1e-9)
    assert "engine speed" in result.note and "generator torque" in result.note


def test_a_nan_speed_keeps_the_last_command_or_idles(envelope: SetpointEnvelope) -> None:
    assert envelope.enforce(GensetSetpoint(math.nan, 0.0), 0.0, 2000.0, 1.0).setpoint.engine_speed_rpm == 2000.0
    assert envelope.enforce(GensetSetpoint(math.nan, 0.0), 0.0, None, 1.0).setpoint.engine_speed_rpm == \
        envelope.speed_min_rpm


def test_too_much_torque_is_cut_to_the_envelope(envelope: SetpointEnvelope) -> None:
    speed = 0.5 * (envelope.speed_min_rpm + envelope.speed_max_rpm)
    result = envelope.enforce(GensetSetpoint(speed, 1e6), 1e3, speed, 1.0)
    assert result.setpoint.generator_torque_nm == pytest.approx(envelope.torque_max_nm(speed, speed))
    assert result.genset_power_w == pytest.approx(envelope.power_w(result.setpoint, speed))
    assert result.genset_power_w <= envelope.power_max_w + POWER_TOLERANCE_W
