"""The plan command-line contract (DESIGN.md): arrays, limits, flags; overrides; one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tracked_ems.cli import main

SHARED_PATHS = Path(__file__).resolve().parents[3] / "shared" / "data" / "paths"
ARRAYS = ("s_m", "v_mps", "a_mps2", "t_s", "curvature_1pm")
LIMITS = ("v_max_mps", "a_lat_max_mps2", "a_max_mps2", "d_max_mps2", "j_max_mps3")


def write_path(path: Path, x: np.ndarray, y: np.ndarray, extra: dict[str, np.ndarray] | None = None) -> Path:
    columns = {"x_m": x, "y_m": y, **(extra or {})}
    lines = [",".join(columns)] + [",".join(f"{c[i]:.6f}" for c in columns.values()) for i in range(x.size)]
    path.write_text("\n".join(lines) + "\n")
    return path


def run_plan(tmp_path: Path, path: Path, *options: str) -> dict:
    out = tmp_path / "plan.json"
    assert main(["plan", "--path", str(path), "--json", str(out), *options]) == 0
    return json.loads(out.read_text())


def test_contract_keys_and_a_stop_at_the_end_of_an_open_path(tmp_path: Path) -> None:
    x = np.linspace(0.0, 200.0, 101)
    result = run_plan(tmp_path, write_path(tmp_path / "p.csv", x, np.zeros_like(x)))
    assert set(ARRAYS) <= set(result) and set(LIMITS) == set(result["limits"])
    assert all(len(result[k]) == 101 for k in ARRAYS)
    assert result["converged"] is True and result["iterations"] >= 1 and result["wall_s"] > 0.0
    assert result["v_mps"][0] == 0.0 and result["v_mps"][-1] == 0.0 and max(result["v_mps"]) == pytest.approx(8.0)
    assert np.all(np.diff(result["t_s"]) > 0.0)
    assert result["limits"]["a_max_mps2"] == 1.0 and result["jerk_limit"] is True


def test_options_override_the_config(tmp_path: Path) -> None:
    x = np.linspace(0.0, 200.0, 101)
    path = write_path(tmp_path / "p.csv", x, np.zeros_like(x))
    result = run_plan(tmp_path, path, "--v-max", "5", "--a-max", "0.5", "--no-jerk-limit")
    assert result["limits"]["v_max_mps"] == 5.0 and result["jerk_limit"] is False
    assert max(result["v_mps"]) == pytest.approx(5.0)
    acc = np.diff(np.square(result["v_mps"])) / (2 * np.diff(result["s_m"]))
    assert acc.max() == pytest.approx(0.5)


def test_per_point_limits_and_stops_from_the_file(tmp_path: Path) -> None:
    x = np.linspace(0.0, 300.0, 151)
    cap = np.where((x > 100.0) & (x < 140.0), 2.0, 8.0)
    stop = np.where(x == 200.0, 30.0, 0.0)
    result = run_plan(tmp_path, write_path(tmp_path / "p.csv", x, np.zeros_like(x),
                                           {"v_max_mps": cap, "stop_s": stop}))
    v, s = np.asarray(result["v_mps"]), np.asarray(result["s_m"])
    assert v[cap < 8.0].max() <= 2.0 + 1e-9  # a straight path: points map 1:1
    assert v[np.argmin(np.abs(s - 200.0))] == 0.0


@pytest.mark.skipif(not SHARED_PATHS.is_dir(), reason="shared data not present")
def test_a_real_closed_track_is_planned_for_one_lap(tmp_path: Path) -> None:
    result = run_plan(tmp_path, SHARED_PATHS / "tumftm_norisring_centerline.csv")
    assert result["closed"] is True and result["converged"] is True
    assert result["s_m"][-1] == pytest.approx(result["length_m"])
    assert 0.0 < max(np.abs(result["curvature_1pm"])) < 0.2  # smoothed: no 1/m spikes from point noise


@pytest.mark.parametrize(
    ("options", "message"),
    [(["--a-max", "-1"], "a_max_mps2"), (["--j-max", "0"], "j_max_mps3"), (["--v0", "-2"], "initial speed")],
)
def test_bad_values_exit_2_with_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str], options: list[str],
                                         message: str) -> None:
    x = np.linspace(0.0, 50.0, 11)
    path = write_path(tmp_path / "p.csv", x, np.zeros_like(x))
    assert main(["plan", "--path", str(path), "--json", str(tmp_path / "o.json"), *options]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


def test_a_path_with_too_few_points_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write_path(tmp_path / "p.csv", np.array([1.0, 1.0]), np.array([2.0, 2.0]))
    assert main(["plan", "--path", str(path), "--json", str(tmp_path / "o.json")]) == 2
    assert "same" in capsys.readouterr().err or "distinct" in capsys.readouterr().err
