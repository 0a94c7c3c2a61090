import numpy as np
import pytest

from tracked_ems.prediction.params import PREDICTOR_NAMES, load_predictor_params
from tracked_ems.prediction.registry import load_predictor, shipped_weights_dir

SHIPPED_MAX_BYTES = 1_000_000


@pytest.mark.parametrize("name", PREDICTOR_NAMES)
def test_every_predictor_loads_ready_to_use(name: str) -> None:
    model = load_predictor(name)
    assert model.name == name
    out = model.predict([2.0, 2.5, 3.0], [3.5, 4.0, 4.5, 5.0, 5.5])
    assert out.shape == (5,)
    assert np.all(out >= 0.0) and np.all(out <= load_predictor_params().v_max_mps)


def test_unknown_predictor() -> None:
    with pytest.raises(ValueError, match="unknown predictor"):
        load_predictor("oracle")


def test_shipped_weights_are_small() -> None:
    total = sum(f.stat().st_size for f in shipped_weights_dir().iterdir())
    assert total < SHIPPED_MAX_BYTES
