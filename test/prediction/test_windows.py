import numpy as np
import pytest

from tracked_ems.prediction.windows import concat_windows, resample_trace_mps, windows_from_speeds


def test_windows_layout_and_startup_padding() -> None:
    v = np.arange(8.0)
    plan = np.arange(8.0)[:, None] + 10.0 + np.arange(2)[None, :]
    w = windows_from_speeds(v, plan, history_steps=3, horizon_steps=2, group="g")
    assert w.n_windows == 6  # k = 0 .. 8 - 1 - 2
    np.testing.assert_array_equal(w.history_mps[0], [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(w.history_mps[1], [0.0, 0.0, 1.0])
    np.testing.assert_array_equal(w.history_mps[4], [2.0, 3.0, 4.0])
    np.testing.assert_array_equal(w.target_mps[4], [5.0, 6.0])
    assert w.plan_mps is not None
    np.testing.assert_array_equal(w.plan_mps[4], [14.0, 15.0])


def test_measured_speed_feeds_history_not_target() -> None:
    v = np.ones(6)
    w = windows_from_speeds(v, None, 2, 2, "g", measured_v_mps=np.full(6, 2.0))
    assert np.all(w.history_mps == 2.0) and np.all(w.target_mps == 1.0)


def test_negative_speed_in_drive_rejected() -> None:
    with pytest.raises(ValueError, match="v_mps"):
        windows_from_speeds(np.array([1.0, -1.0, 2.0]), None, 2, 1, "g")


def test_concat_drops_plan_when_a_part_has_none() -> None:
    a = windows_from_speeds(np.arange(5.0), np.zeros((5, 1)), 2, 1, "a")
    b = windows_from_speeds(np.arange(5.0), None, 2, 1, "b")
    both = concat_windows([a, b])
    assert both.plan_mps is None and both.n_windows == 8
    assert both.select(np.array(both.group) == "b").n_windows == 4


def test_resample_trace() -> None:
    out = resample_trace_mps(np.array([0.0, 2.0, 4.0]), np.array([0.0, 2.0, 0.0]), 1.0)
    np.testing.assert_allclose(out, [0.0, 1.0, 2.0, 1.0, 0.0])
