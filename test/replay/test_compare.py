"""tracked_ems.replay.compare.compare_setpoints / describe_comparison and the CLI's --set parsing:
hand-made setpoints, so every number in the verdict is known."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from tracked_ems.cli.common import write_json
from tracked_ems.cli.replay import ros_args_from_sets
from tracked_ems.ems.strategy import Mode
from tracked_ems.model.genset import GensetSetpoint
from tracked_ems.replay.compare import Tolerance, compare_setpoints, describe_comparison
from tracked_ems.ros.convert import SetpointSample

pytestmark = pytest.mark.replay


def sp(t: float, rpm: float, nm: float, mode: Mode = Mode.MPC) -> SetpointSample:
    return SetpointSample(t, GensetSetpoint(rpm, nm), mode, rpm * nm / 10.0)


def test_equal_setpoints() -> None:
    rec = [sp(0.0, 1500.0, 100.0), sp(1.0, 1600.0, 110.0)]
    c = compare_setpoints(rec, list(rec), Tolerance())
    assert c["equal_within_tolerance"] and c["matched"] == 2 and c["differing_steps"] == 0
    assert describe_comparison(c) == [
        "setpoints equal: 2 matched of 2 recorded / 2 replayed, 0 differ (max |diff|: engine_speed_rpm 0, "
        "generator_torque_nm 0, genset_power_w 0), 0 mode changes"
    ]


def test_differences_missing_steps_and_modes() -> None:
    rec = [sp(0.0, 1500.0, 100.0), sp(1.0, 1600.0, 110.0), sp(2.0, 1700.0, 120.0)]
    rep = [sp(0.0, 1500.0, 100.0 + 5e-7), sp(1.0, 1650.0, 110.0, mode=Mode.FALLBACK_RULE), sp(3.0, 1.0, 1.0)]
    c = compare_setpoints(rec, rep, Tolerance())
    assert not c["equal_within_tolerance"]
    assert (c["matched"], c["differing_steps"], c["mode_mismatches"]) == (2, 1, 1)
    assert c["only_recorded_t_s"] == [2.0] and c["only_replayed_t_s"] == [3.0]
    assert c["max_abs_diff"]["engine_speed_rpm"] == 50.0
    assert c["max_abs_diff"]["genset_power_w"] == pytest.approx(1650.0 * 11.0 - 1600.0 * 11.0)
    lines = describe_comparison(c)
    assert lines[0].startswith("setpoints DIFFERENT: 2 matched of 3 recorded / 3 replayed, 1 differ")
    assert lines[1:] == [
        "  only in the bag: t = 2.000",
        "  only in the replay: t = 3.000",
        "  t = 1.000 s: engine_speed_rpm 1600 -> 1650, genset_power_w 17600 -> 18150, mode 'mpc' -> 'fallback_rule'",
    ]


def test_tolerance_and_bad_tolerance() -> None:
    rec, rep = [sp(0.0, 1500.0, 100.0)], [sp(0.0, 1500.5, 100.0)]
    assert not compare_setpoints(rec, rep, Tolerance())["equal_within_tolerance"]
    loose = Tolerance(engine_speed_rpm=1.0, genset_power_w=10.0)
    assert compare_setpoints(rec, rep, loose)["equal_within_tolerance"]
    with pytest.raises(ValueError, match="tolerance engine_speed_rpm must be finite and >= 0"):
        Tolerance(engine_speed_rpm=-1.0)


def test_set_arguments() -> None:
    assert ros_args_from_sets(["ems:mpc.w_fuel:=2.0", "speed_planner:rate_hz:=5.0"]) == [
        "-p", "ems:mpc.w_fuel:=2.0", "-p", "speed_planner:rate_hz:=5.0",
    ]  # fmt: skip
    for bad in ("mpc.w_fuel:=2.0", "ems:mpc.w_fuel=2.0", "ems::=2.0", ":x:=1"):
        with pytest.raises(ValueError, match="expected NODE:PARAM:=VALUE"):
            ros_args_from_sets([bad])


@pytest.mark.parametrize(("recorded", "replayed"), [
    (math.nan, math.nan), (math.nan, 1500.0), (1500.0, math.inf), (-math.inf, -math.inf),
])  # fmt: skip
def test_nan_and_inf_are_never_equal(recorded: float, replayed: float) -> None:
    rec, rep = [sp(0.0, 1500.0, 100.0), sp(1.0, recorded, 100.0)], [sp(0.0, 1500.0, 100.0), sp(1.0, replayed, 100.0)]
    c = compare_setpoints(rec, rep, Tolerance())
    assert not c["equal_within_tolerance"] and c["non_finite_steps"] == 1 and c["differing_steps"] == 1
    row = c["first_differences"][0]
    assert row["t_s"] == 1.0
    assert row["engine_speed_rpm"]["non_finite"] == f"recorded {recorded!r}, replayed {replayed!r}"
    assert c["max_abs_diff"]["engine_speed_rpm"] == math.inf
    verdict = describe_comparison(c)[0]
    assert verdict.startswith("setpoints DIFFERENT") and verdict.endswith(", 1 with NaN or inf")


def test_json_writer_keeps_non_finite_values_valid(tmp_path: Path) -> None:
    """NaN, inf and -inf (Python or numpy) are written as null: the file parses as strict JSON."""
    payload = {"a": [1.0, math.inf, -math.inf, math.nan], "b": np.float64(np.inf), "c": np.array([np.nan, 2.0]),
               "d": {"e": (np.float32(-np.inf), 3)}}  # fmt: skip
    write_json(tmp_path / "x.json", payload)

    def refuse(name: str) -> float:
        raise AssertionError(name)

    assert json.loads((tmp_path / "x.json").read_text(), parse_constant=refuse) == {
        "a": [1.0, None, None, None], "b": None, "c": [None, 2.0], "d": {"e": [None, 3]}}
