"""A field bag as a scenario (``evaluate/simulate --scenario BAG``, tracked_ems.replay.scenario): the
drive of the bundled stop-and-go course, written as a vehicle stack records it (test/field_drive.py:
foreign names, sqlite3, odometry at 10 Hz with the grade in its pitch, battery and genset power),
re-evaluated, lands on the same fuel and the same gap to global DP as the course itself, within
the driver's noise (the trace is tracked again with the driver's lag). Bad input in a bag is one
line naming the bag, the topic and the time, as in a CSV."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from bag_samples import FOREIGN_NAMES, NS, REMAP_ARGS, write_foreign_bag
from field_drive import field_messages, write_field_bag

from tracked_ems.cli import main
from tracked_ems.errors import InputError
from tracked_ems.experiments.strategy_eval import exact_dp_fuel_g
from tracked_ems.model.powertrain import load_powertrain
from tracked_ems.replay.scenario import bag_scenario
from tracked_ems.sim.closed_loop import RunResult
from tracked_ems.sim.drivers import Drive, drive_scenario
from tracked_ems.sim.scenario import load_scenario
from tracked_ems.sim.strategies import run_global_dp, run_rule

pytestmark = pytest.mark.replay

REMAP = {theirs: ours for ours, theirs in FOREIGN_NAMES.items()}
COURSE = "stop_and_go"


@pytest.fixture(scope="module")
def course() -> tuple[Drive, RunResult]:
    drive = drive_scenario(load_scenario(COURSE))
    return drive, run_rule(drive, load_powertrain())


@pytest.fixture(scope="module")
def field_bag(course: tuple[Drive, RunResult], tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_field_bag(tmp_path_factory.mktemp("field") / "drive", *course)


def scored(drive: Drive) -> dict[str, dict[str, float]]:
    """Rule and global DP on ``drive``, each scored exactly (the MPC too would double the test's time:
    on this bag it was +1.6 %, gap 0.12 -> 0.10 %, README "A field drive as a scenario")."""
    pt = load_powertrain()
    runs = {"rule": run_rule(drive, pt), "global_dp": run_global_dp(drive, pt)}
    out = {}
    for name, run in runs.items():
        dp = exact_dp_fuel_g(drive, pt, run.soc_final) if name != "global_dp" else run.fuel_g
        out[name] = {"fuel_g": run.fuel_g, "soc_final": run.soc_final, "gap_pct": 100.0 * (run.fuel_g - dp) / dp}
    return out


def test_the_bag_gives_back_the_drive_it_recorded(course: tuple[Drive, RunResult], field_bag: Path) -> None:
    drive, _ = course
    found = bag_scenario(field_bag, REMAP)
    s = found.scenario
    assert found.info["grade_source"] == "odometry pitch"
    assert found.info["rolling_resistance_source"].startswith("estimated from bus power")
    assert s.duration_s == pytest.approx(drive.duration_s - 0.1, abs=0.15)  # the last odometry is at T - 0.1 s
    middle = drive.t_s[:-1] - drive.t_s[0] + 0.5
    assert np.abs(np.interp(middle[:-1], s.time_s, s.grade_rad) - drive.grade_rad[:-1]).max() < 1e-3
    assert np.abs(np.interp(drive.t_s[:-1], s.time_s, s.speed_mps) - drive.v_mps[:-1]).max() < 0.05
    assert s.rolling_resistance is not None and s.measured
    estimated = float(np.mean(np.interp(middle, s.time_s, s.rolling_resistance)))
    assert estimated == pytest.approx(float(np.mean(drive.rolling_resistance)), rel=0.03)


@pytest.mark.slow
def test_a_field_bag_scores_like_the_course_it_drove(course: tuple[Drive, RunResult], field_bag: Path) -> None:
    """Measured: fuel +1.3 % (rule) and +1.4 % (DP), the rule's gap to DP 6.14 -> 6.51 % (stop_and_go, 817 s)."""
    on_course = scored(course[0])
    on_bag = scored(drive_scenario(bag_scenario(field_bag, REMAP).scenario))
    for name, ref in on_course.items():
        got = on_bag[name]
        print(f"{name}: course {ref['fuel_g']:.1f} g (gap {ref['gap_pct']:.2f} %), bag {got['fuel_g']:.1f} g "
              f"(gap {got['gap_pct']:.2f} %), {100 * (got['fuel_g'] / ref['fuel_g'] - 1):+.2f} %")
        assert got["fuel_g"] == pytest.approx(ref["fuel_g"], rel=0.03)
        assert got["gap_pct"] == pytest.approx(ref["gap_pct"], abs=1.0)
    assert on_bag["global_dp"]["fuel_g"] < on_bag["rule"]["fuel_g"]


def run_cli(capfd: pytest.CaptureFixture[str], *args: str) -> tuple[int, str]:
    capfd.readouterr()
    code = main(list(args))
    captured = capfd.readouterr()
    return code, captured.out + captured.err


def test_simulate_takes_a_bag_with_remap(field_bag: Path, tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "s.json"
    code, text = run_cli(capfd, "simulate", "--scenario", str(field_bag), *REMAP_ARGS, "--strategy", "rule",
                         "--json", str(out))
    assert code == 0, text
    summary: dict[str, Any] = json.loads(out.read_text())
    assert summary["derived_from_bag"]["odometry_messages"] > 8000
    assert summary["duration_s"] > 800 and summary["fuel_g"] > 0


def test_a_bag_without_odometry_names_the_remap(field_bag: Path, tmp_path: Path,
                                                capfd: pytest.CaptureFixture[str]) -> None:
    code, text = run_cli(capfd, "simulate", "--scenario", str(field_bag), "--strategy", "rule",
                         "--json", str(tmp_path / "s.json"))
    assert code == 2
    assert "/vehicle/odom" in text and "--remap /odom:=/vehicle/odom" in text and "Traceback" not in text


def bad_bag(tmp_path: Path, course: tuple[Drive, RunResult], k: int, speed: float) -> Path:
    """The first 40 s of the field bag, odometry sample ``k`` reporting ``speed``; zstd MCAP."""
    messages = [m for m in field_messages(*course, speeds={k: speed}) if m[1] < 43 * NS]
    return write_foreign_bag(tmp_path / f"bad_{k}", messages, storage="mcap", compression="zstd")


@pytest.mark.parametrize(("speed", "says"), [(math.nan, "speed"), (math.inf, "speed"), (250.0, "<= 100 m/s")])
def test_bad_odometry_in_a_bag_is_one_line_naming_topic_and_time(
    course: tuple[Drive, RunResult], tmp_path: Path, speed: float, says: str
) -> None:
    bag = bad_bag(tmp_path, course, 37, speed)
    with pytest.raises(InputError) as err:
        bag_scenario(bag, REMAP)
    text = str(err.value)
    assert "\n" not in text and str(bag) in text and says in text
    assert "/vehicle/odom at t = 6.7" in text  # odometry sample 37 at 10 Hz after the bag's start at 3 s


Quaternion = tuple[float, float, float, float]


def odometry_only(tmp_path: Path, name: str, stamps_ns: list[int], quaternion: Quaternion) -> Path:
    from bag_samples import header

    from tracked_ems.bags.messages import new_message, serialize
    from tracked_ems.ros.topics import GRAPH_TOPICS, TOPIC_ODOM

    messages = []
    for t_ns in stamps_ns:
        msg = new_message("nav_msgs/msg/Odometry", header=header(t_ns, "odom"))
        q = msg.pose.pose.orientation
        q.x, q.y, q.z, q.w = quaternion
        messages.append((FOREIGN_NAMES[TOPIC_ODOM], t_ns, serialize(msg), GRAPH_TOPICS[TOPIC_ODOM]))
    return write_foreign_bag(tmp_path / name, messages)


@pytest.mark.parametrize(("stamps", "quaternion", "says"), [
    ([NS, 2 * NS], (0.0, 0.0, 0.0, 0.0), "is not a rotation"),
    ([NS], (0.0, 0.0, 0.0, 1.0), "has 1 message(s); a drive needs at least 2"),
    ([NS, NS + 90_000 * NS], (0.0, 0.0, 0.0, 1.0), "more than 86400 s"),
])
def test_a_hostile_odometry_is_one_line(tmp_path: Path, stamps: list[int], quaternion: Quaternion, says: str) -> None:
    bag = odometry_only(tmp_path, "hostile", stamps, quaternion)
    with pytest.raises(InputError) as err:
        bag_scenario(bag, REMAP)
    assert says in str(err.value) and "\n" not in str(err.value)


def test_a_parked_vehicle_is_a_drive_of_standstill(tmp_path: Path) -> None:
    bag = odometry_only(tmp_path, "parked", [NS + k * NS // 10 for k in range(300)], (0.0, 0.0, 0.0, 1.0))
    found = bag_scenario(bag, REMAP)
    assert found.scenario.speed_mps.max() == 0.0 and found.scenario.rolling_resistance is None
    assert found.info["rolling_resistance_source"].startswith("vehicle default")
    assert drive_scenario(found.scenario).distance_m == 0.0
