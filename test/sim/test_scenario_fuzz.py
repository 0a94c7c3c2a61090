"""Fuzz of the scenario loader (issue 15): hostile CSV files give a scenario within the bounds or one
InputError line, never another exception or a hang; a loaded path scenario also gives a geometry."""

from __future__ import annotations

import time

import numpy as np
import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

from tracked_ems.errors import InputError
from tracked_ems.planning import load_planner_params, path_geometry
from tracked_ems.sim import scenario as sc
from tracked_ems.sim.scenario import PathScenario, TraceScenario, load_scenario

NUMBERS = st.one_of(
    st.sampled_from(["0", "1", "-1", "2.5", "0.1", "1e308", "-1e308", "1e309", "1e-320", "nan", "inf", "-inf",
                     "", "abc", "1_0", "9" * 400, "0.7", "3600", "86401", "1e7", "-0"]),
    st.floats(width=64).map(repr),
    st.integers(-1000, 1000).map(str),
)
COLUMNS = ["x_m", "y_m", "time_s", "speed_m_s", "grade", "grade_rad", "stop_s", "v_max_mps", "rolling_resistance",
           "w_tr_right_m"]


@st.composite
def scenario_csv(draw: st.DrawFn) -> bytes:
    kind = draw(st.sampled_from([["x_m", "y_m"], ["time_s", "speed_m_s"], []]))
    extra = draw(st.lists(st.sampled_from(COLUMNS), max_size=3))
    ordered = draw(st.booleans())  # increasing time / a plausible path, so more files get far
    header = list(dict.fromkeys(kind + extra)) if ordered or draw(st.booleans()) else kind + extra
    n = draw(st.integers(0, 12))
    good = st.sampled_from(["0", "0.1", "0.5", "1", "0.2"])  # within every column's bounds
    rows = []
    for i in range(n):
        fields = good if ordered and draw(st.integers(0, 3)) else NUMBERS
        row = [str(i * 10) if ordered and name in ("x_m", "time_s") else draw(fields) for name in header]
        if not ordered and draw(st.integers(0, 9)) == 0:
            row = row[:-1]
        rows.append(",".join(row))
    end = draw(st.sampled_from(["\n", "\r\n", "\r"]))
    lines = [",".join(header), *rows]
    if draw(st.booleans()):
        lines.insert(draw(st.integers(0, len(lines))), "# comment")
    return end.join(lines).encode() + end.encode()


def check_scenario(scenario: PathScenario | TraceScenario) -> None:
    if isinstance(scenario, PathScenario):
        assert 2 <= scenario.n_points <= sc.MAX_POINTS
        for values in (scenario.x_m, scenario.y_m, scenario.grade_rad, scenario.stop_s):
            assert np.all(np.isfinite(values))
        assert np.all(np.abs(scenario.grade_rad) < sc.MAX_GRADE_RAD)
        assert np.all((scenario.stop_s >= 0) & (scenario.stop_s <= sc.MAX_STOP_S))
        params = load_planner_params()
        try:
            geometry = path_geometry(scenario.x_m, scenario.y_m, noise_m=params.path_noise_m,
                                     min_segment_m=params.min_segment_m)
        except InputError as error:
            assert "\n" not in str(error)
        else:
            assert np.all(np.isfinite(geometry.curvature_1pm)) and 0.0 < geometry.length_m < np.inf
    else:
        assert scenario.duration_s <= sc.MAX_DURATION_S and np.all(np.diff(scenario.time_s) > 0)
        assert np.all((scenario.speed_mps >= 0) & (scenario.speed_mps <= sc.MAX_SPEED_MPS))
        assert np.all(np.abs(scenario.grade_rad) < sc.MAX_GRADE_RAD)


@settings(max_examples=300, deadline=None)
@given(data=st.one_of(scenario_csv(), st.binary(max_size=200)))
def test_hostile_scenario_files(tmp_path_factory: pytest.TempPathFactory, data: bytes) -> None:
    path = tmp_path_factory.getbasetemp() / "hostile_scenario.csv"
    path.write_bytes(data)
    started = time.perf_counter()
    try:
        scenario = load_scenario(path)
    except InputError as error:
        event("refused")
        message = str(error)
        assert message and "\n" not in message and "\r" not in message and str(path) in message
    else:
        event(type(scenario).__name__)
        check_scenario(scenario)
    assert time.perf_counter() - started < 5.0
