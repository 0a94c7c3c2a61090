import pytest

from tracked_ems.planning.params import load_planner_params
from tracked_ems.prediction.params import PredictorParams, load_predictor_params


def test_predictor_config_matches_the_planner() -> None:
    # eq. 18's v_max is the vehicle's top speed, which the planner also enforces; the forecast and
    # the planned sequence share the sample time and the horizon
    predictor, planner = load_predictor_params(), load_planner_params()
    assert predictor.v_max_mps == planner.v_max_mps
    assert predictor.dt_s == planner.dt_s
    assert predictor.horizon_steps == planner.horizon_steps


@pytest.mark.parametrize(
    "bad",
    [
        {"history_steps": 0},
        {"horizon_steps": 0},
        {"dt_s": 0.0},
        {"v_max_mps": 0.0},
        {"exponential_theta": 1.5},
    ],
)
def test_bad_parameters_rejected(bad: dict[str, float]) -> None:
    with pytest.raises(ValueError):
        PredictorParams(**bad)  # type: ignore[arg-type]
