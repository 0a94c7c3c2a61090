"""The simulate / model command-line contract (DESIGN.md), run in-process through ``main``."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator

from tracked_ems.cli import main
from tracked_ems.sim.report import TRACE_COLUMNS

SHARED = Path(__file__).resolve().parents[3] / "shared" / "data"
SUMMARY_KEYS = ("fuel_g", "fuel_equiv_g", "soc_initial", "soc_final", "soc_min", "soc_max", "distance_m",
                "duration_s", "wall_s")


@pytest.fixture(scope="module")
def default_rule_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim")
    assert main(["simulate", "--scenario", "default", "--strategy", "rule", "--json", str(out / "s.json"),
                 "--trace", str(out / "t.csv")]) == 0
    assert main(["model", "--json", str(out / "m.json")]) == 0
    with (out / "t.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    return json.loads((out / "s.json").read_text()), rows, json.loads((out / "m.json").read_text())


def test_summary_and_trace_have_the_contract_keys(default_rule_run):
    summary, rows, _ = default_rule_run
    assert set(SUMMARY_KEYS) <= set(summary)
    assert set(TRACE_COLUMNS) <= set(rows[0])
    fuel = sum(float(r["fuel_rate_gps"]) * float(r["dt_s"]) for r in rows)
    assert summary["fuel_g"] == pytest.approx(fuel, rel=1e-6)
    assert 15 * 60 <= summary["duration_s"] <= 30 * 60  # the default course is a 15-30 min drive


def test_trace_holds_the_dc_bus_balance(default_rule_run):
    _, rows, _ = default_rule_run
    for r in rows:
        lhs = float(r["p_gen_w"]) + float(r["p_batt_w"])
        rhs = float(r["p_req_w"]) + float(r["p_brake_w"])
        assert lhs == pytest.approx(rhs, abs=1e-3)
        assert float(r["p_brake_w"]) >= 0.0


def test_model_export_reproduces_the_trace_fuel(default_rule_run):
    summary, rows, model = default_rule_run
    fmap = model["engine"]["fuel_map"]
    speeds, torques = np.array(fmap["speed_rpm"]), np.array(fmap["torque_nm"])
    phi = RegularGridInterpolator((speeds, torques), np.array(fmap["fuel_rate_gps"]))
    n = np.clip([float(r["engine_speed_rpm"]) for r in rows], speeds[0], speeds[-1])
    t = np.clip([float(r["engine_torque_nm"]) for r in rows], torques[0], torques[-1])
    dt = np.array([float(r["dt_s"]) for r in rows])
    assert float(np.sum(phi(np.column_stack([n, t])) * dt)) == pytest.approx(summary["fuel_g"], rel=0.005)
    for key in ("soc", "voc_v", "r_dis_ohm", "r_chg_ohm", "capacity_ah", "p_charge_max_w", "p_discharge_max_w"):
        assert key in model["battery"]
    for key in ("soc_min", "soc_max", "engine_speed_min_rpm", "engine_speed_max_rpm",
                "engine_speed_rate_max_rpm_per_s", "genset_power_max_w", "engine_stop_allowed"):
        assert key in model["limits"]
    assert model["sources"]["engine"]


def run_cli(args, capsys):
    code = main(args)
    captured = capsys.readouterr()
    return code, captured.err


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("x_m,y_m\n0,0\n", "at least 2 points"),
        ("x_m,y_m\n0,0\nnan,1\n", "NaN"),
        ("time_s,speed_m_s\n0,1\n0,2\n", "increase"),
        ("time,v\n0,1\n1,2\n", "expected columns"),
    ],
)
def test_bad_scenario_gives_one_clear_line(tmp_path, capsys, content, message):
    path = tmp_path / "bad.csv"
    path.write_text(content)
    code, err = run_cli(["simulate", "--scenario", str(path), "--strategy", "rule", "--json",
                         str(tmp_path / "o.json")], capsys)
    assert code != 0
    assert len(err.strip().splitlines()) == 1 and message in err and str(path) in err
    assert "Traceback" not in err


def test_missing_file_and_bad_option(tmp_path, capsys):
    code, err = run_cli(["simulate", "--scenario", str(tmp_path / "no.csv"), "--strategy", "rule", "--json",
                         str(tmp_path / "o.json")], capsys)
    assert code != 0 and "not found" in err and len(err.strip().splitlines()) == 1
    code, err = run_cli(["simulate", "--strategy", "mpc", "--predictor", "crystal-ball", "--json",
                         str(tmp_path / "o.json")], capsys)
    assert code != 0 and "crystal-ball" in err
    with pytest.raises(SystemExit) as info:
        main(["simulate", "--strategy", "rule", "--json", "x.json", "--no-such-option"])
    assert info.value.code != 0


@pytest.mark.skipif(not SHARED.is_dir(), reason="no shared data")
@pytest.mark.parametrize("track", sorted(p.name for p in (SHARED / "paths").glob("*.csv")))
def test_rule_runs_on_every_real_track_with_power_balance(tmp_path, track):
    out = tmp_path / "s.json"
    assert main(["simulate", "--scenario", str(SHARED / "paths" / track), "--strategy", "rule",
                 "--json", str(out)]) == 0
    summary = json.loads(out.read_text())
    assert summary["power_balance_max_error_w"] < 1e-6
    assert summary["distance_m"] > 1000.0
    assert 0.6 <= summary["soc_min"] <= summary["soc_max"] <= 0.8
