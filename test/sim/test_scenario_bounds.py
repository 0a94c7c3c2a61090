"""Scenario bounds (issue 15, defect 6): what sizes work is refused on loading, with one line; and a
stop on the last path point works."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from tracked_ems.errors import InputError
from tracked_ems.sim import scenario as sc
from tracked_ems.sim.drivers import PathDriver, drive_scenario
from tracked_ems.sim.scenario import load_scenario
from tracked_ems.tables import read_table


def write(tmp_path: Path, text: str, name: str = "s.csv") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def path_csv(x: np.ndarray, y: np.ndarray, **columns: np.ndarray) -> str:
    cols = {"x_m": x, "y_m": y, **columns}
    return ",".join(cols) + "\n" + "".join(",".join(f"{c[i]:.6g}" for c in cols.values()) + "\n"
                                           for i in range(x.size))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("x_m,y_m\n0,0\n1e8,0\n", "|x_m|, |y_m| must be <= 1e+07"),
        ("x_m,y_m\n0,0\n1e300,1e300\n", "must be <= 1e+07"),
        ("x_m,y_m\n0,0\n60000,0\n0,0\n", "more than 100 km"),
        ("x_m,y_m,stop_s\n0,0,0\n10,0,1e9\n", "stop_s must be >= 0 and <= 3600"),
        ("x_m,y_m,v_max_mps\n0,0,5\n10,0,1e9\n", "v_max_mps must be >= 0 and <= 100"),
        ("time_s,speed_m_s\n0,0\n1e7,1\n", "more than 86400 s"),
        ("time_s,speed_m_s\n-1e308,0\n1e308,1\n", "line 2: |time_s| must be <= 1e+10"),
        ("time_s,speed_m_s\n0,0\n1,1e6\n", "speed_m_s must be >= 0 and <= 100"),
        ("time_s,speed_m_s,grade\n0,0,0\n1,1,1.5\n", "grade (rise over run) must be within +-1"),
        ("time_s,speed_m_s,grade\n0,0,-1e300\n1,1,0\n", "grade (rise over run)"),
        ("x_m,y_m,grade_rad\n0,0,0\n1,0,0.9\n", "grade_rad must be within"),
    ],
)
def test_out_of_bounds_is_one_line_naming_the_file(tmp_path: Path, text: str, message: str) -> None:
    path = write(tmp_path, text)
    with pytest.raises(InputError, match=re.escape(message)) as info:
        load_scenario(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_dwell_times_add_up_to_a_bound(tmp_path: Path) -> None:
    n = 30
    x = np.arange(n, dtype=float) * 10.0
    with pytest.raises(InputError, match="dwell times add up"):
        load_scenario(write(tmp_path, path_csv(x, np.zeros(n), stop_s=np.full(n, 3600.0))))


def test_too_many_points_is_refused_while_reading(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sc, "MAX_POINTS", 50)
    x = np.arange(51, dtype=float)
    with pytest.raises(InputError, match="line 52: more than 50 rows"):
        load_scenario(write(tmp_path, path_csv(x, np.zeros_like(x))))
    assert load_scenario(write(tmp_path, path_csv(x[:50], np.zeros(50)))).n_points == 50


def test_a_directory_is_one_line(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="is a directory"):
        load_scenario(tmp_path)


def test_bounds_admit_the_bundled_and_the_shared_scenarios() -> None:
    for name in ("default", *sc.BUNDLED_SCENARIOS):
        assert load_scenario(name).n_points > 100
    shared = next((p / "shared" / "data" for p in Path(__file__).resolve().parents
                   if (p / "shared" / "data" / "paths").is_dir()), None)
    if shared is None:
        pytest.skip("no ../shared/data")
    for path in sorted((shared / "paths").glob("*.csv")):
        assert load_scenario(path).n_points > 100
    cycles = [p for p in sorted((shared / "cycles").glob("*.csv")) if "time_s" in read_table(p)]
    assert cycles
    for path in cycles:
        assert load_scenario(path).duration_s > 60.0


def test_laps_are_bounded_by_the_route_length() -> None:
    scenario = load_scenario("default")
    theta = np.linspace(0.0, 2.0 * np.pi, 200, endpoint=False)
    loop = sc.PathScenario("loop", 100.0 * np.cos(theta), 100.0 * np.sin(theta), np.zeros(200), None, None,
                           np.zeros(200), "loop")
    with pytest.raises(InputError, match="laps of 0.6 km is more than 100 km"):
        PathDriver(loop, laps=200)
    assert PathDriver(loop, laps=3).route_length_m == pytest.approx(3 * 2 * np.pi * 100.0, rel=1e-3)
    assert scenario.n_points > 0


@pytest.mark.parametrize("closed", [False, True])
def test_a_stop_on_the_last_point_is_served(tmp_path: Path, closed: bool) -> None:
    if closed:
        theta = np.linspace(0.0, 2.0 * np.pi, 200, endpoint=False)
        x, y = 60.0 * np.cos(theta), 60.0 * np.sin(theta)
    else:
        x = np.linspace(0.0, 300.0, 151)
        y = np.zeros_like(x)
    stop = np.zeros_like(x)
    stop[-1], stop[x.size // 2] = 20.0, 10.0
    scenario = load_scenario(write(tmp_path, path_csv(x, y, stop_s=stop)))
    drive = drive_scenario(scenario, dt_s=1.0, horizon_steps=5)
    standing = drive.v_mps == 0.0
    assert drive.v_mps[-1] == 0.0 and drive.distance_m > 250.0
    # the mid stop (10 s) and the last one (20 s): two runs of standing after the start
    runs = np.flatnonzero(np.diff(standing.astype(int)) == 1)
    assert runs.size == 2
    assert np.sum(standing) >= 1 + 10 + 20
