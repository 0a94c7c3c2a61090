"""``tracked-ems predict-eval``: Table II on paths not used in training (the test split or given CSVs)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from tracked_ems.errors import InputError


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "predict-eval", help="score every velocity predictor on the test paths (Table II)"
    )
    parser.add_argument(
        "--test-paths",
        type=Path,
        nargs="+",
        default=None,
        metavar="FILE",
        help="path CSVs to drive and score (default: the test split of the data set)",
    )
    parser.add_argument("--json", type=Path, required=True, help="results JSON to write")
    parser.add_argument(
        "--weights", type=Path, default=None, help="trained weights folder (default: shipped)"
    )
    parser.add_argument(
        "--variants", type=int, default=None, help="drives per path (default: the data set's)"
    )
    parser.add_argument(
        "--cache", type=Path, default=None, help="window cache folder (default .cache/prediction)"
    )
    parser.add_argument("--workers", type=int, default=2, help="processes driving the paths (default 2)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tracked_ems.cli.common import write_json
    from tracked_ems.experiments.dataset import (
        DatasetParams,
        cached_drive_windows,
        cycle_file,
        cycle_windows,
        path_file,
    )
    from tracked_ems.experiments.predictor_eval import evaluate_predictors, goals, table_lines
    from tracked_ems.prediction.params import PREDICTOR_NAMES, load_predictor_params
    from tracked_ems.prediction.registry import load_predictor
    from tracked_ems.prediction.windows import concat_windows

    started = time.perf_counter()
    params = load_predictor_params()
    dataset = DatasetParams()
    variants = dataset.eval_variants if args.variants is None else args.variants
    if variants < 1 or args.workers < 1:
        raise InputError("--variants and --workers must be >= 1")
    if args.test_paths:
        files = list(args.test_paths)
        label = "given"
    else:
        files = [path_file(name) for name in dataset.test_paths]
        label = "test"
    windows = cached_drive_windows(files, variants, dataset, params, args.cache, args.workers, label=label)
    models = {name: load_predictor(name, params, args.weights) for name in PREDICTOR_NAMES}
    results = evaluate_predictors(models, windows)
    payload: dict[str, Any] = {
        "predictors": results,
        "goals": goals(results),
        "paths": [str(f) for f in files],
        "split": label,
        "variants_per_path": variants,
        "n_windows": windows.n_windows,
        "window": {k: getattr(params, k) for k in ("history_steps", "horizon_steps", "dt_s", "v_max_mps")},
        "weights": str(args.weights) if args.weights else "shipped",
    }
    if not args.test_paths:
        cycles = [cycle_windows(cycle_file(name), params) for name in dataset.cycles_test]
        parts = [w for w in cycles if w is not None]
        if parts:
            history_only = {n: m for n, m in models.items() if not m.uses_plan}
            payload["history_only_cycles"] = evaluate_predictors(history_only, concat_windows(parts))
    payload["wall_s"] = time.perf_counter() - started
    write_json(args.json, payload)
    for line in table_lines(results):
        print(line)
    g = payload["goals"]
    print(
        f"CNN-LSTM vs multi-step NN: {g['cnn_lstm_below_mlp_pct']:+.1f} % lower (paper 20.7 %); "
        f"vs planned: {g['cnn_lstm_below_planned_pct']:+.1f} % lower (paper 9.1 %); "
        f"{windows.n_windows} windows on {len(files)} path(s) x {variants} drives",
        file=sys.stderr,
    )
    return 0
