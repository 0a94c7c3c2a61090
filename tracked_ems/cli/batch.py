"""``tracked-ems batch``: every (bag or scenario) x setting as one task on Ray.

``--mode replay`` replays each bag through the EMS graph as ``tracked-ems replay`` does (a row
with its setpoints and modes); ``--mode evaluate`` scores every strategy against global DP on
each input's drive as ``tracked-ems evaluate`` does (a row per strategy). ``--sweep
ems:mpc.horizon_steps=3,5,8`` (repeatable) runs every combination. Ray runs embedded on this
machine by default; ``--address HOST:PORT`` joins a cluster started by ``ray start --head``. The
rows are saved to ``--json`` (and ``--csv``) after each task; ``--resume`` skips the tasks
that have a row there (done, or failed for a reason of their own; a task whose worker died runs
again). Exit status: 0 every task done, 1 some failed (their rows say why), 2 bad
arguments.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from tracked_ems.cli.options import add_remap_option, remaps_from_args


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser("batch", help="many replay or evaluate tasks (bags or scenarios x settings) on Ray")
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--bags", nargs="+", metavar="GLOB|DIR", help="bags: a bag, a folder of bags or a glob")
    source.add_argument("--scenario", nargs="+", metavar="FILE|BAG", help="scenario CSVs, bundled names or bags")
    parser.add_argument("--mode", choices=("replay", "evaluate"), default="replay",
                        help="replay: the EMS graph on each bag; evaluate: every strategy vs global DP")
    parser.add_argument("--sweep", action="append", default=[], metavar="NODE:PARAM=V1,V2,...",
                        help="node parameter values to run every input at (repeatable: every combination)")
    add_remap_option(parser, "each bag's")
    parser.add_argument("--workers", type=int, default=None, help="tasks at once (default: all CPUs)")
    parser.add_argument("--address", default=None, help="join this Ray cluster (ray start --head prints it)")
    parser.add_argument("--resume", action="store_true", help="skip the tasks already done in --json")
    parser.add_argument("--seed", type=int, default=0, help="evaluate: seed of the drive's disturbances")
    parser.add_argument("--json", required=True, help="output JSON (rows[])")
    parser.add_argument("--csv", default=None, help="output CSV, the same rows")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from tracked_ems.batch.results import done_rows, pending, save, summary_table
    from tracked_ems.batch.runner import RayRunner
    from tracked_ems.batch.tasks import FAILED, TaskResult, expand_bags, parse_sweeps, tasks_for

    started = time.perf_counter()
    inputs = expand_bags(args.bags) if args.bags else list(dict.fromkeys(args.scenario))
    settings = parse_sweeps(args.sweep)
    tasks = tasks_for(args.mode, inputs, settings, remaps_from_args(args.remap), args.seed)
    kept = done_rows(args.json) if args.resume else []
    todo = pending(tasks, kept)
    rows = list(kept)
    meta: dict[str, Any] = {"mode": args.mode, "inputs": inputs, "settings": [s.label for s in settings],
                            "tasks": len(tasks), "resumed_rows": len(kept), "address": args.address}
    print(f"batch: {len(tasks)} tasks ({len(inputs)} inputs x {len(settings)} settings, {args.mode}), "
          f"{len(tasks) - len(todo)} already done", file=sys.stderr)
    if todo:
        with RayRunner(args.workers, args.address) as runner:
            meta["workers"], meta["ray_nodes"] = runner.workers, runner.nodes
            with tqdm(total=len(todo), unit="task", file=sys.stderr, dynamic_ncols=True) as bar:

                def finished(result: TaskResult) -> None:
                    rows.extend(result.rows)
                    meta["wall_s"] = time.perf_counter() - started
                    save(args.json, args.csv, rows, meta)
                    bar.set_postfix_str(result.task.input[-40:], refresh=False)
                    bar.update(1)

                runner.run(todo, finished)
    meta["wall_s"] = time.perf_counter() - started
    save(args.json, args.csv, rows, meta)
    print(summary_table(rows))
    return 1 if any(r["status"] == FAILED for r in rows) else 0
