"""The train / predict-eval sub-commands (tracked_ems/cli/train.py, predict_eval.py)."""

import json
from pathlib import Path

import numpy as np
import pytest

from tracked_ems.cli import main


def write_loop(path: Path, radius_m: float = 70.0, n: int = 100) -> Path:
    phi = 2.0 * np.pi * np.arange(n) / n
    rows = "".join(f"{radius_m * np.cos(p):.4f},{radius_m * np.sin(p):.4f}\n" for p in phi)
    path.write_text("x_m,y_m\n" + rows)
    return path


def test_predict_eval_on_given_paths(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    paths = [write_loop(tmp_path / "ring_a.csv"), write_loop(tmp_path / "ring_b.csv", radius_m=40.0)]
    out = tmp_path / "eval.json"
    argv = ["predict-eval", "--test-paths", *map(str, paths), "--variants", "1", "--json", str(out)]
    assert main([*argv, "--cache", str(tmp_path / "cache"), "--workers", "1"]) == 0
    result = json.loads(out.read_text())
    for name in ("exponential", "markov", "mlp", "planned", "cnn_lstm"):
        entry = result["predictors"][name]
        assert entry["rmse_kmh"] == pytest.approx(3.6 * entry["rmse_mps"])
        assert len(entry["rmse_per_step_mps"]) == 5
        assert set(entry["per_path"]) == {"ring_a", "ring_b"}
    assert result["split"] == "given" and result["n_windows"] > 50
    assert "CNN-LSTM" in capsys.readouterr().out


def test_predict_eval_missing_file_is_a_user_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["predict-eval", "--test-paths", str(tmp_path / "nope.csv"), "--json", str(tmp_path / "x.json")]
    assert main(argv) == 2
    assert "not found" in capsys.readouterr().err


def test_train_rejects_bad_workers(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["train", "--workers", "0", "--out", str(tmp_path)]) == 2
    assert "--workers" in capsys.readouterr().err
