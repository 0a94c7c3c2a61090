"""PlannerParams: loaded from config/speed_planner.yaml, strict about keys and values."""

from __future__ import annotations

from pathlib import Path

import pytest

from tracked_ems.config import from_mapping
from tracked_ems.planning.params import PlannerParams, load_planner_params


def test_config_file_loads_the_documented_limits() -> None:
    params = load_planner_params()
    assert params.v_max_mps == 8.0 and params.a_lat_max_mps2 == 2.0
    assert params.a_max_mps2 == 1.0 and params.d_max_mps2 == 1.5 and params.j_max_mps3 == 1.0
    assert params.jerk_limit is True and params.window_m == 200.0 and params.dt_s == 1.0


def test_unknown_key_is_an_error(tmp_path: Path) -> None:
    path = tmp_path / "p.yaml"
    path.write_text("speed_planner:\n  ros__parameters:\n    v_max_mps: 5.0\n    vmax: 3.0\n")
    with pytest.raises(ValueError, match="vmax"):
        load_planner_params(path)


@pytest.mark.parametrize("name", ["v_max_mps", "a_lat_max_mps2", "a_max_mps2", "d_max_mps2", "j_max_mps3"])
@pytest.mark.parametrize("value", [0.0, -1.0])
def test_zero_or_negative_limit_is_an_error(name: str, value: float) -> None:
    with pytest.raises(ValueError, match=name):
        from_mapping(PlannerParams, {name: value}, "test")


def test_limits_report_the_kinematic_limits() -> None:
    assert PlannerParams(v_max_mps=5.0).limits == {
        "v_max_mps": 5.0, "a_lat_max_mps2": 2.0, "a_max_mps2": 1.0, "d_max_mps2": 1.5, "j_max_mps3": 1.0}
