"""Each strategy reports its own mode; the EMS's fallback stays FALLBACK_RULE."""

from __future__ import annotations

import numpy as np

from tracked_ems.ems.dp import DpGrid
from tracked_ems.ems.ecms import Ecms
from tracked_ems.ems.global_dp import GlobalDp
from tracked_ems.ems.mpc import charge_value_g_per_soc
from tracked_ems.ems.rule import PowerFollowingRule, RuleParams
from tracked_ems.ems.strategy import EmsInputs, Mode
from tracked_ems.model.powertrain import load_powertrain

PT = load_powertrain()
GRID = DpGrid(12, 41)
INPUTS = EmsInputs(0.0, 0.7, PT.params.limits.engine_speed_min_rpm, np.array([30e3]))


def test_modes_are_distinct_and_keep_the_vehicle_values() -> None:
    assert [m.value for m in Mode] == list(range(len(Mode)))
    assert (Mode.MPC, Mode.FALLBACK_RULE, Mode.BEST_EFFORT, Mode.HOLD, Mode.SAFE_IDLE) == (0, 1, 2, 3, 4)


def test_the_rule_as_a_strategy_is_rule() -> None:
    assert PowerFollowingRule(PT.genset, RuleParams()).decide(INPUTS, 1.0).mode == Mode.RULE


def test_ecms_is_ecms() -> None:
    ecms = Ecms(PT, 1.0, charge_value_g_per_soc(PT), GRID)
    assert ecms.decide(INPUTS, 1.0).mode == Mode.ECMS


def test_global_dp_is_global_dp() -> None:
    dp = GlobalDp(PT, np.full(5, 30e3), PT.params.limits.soc_initial, 1.0, GRID)
    assert dp.decide(INPUTS, 1.0).mode == Mode.GLOBAL_DP
