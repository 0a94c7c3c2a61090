"""Table II: every predictor on the same windows, eq. (19) RMSE overall, per horizon step and per path."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from tracked_ems.prediction.base import Predictor
from tracked_ems.prediction.metrics import score, score_by_group
from tracked_ems.prediction.windows import Windows

# Table II rows in the paper's order, with its labels and RMSE (km/h).
TABLE_II = (
    ("exponential", "Index prediction model (theta=0.05)", 0.1774),
    ("markov", "Markov model", 0.1934),
    ("mlp", "Multi-step NN with upper/lower bounds", 0.1288),
    ("planned", "Planned velocity", 0.1123),
    ("cnn_lstm", "CNN-LSTM, planned + historical velocity", 0.1021),
)


def evaluate_predictors(models: Mapping[str, Predictor], windows: Windows) -> dict[str, Any]:
    """``{name: {rmse_mps, rmse_kmh, rmse_per_step_mps, n_windows, per_path: {path: {...}}}}``."""
    results: dict[str, Any] = {}
    for name, model in models.items():
        plan = windows.plan_mps if model.uses_plan or windows.plan_mps is not None else None
        predicted = model.predict_batch(windows.history_mps, plan)
        entry = score(predicted, windows.target_mps).as_dict()
        entry["per_path"] = {
            path: s.as_dict()
            for path, s in score_by_group(predicted, windows.target_mps, windows.group).items()
        }
        results[name] = entry
    return results


def improvement_pct(better_rmse: float, reference_rmse: float) -> float:
    """How much lower ``better_rmse`` is than ``reference_rmse``, in percent of the reference."""
    return 100.0 * (reference_rmse - better_rmse) / reference_rmse


def goals(results: Mapping[str, Any]) -> dict[str, Any]:
    """Issue goals: CNN-LSTM >= 20 % below the multi-step NN and below the planned-only predictor."""
    cnn = float(results["cnn_lstm"]["rmse_mps"])
    vs_mlp = improvement_pct(cnn, float(results["mlp"]["rmse_mps"]))
    vs_planned = improvement_pct(cnn, float(results["planned"]["rmse_mps"]))
    return {
        "cnn_lstm_below_mlp_pct": vs_mlp,
        "cnn_lstm_below_planned_pct": vs_planned,
        "paper_pct": {"below_mlp": 20.7, "below_planned": 9.1},
        "met": vs_mlp >= 20.0 and vs_planned > 0.0,
    }


def table_lines(results: Mapping[str, Any]) -> list[str]:
    """A Table II-style text table (ours next to the paper's)."""
    lines = [
        f"{'prediction method':<42} {'RMSE km/h':>10} {'m/s':>8} {'paper km/h':>11} {'pooled m/s':>11}",
    ]
    labels = {name: (label, f"{paper:.4f}") for name, label, paper in TABLE_II}
    for name in [n for n, _, _ in TABLE_II if n in results] + [n for n in results if n not in labels]:
        r = results[name]
        label, paper = labels.get(name, (f"{name} (extra)", "-"))
        lines.append(
            f"{label:<42} {r['rmse_kmh']:>10.4f} {r['rmse_mps']:>8.4f} {paper:>11} {r['rmse_all_mps']:>11.4f}"
        )
    lines.append(
        "RMSE: eq. 19 (mean over windows of each window's RMSE); pooled: over all windows and steps at once"
    )
    return lines
