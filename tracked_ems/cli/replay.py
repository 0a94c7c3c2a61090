"""``tracked-ems replay BAG [--remap FROM:=TO ...] --json OUT [--compare]``: the planner,
predictor and EMS nodes, headless, on a bag's recorded inputs (tracked_ems.replay); writes
the setpoints they would have sent and the metrics, and with ``--compare`` the difference
to the setpoints recorded in the bag (a bag without any says there was nothing to compare).
BAG is a rosbag2 bag, MCAP or sqlite3, split or not, or one ``.mcap`` / ``.db3`` file;
``--remap /odom:=/vehicle/odom`` reads the bag's /odom as our /vehicle/odom.

Exit status: 0 done (setpoints equal within tolerance with --compare, or nothing recorded
to compare); 1 --compare found
differences, NaN or inf included (listed on stderr); 2 bad input, a message whose CDR does
not decode included (one line on stderr naming the bag, topic and time; no JSON); 3 the
bag is truncated or damaged (cut, a chunk CRC that fails, records that do not add up to
the summary): what could be read was replayed and written, the line says how much.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from tracked_ems.cli.options import add_remap_option, remaps_from_args
from tracked_ems.errors import InputError

EXIT_DIFFERENT = 1
EXIT_TRUNCATED = 3


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser("replay", help="replay a recorded rosbag2 bag offline through the EMS graph")
    parser.add_argument("bag", help="bag folder (metadata.yaml + .mcap or .db3 files) or one .mcap or .db3 file")
    add_remap_option(parser)
    parser.add_argument("--json", required=True, help="output JSON: setpoints, metrics, comparison")
    parser.add_argument(
        "--compare", action="store_true", help="diff against the setpoints recorded in the bag"
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NODE:PARAM:=VALUE",
        help="node parameter for the replay, e.g. ems:mpc.horizon_steps:=4 (repeatable)",
    )
    parser.add_argument("--tol-speed-rpm", type=float, default=None, help="compare tolerance, engine speed")
    parser.add_argument(
        "--tol-torque-nm", type=float, default=None, help="compare tolerance, generator torque"
    )
    parser.add_argument("--tol-power-w", type=float, default=None, help="compare tolerance, genset power")
    parser.set_defaults(func=run)


def ros_args_from_sets(sets: list[str]) -> list[str]:
    """``ems:mpc.horizon_steps:=4`` -> ``-p ems:mpc.horizon_steps:=4``; a malformed one is a ValueError."""
    out: list[str] = []
    for item in sets:
        node, sep, assignment = item.partition(":")
        if not node or not sep or ":=" not in assignment or assignment.startswith(":="):
            raise InputError(f"--set {item!r}: expected NODE:PARAM:=VALUE")
        out += ["-p", item]
    return out


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from tracked_ems.cli.common import write_json
    from tracked_ems.replay.compare import Tolerance, describe_comparison
    from tracked_ems.replay.offline import NOTHING_TO_COMPARE, replay_bag

    tolerance = Tolerance()
    for name, value in (("engine_speed_rpm", args.tol_speed_rpm), ("generator_torque_nm", args.tol_torque_nm),
                        ("genset_power_w", args.tol_power_w)):  # fmt: skip
        if value is not None:
            tolerance = replace(tolerance, **{name: value})
    result = replay_bag(args.bag, ros_args=ros_args_from_sets(args.set), compare=args.compare, tolerance=tolerance,
                        remap=remaps_from_args(args.remap))  # fmt: skip
    write_json(args.json, result.to_json())
    m = result.metrics()
    modes = ", ".join(f"{k} {v}" for k, v in m["modes"].items()) or "none"
    rtf = result.bag_span_s / result.loop_wall_s if result.loop_wall_s > 0 else float("inf")
    print(f"{args.bag}: {m['steps']} setpoints over {result.bag_span_s:.1f} s of bag ({modes}), "
          f"replayed at {rtf:.0f}x real time, wall {result.wall_s:.2f} s")  # fmt: skip
    for name, ours in result.unused_remap.items():
        print(f"note: --remap {name}:={ours} unused, the bag has no {name}")
    code = 0
    if result.comparison is not None and result.comparison["status"] == NOTHING_TO_COMPARE:
        print(f"{NOTHING_TO_COMPARE}: the bag holds no setpoints")
    elif result.comparison is not None:
        lines = describe_comparison(result.comparison)
        same = result.comparison["equal_within_tolerance"]
        print("\n".join(lines), file=sys.stdout if same else sys.stderr)
        code = 0 if same else EXIT_DIFFERENT
    if result.truncation:
        print(f"tracked-ems replay: {result.truncation}", file=sys.stderr)
        code = EXIT_TRUNCATED
    return code
