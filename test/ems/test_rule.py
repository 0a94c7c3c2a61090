"""ems/rule.py: power following with SOC correction (§IV.B), within the genset's limits."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tracked_ems.ems.envelope import POWER_TOLERANCE_W
from tracked_ems.ems.rule import PowerFollowingRule, RuleParams, rule_power_target_w
from tracked_ems.ems.strategy import EmsInputs, Mode
from tracked_ems.model.powertrain import load_powertrain

PT = load_powertrain()
GS = PT.genset
LIM = PT.params.limits
GAIN_W = 600e3
RULE = PowerFollowingRule(GS, RuleParams(soc_gain_w=GAIN_W))


def test_power_target_by_hand() -> None:
    # 20 kW + 600 kW/SOC * 0.1 SOC below target = 80 kW
    assert rule_power_target_w(20e3, 0.6, 0.7, GAIN_W, 100e3) == pytest.approx(80e3)
    # above target the correction subtracts, and the genset does not motor: 20 - 60 kW -> 0
    assert rule_power_target_w(20e3, 0.8, 0.7, GAIN_W, 100e3) == 0.0
    assert rule_power_target_w(90e3, 0.6, 0.7, GAIN_W, 100e3) == 100e3
    assert rule_power_target_w(-30e3, 0.7, 0.7, GAIN_W, 100e3) == 0.0  # regeneration goes to the battery


def test_negative_gain_is_refused() -> None:
    with pytest.raises(ValueError, match="soc_gain_w"):
        RuleParams(soc_gain_w=-1.0)


@settings(max_examples=60, deadline=None)
@given(
    p_req_w=st.floats(-80e3, 1.5 * GS.power_max_w),
    soc=st.floats(LIM.soc_min, LIM.soc_max),
    speed_rpm=st.floats(LIM.engine_speed_min_rpm, LIM.engine_speed_max_rpm),
)
def test_rule_follows_power_within_the_genset_limits(p_req_w: float, soc: float, speed_rpm: float) -> None:
    decision = RULE.decide(EmsInputs(0.0, soc, speed_rpm, np.array([p_req_w, 0.0])), 1.0)
    expected = min(max(p_req_w + GAIN_W * (LIM.soc_target - soc), 0.0), GS.power_max_w)
    assert decision.p_gen_target_w == pytest.approx(expected)
    assert decision.mode == Mode.RULE
    end = decision.setpoint.engine_speed_rpm
    assert abs(end - speed_rpm) <= LIM.engine_speed_rate_max_rpm_per_s + 1e-9
    assert LIM.engine_speed_min_rpm - 1e-9 <= end <= LIM.engine_speed_max_rpm + 1e-9
    step = GS.step(speed_rpm, end, decision.setpoint.generator_torque_nm, 1.0)
    assert 0.0 <= step.p_gen_w <= GS.power_max_w + POWER_TOLERANCE_W  # the model's torque-for-power inverse error


@pytest.mark.parametrize("p_req_w", [10e3, 30e3, 0.8 * GS.power_max_w])
def test_at_target_soc_on_the_operating_line_the_genset_delivers_the_demand(p_req_w: float) -> None:
    speed = float(GS.operating_line.speed_for_power_rpm(p_req_w))
    decision = RULE.decide(EmsInputs(0.0, LIM.soc_target, speed, np.array([p_req_w])), 1.0)
    assert decision.setpoint.engine_speed_rpm == pytest.approx(speed)
    step = GS.step(speed, decision.setpoint.engine_speed_rpm, decision.setpoint.generator_torque_nm, 1.0)
    assert step.p_gen_w == pytest.approx(p_req_w, rel=1e-3)
    assert not step.limited


def test_no_forecast_means_no_demand() -> None:
    decision = RULE.decide(EmsInputs(0.0, LIM.soc_target, LIM.engine_speed_min_rpm, np.zeros(0)), 1.0)
    assert decision.p_gen_target_w == 0.0
