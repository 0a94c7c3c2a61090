"""``tracked-ems make-scenarios``: regenerate the bundled course CSVs (deterministic, byte for byte)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "make-scenarios", help="regenerate the bundled scenarios (tracked_ems/data/scenarios) from sim/course.py")
    parser.add_argument("--out", type=Path, default=None,
                        help="folder to write <name>.csv into (default: the package's data/scenarios)")
    parser.add_argument("--table", action="store_true", help="also print each course's section table (Markdown)")
    parser.set_defaults(func=run)


def _markdown_table(rows: list[dict[str, float | str]]) -> str:
    lines = ["| section | kind | start m | length m | R m | turn deg | grade rad | f | zone m/s | v_max m/s | stop s |",
             "|---|---|---:|---:|---:|---:|---|---:|---:|---:|---:|"]
    for r in rows:
        radius = float(r["radius_m"])
        g0, g1 = float(r["grade_start_rad"]), float(r["grade_end_rad"])
        grade = f"{g0:.3f}" if g0 == g1 else f"{g0:.3f} → {g1:.3f}"
        lines.append(
            f"| {r['name']} | {r['kind']} | {float(r['s_start_m']):.0f} | {float(r['length_m']):.1f} | "
            f"{'' if math.isinf(radius) else f'{radius:g}'} | {float(r['turn_deg']):+.0f} | {grade} | "
            f"{float(r['rolling_resistance']):.3f} | {float(r['zone_v_max_mps']):.1f} | "
            f"{float(r['v_max_min_mps']):.1f} | {float(r['stop_s']):.0f} |")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from tracked_ems.model.params import load_powertrain_params
    from tracked_ems.sim.course import nominal_duration_s, segment_table, write_bundled_scenarios
    from tracked_ems.sim.scenario import BUNDLED_SCENARIOS, bundled_scenario_path

    vehicle = load_powertrain_params().vehicle
    out = args.out if args.out is not None else bundled_scenario_path(BUNDLED_SCENARIOS[0]).parent
    for path, spec, points in write_bundled_scenarios(out, vehicle):
        n_stops = int((points.stop_s > 0).sum())
        print(f"{path}: {points.n_points} points, {points.length_m:.0f} m, {n_stops} stops "
              f"({points.stop_s.sum():.0f} s dwell), at the speed limits {nominal_duration_s(points) / 60:.1f} min")
        if args.table:
            print(f"\n{spec.description}\n\n{_markdown_table(segment_table(spec, points))}\n")
    return 0
