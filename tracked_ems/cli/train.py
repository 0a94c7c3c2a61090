"""``tracked-ems train``: build the prediction windows (cached) and train markov, mlp and cnn_lstm."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from tracked_ems.errors import InputError

DEFAULT_OUT = Path("out") / "predictors"


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "train",
        help="build the prediction data set (cached) and train the markov, mlp and cnn_lstm predictors",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=DEFAULT_OUT,
        help=f"folder for the weights and training.json (default {DEFAULT_OUT}; "
        "tracked_ems/data/predictors replaces the shipped ones)",
    )
    parser.add_argument(
        "--cache", type=Path, default=None, help="window cache folder (default .cache/prediction)"
    )
    parser.add_argument(
        "--paths-dir", type=Path, default=None, help="folder of the path CSVs (default ../shared/data/paths)"
    )
    parser.add_argument(
        "--cycles-dir",
        type=Path,
        default=None,
        help="folder of the road cycles (default ../shared/data/cycles)",
    )
    parser.add_argument("--workers", type=int, default=2, help="processes driving the paths (default 2)")
    parser.add_argument(
        "--paths-only",
        action="store_true",
        help="train markov/mlp on the path drives only, not the road cycles too",
    )
    parser.add_argument("--json", type=Path, default=None, help="write the training report here too")
    parser.set_defaults(func=run)


def _bar(label: str, done: int, total: int, extra: str = "") -> None:
    width = 30
    filled = int(width * done / max(total, 1))
    end = "\n" if done >= total else ""
    print(
        f"\r{label:>10} [{'#' * filled}{'.' * (width - filled)}] {done}/{total} {extra}",
        end=end,
        file=sys.stderr,
        flush=True,
    )


def run(args: argparse.Namespace) -> int:
    from tracked_ems.cli.common import write_json
    from tracked_ems.experiments.dataset import DatasetParams, build_dataset
    from tracked_ems.experiments.training import TrainParams, train_predictors
    from tracked_ems.prediction.cnn_lstm_numpy import CnnLstmConfig
    from tracked_ems.prediction.params import load_predictor_params

    if args.workers < 1:
        raise InputError(f"--workers must be >= 1, got {args.workers}")
    started = time.perf_counter()
    params = load_predictor_params()
    dataset_params = DatasetParams()
    data = build_dataset(
        dataset_params,
        params,
        args.cache,
        args.workers,
        progress=lambda label, done, total: _bar(label, done, total, "drives"),
        paths_dir=args.paths_dir,
        cycles_dir=args.cycles_dir,
    )
    built = time.perf_counter() - started
    print(
        f"windows: train {data.train.n_windows}, validation {data.validation.n_windows}, "
        f"test {data.test.n_windows}, cycles {data.cycles_train.n_windows} ({built:.1f} s)",
        file=sys.stderr,
    )
    epochs = CnnLstmConfig().max_epochs
    report = train_predictors(
        data,
        params,
        args.out,
        TrainParams(history_models_use_cycles=not args.paths_only),
        dataset_params,
        log=lambda msg: print(msg, file=sys.stderr),
        epoch_progress=lambda epoch, train, val: _bar(
            "cnn_lstm", epoch + 1, epochs, f"train {train:.3f} val {val:.3f} m/s"
        ),
    )
    print(file=sys.stderr)
    report["dataset_wall_s"] = built
    report["total_wall_s"] = time.perf_counter() - started
    if args.json is not None:
        write_json(args.json, report)
    print(f"{'predictor':<12} {'validation RMSE m/s':>20} {'km/h':>8}")
    for name, value in report["validation_rmse_mps"].items():
        print(f"{name:<12} {value:>20.4f} {value * 3.6:>8.4f}")
    walls = report["wall_s"]
    print(
        f"weights -> {args.out}; training {sum(walls.values()):.1f} s "
        f"(markov {walls['markov']:.1f}, mlp {walls['mlp']:.1f}, cnn_lstm {walls['cnn_lstm']:.1f}), "
        f"total {report['total_wall_s']:.1f} s"
    )
    return 0
