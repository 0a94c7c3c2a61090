"""`plan` and `simulate` on hostile scenario files and options, in-process (issue 15): exit 0 or 2 with
one line on stderr, never a traceback; sizes the control period cannot take are refused at start."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from tracked_ems.cli import main
from tracked_ems.ems.dp import DpGrid, check_dp_size, dp_memory_bytes
from tracked_ems.ems.mpc import Mpc, MpcParams
from tracked_ems.errors import InputError
from tracked_ems.model.powertrain import load_powertrain

FIELDS = st.sampled_from(["0", "1", "-1", "5", "20", "0.3", "1e308", "-1e308", "1e309", "nan", "inf", "", "abc",
                          "1e-320", "9" * 400, "3600", "1e7", "\x00", '"'])
SMALL = st.sampled_from(["0", "1", "2", "5", "0.2", "0.5"])
COLUMNS = ["x_m", "y_m", "time_s", "speed_m_s", "grade", "grade_rad", "stop_s", "v_max_mps", "rolling_resistance"]


@st.composite
def hostile_scenario(draw: st.DrawFn) -> bytes:
    header = list(dict.fromkeys(draw(st.sampled_from([["x_m", "y_m"], ["time_s", "speed_m_s"], []]))
                                + draw(st.lists(st.sampled_from(COLUMNS), max_size=3))))
    rows = []
    sane = draw(st.booleans())  # one hostile field at most, so runs get through to planning and driving
    for i in range(draw(st.integers(0, 10))):
        fields = SMALL if sane or draw(st.booleans()) else FIELDS
        rows.append(",".join(str(10 * i) if name in ("x_m", "time_s") and (sane or draw(st.booleans()))
                             else draw(fields) for name in header))
    if sane and rows and draw(st.booleans()):
        rows[draw(st.integers(0, len(rows) - 1))] += "," + draw(FIELDS)
    end = draw(st.sampled_from(["\n", "\r\n", "\r"]))
    return (end.join([",".join(header), *rows]) + end).encode()


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    """``main(argv)``: (exit code, stderr); it must not hang: done within 30 s, or a drive that long
    (a zigzag of 3.6 km legs at pivot-turn speeds is an 8 h drive: ~60 s) at < 5 ms per simulated s."""
    started = time.perf_counter()
    code = main(argv)
    err = capsys.readouterr().err
    elapsed = time.perf_counter() - started
    if elapsed >= 30.0:
        out = json.loads(Path(argv[argv.index("--json") + 1]).read_text())
        assert elapsed < 5e-3 * out["duration_s"], f"{elapsed:.0f} s for a {out['duration_s']:.0f} s drive"
    return code, err


def assert_clean(code: int, err: str) -> None:
    event(f"exit {code}")
    assert code in (0, 2), err
    if code == 2:
        lines = err.strip("\n").split("\n")
        assert len(lines) == 1 and "error:" in lines[0] and "Traceback" not in err


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.one_of(hostile_scenario(), st.binary(max_size=120)))
def test_plan_on_hostile_files(tmp_path: Path, capsys: pytest.CaptureFixture[str], data: bytes) -> None:
    path = tmp_path / "hostile.csv"
    path.write_bytes(data)
    assert_clean(*run(["plan", "--path", str(path), "--json", str(tmp_path / "out.json")], capsys))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture],
          derandomize=True)  # the same 25 files each run: the suite's time does not hinge on drawing an 8 h drive
@given(data=hostile_scenario())
def test_simulate_on_hostile_files(tmp_path: Path, capsys: pytest.CaptureFixture[str], data: bytes) -> None:
    path = tmp_path / "hostile.csv"
    path.write_bytes(data)
    assert_clean(*run(["simulate", "--scenario", str(path), "--strategy", "rule", "--json",
                       str(tmp_path / "out.json")], capsys))


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["simulate", "--strategy", "mpc", "--horizon", "inf"], "--horizon must be within [1, 1000] s"),
        (["simulate", "--strategy", "mpc", "--horizon", "1e300"], "--horizon must be within"),
        (["simulate", "--strategy", "mpc", "--horizon", "nan"], "--horizon must be within"),
        (["simulate", "--strategy", "mpc", "--horizon", "999"], "longer than the 1 s control period"),
        (["simulate", "--strategy", "rule", "--scenario", "{tmp}"], "is a directory"),
        (["plan", "--path", "{tmp}"], "is a directory"),
    ],
)
def test_refused_at_start_with_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str],
                                        message: str) -> None:
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv] + ["--json", str(tmp_path / "o.json")]
    started = time.perf_counter()
    code, err = run(argv, capsys)
    assert code == 2 and message in err and err.count("\n") == 1
    assert time.perf_counter() - started < 5.0  # before any driving
    assert not (tmp_path / "o.json").exists()


def test_stop_on_the_last_point_plans(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    x = np.linspace(0.0, 100.0, 51)
    stop = np.zeros_like(x)
    stop[-1] = 30.0
    path = tmp_path / "p.csv"
    path.write_text("x_m,y_m,stop_s\n" + "".join(f"{a},0,{s}\n" for a, s in zip(x, stop)))
    code, err = run(["plan", "--path", str(path), "--json", str(tmp_path / "o.json")], capsys)
    assert code == 0, err
    code, err = run(["simulate", "--scenario", str(path), "--strategy", "rule", "--json",
                     str(tmp_path / "s.json")], capsys)
    assert code == 0, err


# --- the DP size estimate (ems.dp.dp_memory_bytes) -------------------------------------------------

PT = load_powertrain()


def test_memory_estimate_counts_the_arrays() -> None:
    # cost-to-go (6 x 21 x 12), transitions 8 x (12 x 7 x 41), a stage 2 x (21 x 12 x 7 x 41) + 21 x 12 x 41,
    # battery 4 x (5 x 21 x 41): all float64
    expected = 8 * (6 * 21 * 12 + 8 * 12 * 7 * 41 + 2 * 21 * 12 * 7 * 41 + 21 * 12 * 41 + 4 * 5 * 21 * 41)
    assert dp_memory_bytes(5, 21, 12, 41, 7) == expected


@pytest.mark.parametrize(
    ("params", "grid", "message"),
    [
        (MpcParams(horizon_steps=40, soc_points=10_000), DpGrid(300, 41),
         r"40 stages x 10000 SOC x 300 speed .*GiB, over"),
        (MpcParams(soc_points=100_000), DpGrid(), r"GiB, over the 2 GiB budget"),
        (MpcParams(), DpGrid(10_000, 10_000), r"GiB, over"),
        (MpcParams(horizon_steps=40, soc_points=2000), DpGrid(), r"s per solve, longer than the 1 s control period"),
    ],
)
def test_mpc_refuses_sizes_at_construction(params: MpcParams, grid: DpGrid, message: str) -> None:
    started = time.perf_counter()
    with pytest.raises(InputError, match=message) as info:
        Mpc(PT, params, grid)
    assert "\n" not in str(info.value) and time.perf_counter() - started < 1.0


def test_default_sizes_pass_and_global_dp_is_bounded_by_its_stages() -> None:
    Mpc(PT)  # the default MPC
    check_dp_size("global DP", 86_400, 82, DpGrid(), PT, 1.0)  # a day at the default grid fits
    with pytest.raises(InputError, match="global DP: 86400 stages"):
        check_dp_size("global DP", 86_400, 82, DpGrid(speed_points=100), PT, 1.0)
