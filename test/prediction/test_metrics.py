import math

import numpy as np
import pytest

from tracked_ems.prediction.metrics import (
    rmse_mps,
    rmse_per_step_mps,
    score,
    score_by_group,
    window_rmse_mps,
)


def test_eq19_by_hand() -> None:
    predicted = np.array([[1.0, 1.0], [0.0, 0.0]])
    actual = np.array([[0.0, 0.0], [0.0, 2.0]])
    # e(1) = sqrt((1 + 1) / 2) = 1; e(2) = sqrt((0 + 4) / 2) = sqrt(2); e = (1 + sqrt 2) / 2
    np.testing.assert_allclose(window_rmse_mps(predicted, actual), [1.0, math.sqrt(2.0)])
    assert rmse_mps(predicted, actual) == pytest.approx((1.0 + math.sqrt(2.0)) / 2.0)
    # per step: sqrt((1 + 0) / 2), sqrt((1 + 4) / 2)
    np.testing.assert_allclose(rmse_per_step_mps(predicted, actual), [math.sqrt(0.5), math.sqrt(2.5)])


def test_score_in_kmh() -> None:
    s = score(np.full((3, 2), 1.0), np.zeros((3, 2)))
    assert s.rmse_mps == 1.0
    assert s.rmse_kmh == pytest.approx(3.6)


def test_score_by_group_splits_windows() -> None:
    predicted = np.array([[1.0], [3.0], [0.0]])
    actual = np.zeros((3, 1))
    scores = score_by_group(predicted, actual, ("a", "b", "a"))
    assert list(scores) == ["a", "b"]
    assert scores["a"].rmse_mps == pytest.approx(0.5)
    assert scores["b"].n_windows == 1


def test_shape_mismatch_raises() -> None:
    with pytest.raises(ValueError):
        rmse_mps(np.zeros((2, 3)), np.zeros((2, 2)))


def test_rmse_all_pools_every_window_and_step() -> None:
    predicted = np.array([[1.0, 1.0], [0.0, 0.0]])
    actual = np.array([[0.0, 0.0], [0.0, 2.0]])
    # sqrt((1 + 1 + 0 + 4) / 4) = sqrt(1.5), while eq. 19 gives (1 + sqrt 2) / 2
    assert score(predicted, actual).rmse_all_mps == pytest.approx(math.sqrt(1.5))
