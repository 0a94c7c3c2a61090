"""The project's own test courses, built from geometric primitives into path-scenario points.

A course is a list of sections (:class:`Segment`): a straight, a circular arc or a clothoid
(curvature linear in arc length), each with the ground under it (grade, rolling resistance),
a speed limit and an optional stop at its end. Sections join tangentially, so the heading is
continuous and the curvature is piecewise constant (piecewise linear with clothoids).
:func:`course_points` samples the sections at about ``point_spacing_m`` (finer in tight
turns, so no point turns more than ``max_turn_per_point_rad``) and writes each point's grade,
rolling resistance, speed limit and dwell time. The speed limit is the section's limit,
lowered to what the vehicle can hold with ``sustained_power_max_w`` at the DC bus (eq. 13 at
constant speed, grade, ground and curvature): climbs, soft ground and tight turns on it are
limited to speeds the genset (plus a little battery) can sustain.

Everything is deterministic (no random numbers): ``tracked-ems make-scenarios`` rebuilds the
bundled CSVs byte for byte.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from tracked_ems.errors import InputError
from tracked_ems.model.params import VehicleParams
from tracked_ems.model.vehicle import demand_power_w

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

CURVATURE_MAX_1PM = 1.0  # tightest turn a course may ask for: R = 1 m (a near-pivot turn)
GRADE_MAX_RAD = 0.3
CSV_COLUMNS = ("x_m", "y_m", "grade_rad", "rolling_resistance", "v_max_mps", "stop_s")
# Decimals written per column: 10 um positions keep three-point curvature exact to ~1e-4 at R = 1 m.
_CSV_DECIMALS = (5, 5, 5, 3, 2, 1)
# Gauss-Legendre nodes per point interval for the position integral: the heading is a quadratic
# in arc length and turns <= 0.2 rad per interval, so 8 nodes are exact to rounding.
_GAUSS_NODES = 8
# Bisection iterations for the sustainable speed (interval 0 .. 100 m/s: 2^-50 resolution).
_BISECTION_STEPS = 50
_SPEED_SEARCH_MAX_MPS = 100.0
# Speed limits are written rounded down to this step, so the CSV reads as round numbers.
_SPEED_STEP_MPS = 0.1

# Grounds of the proving ground (rolling resistance coefficients f).
ROAD = 0.035  # hard road, asphalt / concrete
GRAVEL = 0.06  # compacted gravel track (the vehicle's default f)
SAND = 0.10  # loose sand
MUD = 0.12  # soft, wet ground


@dataclass(frozen=True)
class Segment:
    """One section of a course: geometry, ground, speed limit and an optional stop at its end.

    ``curvature_1pm`` is signed (+ = left turn) at the start; ``curvature_end_1pm`` None keeps
    it constant (straight or arc), a value makes the section a clothoid. ``grade_end_rad`` None
    keeps the grade constant, a value ramps it linearly (a vertical curve). ``stop_s`` is the
    dwell time of a stop at the section's end point (0: no stop).
    """

    name: str
    length_m: float
    curvature_1pm: float = 0.0
    curvature_end_1pm: float | None = None
    grade_rad: float = 0.0
    grade_end_rad: float | None = None
    rolling_resistance: float = GRAVEL
    v_max_mps: float = 8.0
    stop_s: float = 0.0

    @property
    def kappa_end_1pm(self) -> float:
        return self.curvature_1pm if self.curvature_end_1pm is None else self.curvature_end_1pm

    @property
    def grade_end(self) -> float:
        return self.grade_rad if self.grade_end_rad is None else self.grade_end_rad

    @property
    def kind(self) -> str:
        if self.curvature_end_1pm is not None and self.curvature_end_1pm != self.curvature_1pm:
            return "clothoid"
        return "straight" if self.curvature_1pm == 0.0 else "arc"

    @property
    def turn_rad(self) -> float:
        """Heading change over the section (+ = left)."""
        return 0.5 * (self.curvature_1pm + self.kappa_end_1pm) * self.length_m

    def validate(self, where: str) -> None:
        if not (math.isfinite(self.length_m) and self.length_m > 0.0):
            raise InputError(f"{where}: length_m must be > 0, got {self.length_m!r}")
        for label, kappa in (("curvature_1pm", self.curvature_1pm), ("curvature_end_1pm", self.kappa_end_1pm)):
            if not (math.isfinite(kappa) and abs(kappa) <= CURVATURE_MAX_1PM):
                raise InputError(f"{where}: |{label}| must be <= {CURVATURE_MAX_1PM} 1/m, got {kappa!r}")
        for label, grade in (("grade_rad", self.grade_rad), ("grade_end_rad", self.grade_end)):
            if not (math.isfinite(grade) and abs(grade) <= GRADE_MAX_RAD):
                raise InputError(f"{where}: |{label}| must be <= {GRADE_MAX_RAD} rad, got {grade!r}")
        if not (0.0 <= self.rolling_resistance <= 1.0):
            raise InputError(f"{where}: rolling_resistance must be in [0, 1], got {self.rolling_resistance!r}")
        if not (math.isfinite(self.v_max_mps) and self.v_max_mps > 0.0):
            raise InputError(f"{where}: v_max_mps must be > 0, got {self.v_max_mps!r}")
        if not (math.isfinite(self.stop_s) and self.stop_s >= 0.0):
            raise InputError(f"{where}: stop_s must be >= 0, got {self.stop_s!r}")


def straight(name: str, length_m: float, **ground: float) -> Segment:
    """A straight section."""
    return Segment(name, length_m, **ground)


def arc(name: str, radius_m: float, turn_deg: float, **ground: float) -> Segment:
    """A circular arc of ``radius_m`` turning ``turn_deg`` (+ = left, - = right)."""
    if not (math.isfinite(radius_m) and radius_m > 0.0) or turn_deg == 0.0:
        raise InputError(f"arc {name}: needs radius_m > 0 and a non-zero turn, got {radius_m!r}, {turn_deg!r}")
    kappa = math.copysign(1.0 / radius_m, turn_deg)
    return Segment(name, radius_m * math.radians(abs(turn_deg)), kappa, **ground)


def curve(name: str, radius_m: float, turn_deg: float, transition_m: float, **ground: float) -> list[Segment]:
    """A road curve: clothoid in (0 -> 1/R over ``transition_m``), arc, clothoid out; total turn ``turn_deg``."""
    kappa = math.copysign(1.0 / radius_m, turn_deg)
    arc_turn_rad = math.radians(abs(turn_deg)) - transition_m / radius_m  # each clothoid turns L / (2 R)
    if arc_turn_rad <= 0.0:
        raise InputError(f"curve {name}: transitions of {transition_m} m turn more than {turn_deg} deg at R {radius_m}")
    return [
        Segment(f"{name}_in", transition_m, 0.0, kappa, **ground),
        Segment(f"{name}", radius_m * arc_turn_rad, kappa, **ground),
        Segment(f"{name}_out", transition_m, kappa, 0.0, **ground),
    ]


def stops(name: str, lengths_m: Sequence[float], dwells_s: Sequence[float], **ground: float) -> list[Segment]:
    """Straight stop-and-go stretch: sections of ``lengths_m``, each ending at a stop of ``dwells_s``."""
    if len(lengths_m) != len(dwells_s):
        raise InputError(f"stops {name}: {len(lengths_m)} lengths but {len(dwells_s)} dwell times")
    return [Segment(f"{name}_{i + 1}", length, stop_s=dwell, **ground)
            for i, (length, dwell) in enumerate(zip(lengths_m, dwells_s))]


def ramp(name: str, length_m: float, grade_from_rad: float, grade_to_rad: float, **ground: float) -> Segment:
    """A straight vertical curve: the grade changes linearly from one value to the other."""
    return Segment(name, length_m, grade_rad=grade_from_rad, grade_end_rad=grade_to_rad, **ground)


@dataclass(frozen=True)
class CourseSpec:
    """A course: its sections in driving order and how to sample them."""

    name: str
    description: str
    segments: tuple[Segment, ...]
    sustained_power_max_w: float = 70_000.0  # DC-bus power a speed limit may need at constant speed
    point_spacing_m: float = 2.0
    max_turn_per_point_rad: float = 0.2
    min_speed_limit_mps: float = 1.0  # a section the budget cannot hold at this speed is an error


@dataclass(frozen=True)
class CoursePoints:
    """The sampled course: per point arc length, position, the intended curvature and the CSV columns.

    ``segment_index[i]`` is the section that starts at (or contains) point ``i``; a point where two
    sections meet belongs to the later one, except the last point. ``curvature_1pm`` is the
    intended (exact) curvature there; ``v_max_mps`` is already lowered to the sustainable speed.
    """

    name: str
    s_m: FloatArray
    x_m: FloatArray
    y_m: FloatArray
    heading_rad: FloatArray
    curvature_1pm: FloatArray
    grade_rad: FloatArray
    rolling_resistance: FloatArray
    v_max_mps: FloatArray
    stop_s: FloatArray
    segment_index: IntArray

    @property
    def length_m(self) -> float:
        return float(self.s_m[-1])

    @property
    def n_points(self) -> int:
        return int(self.s_m.size)


def sustainable_speed_mps(grade_rad: FloatArray, rolling_resistance: FloatArray, curvature_1pm: FloatArray,
                          power_w: float, vehicle: VehicleParams) -> FloatArray:
    """Highest constant speed whose eq. (13) DC-bus demand (yaw rate v kappa, a = 0) is <= ``power_w``.

    Demand grows with speed wherever driving costs power; where it never reaches ``power_w``
    (steep descents) the result is the search bound, 100 m/s.
    """
    grade, rolling, kappa = np.broadcast_arrays(np.asarray(grade_rad, dtype=np.float64),
                                                np.asarray(rolling_resistance, dtype=np.float64),
                                                np.asarray(curvature_1pm, dtype=np.float64))
    lo = np.zeros(grade.shape)
    hi = np.full(grade.shape, _SPEED_SEARCH_MAX_MPS)
    for _ in range(_BISECTION_STEPS):
        mid = 0.5 * (lo + hi)
        ok = demand_power_w(mid, 0.0, grade, mid * kappa, rolling, vehicle) <= power_w
        lo = np.where(ok, mid, lo)
        hi = np.where(ok, hi, mid)
    return lo


def _segment_samples(segment: Segment, spacing_m: float, max_turn_rad: float) -> FloatArray:
    """Local arc lengths 0 .. L of the points on a section: equal steps no longer than allowed."""
    kappa_abs = max(abs(segment.curvature_1pm), abs(segment.kappa_end_1pm))
    step = spacing_m if kappa_abs == 0.0 else min(spacing_m, max_turn_rad / kappa_abs)
    n = max(1, math.ceil(segment.length_m / step - 1e-9))
    return np.linspace(0.0, segment.length_m, n + 1)


def _heading_rad(segment: Segment, heading0_rad: float, u_m: FloatArray) -> FloatArray:
    dk = (segment.kappa_end_1pm - segment.curvature_1pm) / segment.length_m
    return np.asarray(heading0_rad + segment.curvature_1pm * u_m + 0.5 * dk * u_m**2, dtype=np.float64)


def _positions(segment: Segment, x0_m: float, y0_m: float, heading0_rad: float,
               u_m: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Positions at local arc lengths ``u_m``: cos/sin of the heading integrated by Gauss-Legendre per interval."""
    nodes, weights = np.polynomial.legendre.leggauss(_GAUSS_NODES)
    half = 0.5 * np.diff(u_m)
    uu = (u_m[:-1] + half)[:, None] + half[:, None] * nodes[None, :]
    theta = _heading_rad(segment, heading0_rad, uu)
    dx = half * (np.cos(theta) @ weights)
    dy = half * (np.sin(theta) @ weights)
    x = x0_m + np.concatenate(([0.0], np.cumsum(dx)))
    y = y0_m + np.concatenate(([0.0], np.cumsum(dy)))
    return np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)


def course_points(spec: CourseSpec, vehicle: VehicleParams) -> CoursePoints:
    """Sample a course into path points with grade, rolling resistance, speed limit and stops."""
    if not spec.segments:
        raise InputError(f"course {spec.name}: has no segments")
    for i, segment in enumerate(spec.segments):
        segment.validate(f"course {spec.name}, segment {i} ({segment.name})")
    if spec.segments[-1].stop_s != 0.0:
        raise InputError(f"course {spec.name}: the last segment ends the course; give it stop_s=0")
    last = len(spec.segments) - 1
    s_parts, x_parts, y_parts, th_parts = [], [], [], []
    # Where each point lies when reached from behind (left) and when left forwards (right):
    # (section, fraction of its length). They differ only where two sections meet.
    left_seg, left_frac, right_seg, right_frac, stop_parts = [], [], [], [], []
    s0, x0, y0, th0 = 0.0, 0.0, 0.0, 0.0
    for i, segment in enumerate(spec.segments):
        u = _segment_samples(segment, spec.point_spacing_m, spec.max_turn_per_point_rad)
        x, y = _positions(segment, x0, y0, th0, u)
        theta = _heading_rad(segment, th0, u)
        first = 0 if i == 0 else 1  # a section's start point is the previous section's end point
        frac = u[first:] / segment.length_m
        n = frac.size
        s_parts.append(s0 + u[first:])
        x_parts.append(x[first:])
        y_parts.append(y[first:])
        th_parts.append(theta[first:])
        left_seg.append(np.full(n, i, dtype=np.intp))
        left_frac.append(frac)
        nxt = np.full(n, i, dtype=np.intp)
        nxt_frac = frac.copy()
        if i < last:
            nxt[-1], nxt_frac[-1] = i + 1, 0.0
        right_seg.append(nxt)
        right_frac.append(nxt_frac)
        stop = np.zeros(n)
        stop[-1] = segment.stop_s
        stop_parts.append(stop)
        s0, x0, y0, th0 = s0 + segment.length_m, float(x[-1]), float(y[-1]), float(theta[-1])

    def along(start: list[float], end: list[float], seg: IntArray, frac: FloatArray) -> FloatArray:
        a, b = np.asarray(start)[seg], np.asarray(end)[seg]
        return np.asarray(a + (b - a) * frac, dtype=np.float64)

    segs = spec.segments
    kappa = ([g.curvature_1pm for g in segs], [g.kappa_end_1pm for g in segs])
    grade = ([g.grade_rad for g in segs], [g.grade_end for g in segs])
    rolling = ([g.rolling_resistance for g in segs],) * 2
    zone = ([g.v_max_mps for g in segs],) * 2

    def limit(seg: IntArray, frac: FloatArray) -> FloatArray:
        v_hold = sustainable_speed_mps(along(*grade, seg, frac), along(*rolling, seg, frac),
                                       along(*kappa, seg, frac), spec.sustained_power_max_w, vehicle)
        return np.minimum(along(*zone, seg, frac), v_hold)

    seg_l, frac_l = np.concatenate(left_seg), np.concatenate(left_frac)
    seg_r, frac_r = np.concatenate(right_seg), np.concatenate(right_frac)
    # A point where sections meet must satisfy both: the lower limit of the two sides.
    v_max = np.minimum(limit(seg_l, frac_l), limit(seg_r, frac_r))
    v_max = np.floor(v_max / _SPEED_STEP_MPS + 1e-9) * _SPEED_STEP_MPS
    slow = v_max < spec.min_speed_limit_mps
    if slow.any():
        bad = spec.segments[int(seg_r[int(np.argmax(slow))])]
        raise InputError(f"course {spec.name}, segment {bad.name}: speed limit {float(v_max[slow][0]):.1f} m/s "
                         f"< {spec.min_speed_limit_mps} m/s (the {spec.sustained_power_max_w / 1e3:.0f} kW "
                         "budget cannot hold more there)")
    return CoursePoints(
        name=spec.name, s_m=np.concatenate(s_parts), x_m=np.concatenate(x_parts), y_m=np.concatenate(y_parts),
        heading_rad=np.concatenate(th_parts), curvature_1pm=along(*kappa, seg_r, frac_r),
        grade_rad=along(*grade, seg_r, frac_r), rolling_resistance=along(*rolling, seg_r, frac_r),
        v_max_mps=v_max, stop_s=np.concatenate(stop_parts), segment_index=seg_r)


def nominal_duration_s(points: CoursePoints, a_lat_max_mps2: float | None = None) -> float:
    """Driving time at the point speed limits (linear between points) plus the dwell times.

    With ``a_lat_max_mps2`` the curve limit sqrt(a_lat / |kappa|) of eq. (1) also applies. A
    lower bound of the real time: accelerating and braking at the stops and zones add to it.
    """
    v = points.v_max_mps
    if a_lat_max_mps2 is not None:
        with np.errstate(divide="ignore"):
            v = np.minimum(v, np.sqrt(a_lat_max_mps2 / np.abs(points.curvature_1pm)))
    ds = np.diff(points.s_m)
    return float(np.sum(2.0 * ds / (v[:-1] + v[1:])) + np.sum(points.stop_s))


def _fmt(value: float, decimals: int) -> str:
    return f"{round(float(value), decimals) + 0.0:.{decimals}f}"  # + 0.0 turns -0.0 into 0.0


def course_csv_text(points: CoursePoints) -> str:
    """The path-scenario CSV of a sampled course (columns ``CSV_COLUMNS``)."""
    columns = (points.x_m, points.y_m, points.grade_rad, points.rolling_resistance, points.v_max_mps,
               points.stop_s)
    lines = [",".join(CSV_COLUMNS)]
    for i in range(points.n_points):
        lines.append(",".join(_fmt(col[i], d) for col, d in zip(columns, _CSV_DECIMALS)))
    return "\n".join(lines) + "\n"


def segment_table(spec: CourseSpec, points: CoursePoints) -> list[dict[str, float | str]]:
    """One row per section: what it is and the limits that came out on its points."""
    rows: list[dict[str, float | str]] = []
    s_start = 0.0
    for segment in spec.segments:
        s_end = s_start + segment.length_m
        on = (points.s_m > s_start + 1e-9) & (points.s_m < s_end - 1e-9)  # inside: no neighbour's limits
        if not on.any():
            on = (points.s_m >= s_start - 1e-9) & (points.s_m <= s_end + 1e-9)
        kappa = max(abs(segment.curvature_1pm), abs(segment.kappa_end_1pm))
        rows.append({
            "name": segment.name,
            "kind": segment.kind,
            "s_start_m": s_start,
            "length_m": segment.length_m,
            "radius_m": math.inf if kappa == 0.0 else 1.0 / kappa,
            "turn_deg": math.degrees(segment.turn_rad),
            "grade_start_rad": segment.grade_rad,
            "grade_end_rad": segment.grade_end,
            "rolling_resistance": segment.rolling_resistance,
            "zone_v_max_mps": segment.v_max_mps,
            "v_max_min_mps": float(np.min(points.v_max_mps[on])),
            "stop_s": segment.stop_s,
        })
        s_start += segment.length_m
    return rows


# --- the bundled courses ----------------------------------------------------------------------


def proving_ground() -> CourseSpec:
    """The default scenario: an open 6.8 km proving-ground course, ~23 min for this vehicle.

    Four east-west rows joined by north-going links, so the course never crosses itself.
    """
    road, gravel, sand, mud = ({"rolling_resistance": f} for f in (ROAD, GRAVEL, SAND, MUD))
    segments: list[Segment] = [
        # row 1, eastbound: start, camp speed zone, the steep hill
        straight("start_straight", 300.0, **road),
        straight("camp_zone", 250.0, v_max_mps=4.0, **road),
        straight("gravel_straight", 200.0, v_max_mps=7.0, **gravel),
        ramp("climb_in", 40.0, 0.0, 0.12, **gravel),
        straight("steep_climb", 220.0, grade_rad=0.12, **gravel),
        ramp("climb_out", 40.0, 0.12, 0.0, **gravel),
        straight("crest", 60.0, v_max_mps=5.0, **gravel),
        ramp("descent_in", 40.0, 0.0, -0.10, v_max_mps=5.0, **gravel),
        straight("steep_descent", 255.0, grade_rad=-0.10, v_max_mps=5.0, **gravel),
        ramp("descent_out", 40.0, -0.10, 0.0, v_max_mps=5.0, **gravel),
        straight("hill_runout", 100.0, v_max_mps=7.0, **gravel),
        *curve("east_curve", 40.0, 90.0, 15.0, v_max_mps=7.0, **gravel),
        # link 1, northbound: sand bends and mud
        straight("sand_entry", 100.0, **sand),
        arc("sand_bend_1", 30.0, 45.0, **sand),
        arc("sand_bend_2", 30.0, -90.0, **sand),
        arc("sand_bend_3", 30.0, 45.0, **sand),
        straight("mud_stretch", 250.0, **mud),
        straight("mud_exit", 60.0, v_max_mps=4.0, **gravel),
        arc("checkpoint_turn", 10.0, 90.0, v_max_mps=4.0, **gravel),
        # row 2, westbound: stop-and-go checkpoint lane, moderate hill on road
        *stops("checkpoint", [80.0, 120.0, 60.0, 150.0, 90.0, 110.0], [20.0, 45.0, 10.0, 30.0, 60.0, 15.0],
               v_max_mps=6.0, **road),
        straight("hill_approach", 150.0, **road),
        ramp("hill_in", 30.0, 0.0, 0.06, **road),
        straight("hill_climb", 280.0, grade_rad=0.06, **road),
        ramp("hill_crest", 60.0, 0.06, -0.08, **road),
        straight("hill_descent", 220.0, grade_rad=-0.08, v_max_mps=6.0, **road),
        ramp("hill_out", 30.0, -0.08, 0.0, v_max_mps=6.0, **road),
        straight("west_runout", 100.0, **road),
        *curve("west_curve", 50.0, -90.0, 20.0, **road),
        # link 2, northbound: pivot turns
        straight("pivot_approach", 80.0, v_max_mps=3.0, **gravel),
        arc("pivot_left", 2.0, 90.0, v_max_mps=3.0, **gravel),
        straight("pivot_link", 40.0, v_max_mps=3.0, **gravel),
        arc("pivot_right", 1.5, -90.0, v_max_mps=3.0, **gravel),
        straight("pivot_exit", 150.0, v_max_mps=6.0, **gravel),
        *curve("northwest_curve", 60.0, -90.0, 20.0, **road),
        # row 3, eastbound: the long road straight, slalom, hairpin
        straight("long_straight", 900.0, **gravel),
        straight("slalom_entry", 80.0, v_max_mps=5.0, **gravel),
        arc("slalom_1", 12.0, 60.0, v_max_mps=5.0, **gravel),
        arc("slalom_2", 12.0, -60.0, v_max_mps=5.0, **gravel),
        arc("slalom_3", 12.0, -60.0, v_max_mps=5.0, **gravel),
        arc("slalom_4", 12.0, 60.0, v_max_mps=5.0, **gravel),
        arc("slalom_5", 12.0, 60.0, v_max_mps=5.0, **gravel),
        arc("slalom_6", 12.0, -60.0, v_max_mps=5.0, **gravel),
        straight("slalom_exit", 200.0, **road),
        straight("hairpin_approach", 50.0, v_max_mps=3.0, **gravel),
        arc("hairpin", 3.0, 180.0, v_max_mps=3.0, **gravel),
        arc("hairpin_exit", 15.0, -90.0, v_max_mps=4.0, **gravel),
        # link 3, northbound, and row 4, westbound: wide curve and the home straight
        straight("north_link", 150.0, v_max_mps=6.0, **gravel),
        *curve("wide_curve", 80.0, 90.0, 25.0, **road),
        straight("return_straight", 600.0, **gravel),
        straight("gate_zone", 150.0, v_max_mps=3.0, **road),
        straight("finish_straight", 300.0, **road),
    ]
    return CourseSpec(
        name="proving_ground",
        description="open proving-ground course: road straights, wide and tight turns, pivot turns, "
                    "a steep and a moderate hill, sand and mud, speed zones and a stop-and-go checkpoint",
        segments=tuple(segments),
    )


def stop_and_go() -> CourseSpec:
    """Stop-and-go duty: short hops between stops, low speed zones and tight turns (~13 min).

    Four rows joined by tight U-turns (two 90 deg arcs with a stop between them); every hop is
    50-200 m and ends at a stop of 5-30 s. The general limit is 6 m/s, zones 3-4 m/s.
    """
    road, gravel, soft = ({"rolling_resistance": f, "v_max_mps": 6.0} for f in (ROAD, GRAVEL, 0.08))
    slow_road, slow_gravel = ({"rolling_resistance": f, "v_max_mps": 3.0} for f in (ROAD, GRAVEL))
    turn = {"rolling_resistance": GRAVEL, "v_max_mps": 4.0}
    segments: list[Segment] = [
        # row A, eastbound, road
        straight("a1", 80.0, stop_s=15.0, **road),
        straight("a2", 120.0, stop_s=8.0, **road),
        straight("a3_zone", 60.0, stop_s=25.0, **slow_road),
        straight("a4", 120.0, stop_s=12.0, **road),
        straight("a5", 60.0, **road),
        arc("u1_left", 8.0, 90.0, **turn),
        straight("u1_gate", 40.0, stop_s=10.0, **turn),
        arc("u1_right", 8.0, 90.0, **turn),
        # row B, westbound, gravel with a soft patch
        straight("b1", 100.0, stop_s=20.0, **gravel),
        straight("b2", 50.0, stop_s=5.0, **gravel),
        straight("b3_soft", 150.0, stop_s=15.0, **soft),
        straight("b4", 70.0, stop_s=20.0, **gravel),
        straight("b5", 90.0, **gravel),
        arc("u2_right", 6.0, -90.0, **turn),
        straight("u2_gate", 40.0, stop_s=10.0, **turn),
        arc("u2_left", 6.0, -90.0, **turn),
        # row C, eastbound, road over a ramp: a hill start and a stop on the way down
        ramp("c1_ramp_up", 40.0, 0.0, 0.05, **road),
        straight("c1_uphill", 80.0, grade_rad=0.05, stop_s=20.0, **road),
        ramp("c2_crest", 40.0, 0.05, -0.05, **road),
        straight("c2_downhill", 80.0, grade_rad=-0.05, stop_s=10.0, **road),
        ramp("c2_ramp_down", 40.0, -0.05, 0.0, **road),
        straight("c3_zone", 120.0, stop_s=25.0, **slow_road),
        straight("c4", 100.0, stop_s=6.0, **road),
        straight("c5", 60.0, **road),
        arc("u3_left", 10.0, 90.0, **turn),
        straight("u3_gate", 40.0, stop_s=12.0, **turn),
        arc("u3_right", 10.0, 90.0, **turn),
        # row D, westbound, gravel: a chicane of tight turns, a slow zone, the finish
        straight("d1", 150.0, stop_s=18.0, **gravel),
        arc("d2_chicane_1", 5.0, 45.0, **turn),
        arc("d2_chicane_2", 5.0, -90.0, **turn),
        arc("d2_chicane_3", 5.0, 45.0, **turn),
        straight("d2", 60.0, stop_s=8.0, **gravel),
        straight("d3_zone", 130.0, stop_s=20.0, **slow_gravel),
        straight("d4", 90.0, stop_s=10.0, **gravel),
        straight("d5_finish", 100.0, **gravel),
    ]
    return CourseSpec(
        name="stop_and_go",
        description="stop-and-go duty: 50-200 m hops between stops of 5-30 s, 3-4 m/s zones, "
                    "tight U-turns and a chicane, a hill start",
        segments=tuple(segments),
    )


BUNDLED_COURSES: dict[str, Callable[[], CourseSpec]] = {
    "proving_ground": proving_ground,
    "stop_and_go": stop_and_go,
}


def write_bundled_scenarios(out_dir: Path, vehicle: VehicleParams) -> list[tuple[Path, CourseSpec, CoursePoints]]:
    """Generate every bundled course and write ``<name>.csv`` into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for name, make in BUNDLED_COURSES.items():
        spec = make()
        points = course_points(spec, vehicle)
        path = out_dir / f"{name}.csv"
        path.write_text(course_csv_text(points))
        written.append((path, spec, points))
    return written
