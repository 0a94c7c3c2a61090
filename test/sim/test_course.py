import argparse
import math

import numpy as np
import pytest
from scipy.spatial import cKDTree
from scipy.special import fresnel

from tracked_ems.cli import COMMANDS, make_scenarios
from tracked_ems.config import config_path, read_yaml
from tracked_ems.model.params import load_powertrain_params
from tracked_ems.model.vehicle import demand_power_w
from tracked_ems.sim.course import (
    BUNDLED_COURSES,
    CSV_COLUMNS,
    CourseSpec,
    Segment,
    arc,
    course_points,
    curve,
    nominal_duration_s,
    segment_table,
    straight,
    sustainable_speed_mps,
)
from tracked_ems.sim.scenario import BUNDLED_SCENARIOS, PathScenario, bundled_scenario_path, load_scenario

VEHICLE = load_powertrain_params().vehicle
POINTS = {name: course_points(make(), VEHICLE) for name, make in BUNDLED_COURSES.items()}


def three_point_curvature(x, y):
    """Signed curvature of the circle through each point and its two neighbours (interior points)."""
    ax, ay = x[1:-1] - x[:-2], y[1:-1] - y[:-2]
    bx, by = x[2:] - x[1:-1], y[2:] - y[1:-1]
    cross = ax * by - ay * bx
    return 2.0 * cross / (np.hypot(ax, ay) * np.hypot(bx, by) * np.hypot(ax + bx, ay + by))


def course(*segments, **kw):
    return CourseSpec("t", "test", tuple(segments), **kw)


def test_bundled_names_match_the_loader():
    assert tuple(BUNDLED_COURSES) == BUNDLED_SCENARIOS
    assert "make-scenarios" in COMMANDS


def test_bundled_files_are_what_make_scenarios_writes(tmp_path, capsys):
    parser = argparse.ArgumentParser()
    make_scenarios.register(parser.add_subparsers())
    args = parser.parse_args(["make-scenarios", "--out", str(tmp_path)])
    assert args.func(args) == 0
    for name in BUNDLED_SCENARIOS:
        assert (tmp_path / f"{name}.csv").read_bytes() == bundled_scenario_path(name).read_bytes(), name
    assert "proving_ground.csv" in capsys.readouterr().out


@pytest.mark.parametrize("name", BUNDLED_SCENARIOS)
def test_bundled_scenario_loads_with_every_column(name):
    sc = load_scenario(name)
    assert isinstance(sc, PathScenario) and sc.name == name
    assert bundled_scenario_path(name).read_text().splitlines()[0] == ",".join(CSV_COLUMNS)
    assert sc.rolling_resistance is not None and sc.v_max_mps is not None
    pts = POINTS[name]
    assert sc.n_points == pts.n_points
    np.testing.assert_allclose(sc.x_m, pts.x_m, atol=1e-5)
    np.testing.assert_allclose(sc.v_max_mps, pts.v_max_mps, atol=1e-9)
    np.testing.assert_array_equal(sc.stop_s, pts.stop_s)


def test_default_is_the_proving_ground():
    assert load_scenario("default").name == "proving_ground"


@pytest.mark.parametrize("name", BUNDLED_SCENARIOS)
def test_three_point_curvature_matches_the_intended_radii(name):
    sc, pts = load_scenario(name), POINTS[name]
    kappa = three_point_curvature(sc.x_m, sc.y_m)
    seg = pts.segment_index
    inside = seg[:-2] == seg[2:]  # the point and both neighbours on one section
    np.testing.assert_allclose(kappa[inside], pts.curvature_1pm[1:-1][inside], atol=2e-3, rtol=5e-3)
    # every arc's radius, from the spec, is what the points trace
    spec = BUNDLED_COURSES[name]()
    for i, segment in enumerate(spec.segments):
        on = inside & (seg[1:-1] == i)
        if segment.kind == "arc" and on.any():
            radius = 1.0 / np.abs(kappa[on])
            assert radius == pytest.approx(abs(1.0 / segment.curvature_1pm), rel=5e-3), segment.name
    assert np.max(np.abs(kappa)) <= 1.0 + 1e-3  # also across section joints
    assert np.max(np.abs(pts.curvature_1pm)) <= 1.0


@pytest.mark.parametrize("name", BUNDLED_SCENARIOS)
def test_points_are_closely_and_smoothly_spaced(name):
    pts = POINTS[name]
    step = np.hypot(np.diff(pts.x_m), np.diff(pts.y_m))
    assert step.max() <= 2.0 + 1e-6 and step.min() >= 0.1
    np.testing.assert_allclose(step, np.diff(pts.s_m), rtol=2e-3)  # chord ~ arc at <= 0.2 rad per point
    turn = np.abs(np.diff(np.unwrap(np.arctan2(np.diff(pts.y_m), np.diff(pts.x_m)))))
    assert turn.max() <= 0.2 + 1e-6  # heading continuous: no kinks between sections


@pytest.mark.parametrize("name", BUNDLED_SCENARIOS)
def test_course_never_crosses_itself(name):
    pts = POINTS[name]
    pairs = cKDTree(np.column_stack([pts.x_m, pts.y_m])).query_pairs(r=5.0, output_type="ndarray")
    assert np.all(np.abs(pts.s_m[pairs[:, 0]] - pts.s_m[pairs[:, 1]]) < 60.0)


@pytest.mark.parametrize("name", BUNDLED_SCENARIOS)
def test_column_ranges(name):
    sc = load_scenario(name)
    assert np.max(np.abs(sc.grade_rad)) <= 0.12 + 1e-9
    assert sc.rolling_resistance is not None and sc.v_max_mps is not None
    assert sc.rolling_resistance.min() >= 0.03 and sc.rolling_resistance.max() <= 0.12
    assert sc.v_max_mps.min() >= 1.0 and sc.v_max_mps.max() <= 8.0
    assert sc.stop_s[0] == 0.0 and sc.stop_s[-1] == 0.0  # start standing; the end is the last stop


@pytest.mark.parametrize("name", BUNDLED_SCENARIOS)
def test_every_speed_limit_is_sustainable(name):
    sc, pts = load_scenario(name), POINTS[name]
    assert sc.v_max_mps is not None and sc.rolling_resistance is not None
    power = demand_power_w(sc.v_max_mps, 0.0, sc.grade_rad, sc.v_max_mps * pts.curvature_1pm,
                           sc.rolling_resistance, VEHICLE)
    assert power.max() <= 70_000.0


def test_sustainable_speed_by_hand():
    m, g = VEHICLE.mass_kg, VEHICLE.g_mps2
    eta = VEHICLE.eta_motor * VEHICLE.eta_transmission
    drag = 0.5 * VEHICLE.air_density_kgpm3 * VEHICLE.drag_area_m2
    # flat gravel at 8 m/s: (f m g + drag v^2) v / eta
    p_flat = (0.06 * m * g + drag * 64.0) * 8.0 / eta
    assert p_flat == pytest.approx(51_860.0, rel=1e-3)  # the "~55 kW at 8 m/s" of the brief
    assert sustainable_speed_mps(np.array([0.0]), np.array([0.06]), np.array([0.0]), p_flat, VEHICLE)[0] == \
        pytest.approx(8.0, abs=1e-9)
    # 0.12 rad climb at 4 m/s, plus steering on R = 20 m: + (1/4) mu m g (v / R) L
    v = 4.0
    p = ((0.06 + math.sin(0.12)) * m * g + drag * v**2) * v / eta \
        + 0.25 * VEHICLE.steering_resistance * m * g * (v / 20.0) * VEHICLE.track_ground_length_m / eta
    assert sustainable_speed_mps(np.array([0.12]), np.array([0.06]), np.array([-0.05]), p, VEHICLE)[0] == \
        pytest.approx(v, abs=1e-9)


def test_durations_lengths_and_stops_are_in_their_targets():
    a_lat = float(read_yaml(config_path("speed_planner"))["a_lat_max_mps2"])
    pg, sg = POINTS["proving_ground"], POINTS["stop_and_go"]
    assert 15 * 60 <= nominal_duration_s(pg, a_lat) <= 28 * 60  # accelerations add ~1 min on top
    assert 6000.0 <= pg.length_m <= 9000.0
    dwell = pg.stop_s[pg.stop_s > 0]
    assert dwell.size >= 5 and dwell.min() >= 10 and dwell.max() <= 60
    assert 10 * 60 <= nominal_duration_s(sg, a_lat) <= 14 * 60
    stops = np.flatnonzero(sg.stop_s > 0)
    dwell = sg.stop_s[stops]
    assert dwell.size >= 15 and dwell.min() >= 5 and dwell.max() <= 30
    hops = np.diff(sg.s_m[np.concatenate(([0], stops, [sg.n_points - 1]))])
    assert hops.min() >= 50.0 and hops.max() <= 200.0


def test_proving_ground_has_every_feature():
    rows = segment_table(BUNDLED_COURSES["proving_ground"](), POINTS["proving_ground"])
    radii = [float(r["radius_m"]) for r in rows if r["kind"] == "arc"]
    assert any(30 <= r <= 80 for r in radii) and any(5 <= r <= 15 for r in radii)
    assert sum(1 <= r <= 3 for r in radii) >= 2
    assert max(float(r["length_m"]) for r in rows if r["kind"] == "straight") >= 500
    climb = [r for r in rows if float(r["grade_start_rad"]) >= 0.1 and float(r["grade_end_rad"]) >= 0.1]
    assert climb and all(100 <= float(r["length_m"]) <= 300 for r in climb)
    pg = POINTS["proving_ground"]
    assert np.any(pg.rolling_resistance >= 0.1) and np.any(pg.rolling_resistance <= 0.04)
    # a climb's limit is what the power budget allows, not the zone's 8 m/s
    steep = next(r for r in rows if r["name"] == "steep_climb")
    assert float(steep["zone_v_max_mps"]) == 8.0 and float(steep["v_max_min_mps"]) < 4.0
    # open course; the elevation returns to the start's
    assert math.hypot(pg.x_m[-1], pg.y_m[-1]) > 100.0
    rise = np.sum(np.diff(pg.s_m) * np.sin(0.5 * (pg.grade_rad[1:] + pg.grade_rad[:-1])))
    assert abs(rise) < 1.0


def test_straight_then_arc_by_hand():
    pts = course(straight("a", 10.0), arc("b", 5.0, 90.0)).segments
    p = course_points(course(*pts), VEHICLE)
    assert p.x_m[-1] == pytest.approx(15.0, abs=1e-9) and p.y_m[-1] == pytest.approx(5.0, abs=1e-9)
    assert p.heading_rad[-1] == pytest.approx(math.pi / 2)
    assert p.length_m == pytest.approx(10.0 + 5.0 * math.pi / 2)
    # 0.2 rad per point on R = 5: steps of 1 m on the arc
    assert np.diff(p.s_m)[-1] == pytest.approx(5.0 * (math.pi / 2) / math.ceil(5.0 * math.pi / 2))


def test_clothoid_matches_fresnel_integrals():
    length, kappa = 30.0, 0.1
    p = course_points(course(Segment("c", length, 0.0, kappa)), VEHICLE)
    c = kappa / length  # curvature rate: heading = c u^2 / 2
    scale = math.sqrt(math.pi / c)
    fs, fc = fresnel(length / scale)
    assert p.x_m[-1] == pytest.approx(scale * fc, abs=1e-6)
    assert p.y_m[-1] == pytest.approx(scale * fs, abs=1e-6)
    assert p.heading_rad[-1] == pytest.approx(kappa * length / 2)


def test_curve_turns_exactly_its_angle():
    segs = curve("c", 40.0, -90.0, 15.0)
    assert sum(s.turn_rad for s in segs) == pytest.approx(-math.pi / 2)
    p = course_points(course(*segs), VEHICLE)
    assert p.heading_rad[-1] == pytest.approx(-math.pi / 2)


def test_joints_take_the_lower_limit_and_stops_sit_at_section_ends():
    spec = course(straight("a", 10.0, v_max_mps=8.0, stop_s=12.0), straight("b", 10.0, v_max_mps=3.0),
                  straight("c", 10.0, v_max_mps=8.0, rolling_resistance=0.035))
    p = course_points(spec, VEHICLE)
    joints = np.flatnonzero(np.isin(p.s_m, [10.0, 20.0]))
    np.testing.assert_array_equal(p.v_max_mps[joints], [3.0, 3.0])
    assert p.stop_s[joints[0]] == 12.0 and p.stop_s.sum() == 12.0
    assert p.rolling_resistance[joints[1]] == 0.035  # a joint has the ground of the section it starts


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        (course(arc("a", 0.5, 90.0)), "curvature"),
        (course(straight("a", 10.0, stop_s=5.0)), "last segment"),
        (course(straight("a", -1.0)), "length_m"),
        (course(straight("a", 10.0, grade_rad=0.5)), "grade"),
        (course(straight("a", 10.0, rolling_resistance=0.12), sustained_power_max_w=5_000.0), "budget"),
        (course(), "no segments"),
    ],
)
def test_bad_specs_raise_naming_the_problem(spec, message):
    with pytest.raises(ValueError, match=message):
        course_points(spec, VEHICLE)
