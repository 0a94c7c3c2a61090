"""``tracked-ems evaluate``: every strategy on each scenario, scored exactly against global DP."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from tracked_ems.cli.options import add_remap_option, remaps_from_args

FIG12_STRATEGIES = ("rule", "mpc_cnn_lstm", "global_dp")


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "evaluate", help="Table III-style comparison of all strategies vs global DP"
    )
    parser.add_argument(
        "--scenario",
        nargs="+",
        default=["proving_ground", "stop_and_go"],
        help="scenario CSVs, bags (each its recorded drive) or bundled names (default: both bundled scenarios)",
    )
    add_remap_option(parser, "a bag scenario's")
    parser.add_argument("--json", required=True, help="output JSON")
    parser.add_argument("--plots", default=None, help="folder for the PNG figures")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--horizon-sweep", nargs="+", type=int, default=None, metavar="S",
                        help="also run MPC at these horizons (s) with --sweep-predictors")
    parser.add_argument("--sweep-predictors", nargs="+", default=["persistence", "cnn_lstm", "oracle"])
    parser.set_defaults(func=run)


def format_table(name: str, table: dict[str, dict[str, Any]]) -> str:
    head = (
        f"{'strategy':<18}{'fuel g':>9}{'equiv g':>9}{'SOC end':>9}{'SOC range':>16}"
        f"{'vs rule %':>10}{'gap DP %':>10}{'closed %':>10}"
    )
    lines = [f"scenario {name}", head, "-" * len(head)]
    for strategy, row in table.items():
        lines.append(
            f"{strategy:<18}{row['fuel_g']:>9.1f}{row['fuel_equiv_g']:>9.1f}{row['soc_final']:>9.4f}"
            f"{row['soc_min']:>8.4f}-{row['soc_max']:.4f}{row['improvement_vs_rule_pct']:>10.2f}"
            f"{row['gap_to_dp_exact_pct']:>10.2f}{row['gap_closed_pct']:>10.1f}"
        )
    return "\n".join(lines)


def format_sweep(sweep: dict[str, dict[int, dict[str, float]]]) -> str:
    horizons = sorted({h for rows in sweep.values() for h in rows})
    lines = ["horizon sweep: share of the rule->DP gap closed % (gap to DP %)",
             f"{'predictor':<14}" + "".join(f"{str(h) + ' s':>16}" for h in horizons)]
    for predictor, rows in sweep.items():
        cells = "".join(f"{rows[h]['gap_closed_pct']:>8.1f} ({rows[h]['gap_to_dp_exact_pct']:.2f})" for h in horizons)
        lines.append(f"{predictor:<14}{cells}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from tracked_ems.cli.common import write_json
    from tracked_ems.experiments.strategy_eval import horizon_sweep, score_scenario
    from tracked_ems.model.powertrain import load_powertrain
    from tracked_ems.replay.inputs import load_scenario_spec
    from tracked_ems.report.plots import plot_operating_points, plot_soc

    started = time.perf_counter()
    powertrain = load_powertrain()
    remap = remaps_from_args(args.remap)
    loaded = [load_scenario_spec(spec, remap) for spec in args.scenario]  # fail fast on a bad file
    payload: dict[str, Any] = {
        "scenarios": {},
        "notes": {
            "gap_to_dp_exact_pct": "vs global DP re-solved to the run's own final SOC",
            "gap_closed_pct": "(excess_rule - excess) / excess_rule, excess = fuel - DP(SOC_final)",
            "fuel_equiv_g": "fuel + charge_value_g_per_soc * (SOC_initial - SOC_final)",
            "ecms": "equivalence factor tuned per scenario for SOC_final = SOC_initial",
        },
    }
    for scenario, from_bag in loaded:

        def progress(message: str, name: str = scenario.name) -> None:
            print(f"[{name}] {message}", file=sys.stderr)

        score = score_scenario(
            scenario,
            powertrain,
            seed=args.seed,
            progress=progress,
            plan_steps=max(args.horizon_sweep or [0]),
        )
        table = score.table()
        payload["scenarios"][scenario.name] = {
            "duration_s": score.drive.duration_s,
            "distance_m": score.drive.distance_m,
            "strategies": table,
            **({"derived_from_bag": from_bag} if from_bag else {}),
        }
        print(format_table(scenario.name, table))
        if args.horizon_sweep:
            sweep = horizon_sweep(score, powertrain, args.horizon_sweep, args.sweep_predictors, progress)
            payload["scenarios"][scenario.name]["horizon_sweep"] = sweep
            print(format_sweep(sweep))
        if args.plots:
            folder = Path(args.plots)
            plot_soc(score.runs, scenario.name, folder / f"{scenario.name}_soc.png")
            chosen = {k: v for k, v in score.runs.items() if k in FIG12_STRATEGIES}
            plot_operating_points(
                chosen, powertrain, scenario.name, folder / f"{scenario.name}_operating_points.png"
            )
    payload["wall_s"] = time.perf_counter() - started
    write_json(args.json, payload)
    return 0
