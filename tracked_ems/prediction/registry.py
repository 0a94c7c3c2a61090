"""``load_predictor(name)``: a ready-to-use predictor, with the shipped parameters where it has any."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from tracked_ems.errors import InputError
from tracked_ems.prediction.base import Predictor
from tracked_ems.prediction.cnn_lstm_numpy import CnnLstmNumpyPredictor
from tracked_ems.prediction.exponential import ExponentialPredictor, PersistencePredictor
from tracked_ems.prediction.markov import MarkovPredictor
from tracked_ems.prediction.mlp import MlpPredictor
from tracked_ems.prediction.params import PREDICTOR_NAMES, PredictorParams, load_predictor_params
from tracked_ems.prediction.planned import PlannedPredictor

# File names inside a weights folder (the shipped one is tracked_ems/data/predictors); cnn_lstm
# has its .json beside, and the torch .pt training wrote it from (TORCH_WEIGHT_FILE).
WEIGHT_FILES = {"markov": "markov.npz", "mlp": "mlp.json", "cnn_lstm": "cnn_lstm.npz"}
TORCH_WEIGHT_FILE = "cnn_lstm.pt"
TRAINED = tuple(WEIGHT_FILES)


def shipped_weights_dir() -> Path:
    """The folder of the weights shipped inside the package."""
    return Path(str(resources.files("tracked_ems") / "data" / "predictors"))


def weights_dir(params: PredictorParams) -> Path:
    """``params.weights_dir`` or the shipped folder."""
    return Path(params.weights_dir) if params.weights_dir else shipped_weights_dir()


def new_predictor(name: str, params: PredictorParams) -> Predictor:
    """An untrained predictor (to ``fit``); ``cnn_lstm`` is the torch one (imports torch)."""
    if name == "exponential":
        return ExponentialPredictor(params)
    if name == "persistence":
        return PersistencePredictor(params)
    if name == "planned":
        return PlannedPredictor(params)
    if name == "markov":
        return MarkovPredictor(params)
    if name == "mlp":
        return MlpPredictor(params)
    if name == "cnn_lstm":
        from tracked_ems.prediction.cnn_lstm import CnnLstmPredictor

        return CnnLstmPredictor(params)
    raise InputError(f"unknown predictor {name!r}, expected one of {', '.join(PREDICTOR_NAMES)}")


def load_predictor(
    name: str, params: PredictorParams | None = None, directory: Path | None = None
) -> Predictor:
    """Predictor ``name`` ready to predict: trained ones load their files from ``directory``
    (default: ``params.weights_dir``, else the shipped weights). ``cnn_lstm`` is the numpy
    forward pass: no torch at run time.
    ``params`` default: config/velocity_predictor.yaml.
    """
    p = params if params is not None else load_predictor_params()
    if name not in TRAINED:
        return new_predictor(name, p)
    folder = directory if directory is not None else weights_dir(p)
    path = folder / WEIGHT_FILES[name]
    if name == "markov":
        return MarkovPredictor.load(path, p)
    if name == "mlp":
        return MlpPredictor.load(path, p)
    return CnnLstmNumpyPredictor.load(path, p)
