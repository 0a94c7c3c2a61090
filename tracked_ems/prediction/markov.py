"""Markov-chain predictor: transition probabilities over discretised speed and acceleration.

State = (speed bin, acceleration bin) of the current step; the chain gives the
distribution of the next step's acceleration bin, the next speed bin follows from
v + a*dt. The forecast is the multi-step expectation: v(k+i) = v(k) + dt * sum_j E[a(k+j)].
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from tracked_ems.errors import InputError
from tracked_ems.prediction.base import FloatArray, Predictor
from tracked_ems.prediction.params import PredictorParams
from tracked_ems.prediction.windows import Windows

IntArray = NDArray[np.int64]


class MarkovPredictor(Predictor):
    """Markov chain learned from training windows (counts stored; probabilities rebuilt on load)."""

    name = "markov"

    def __init__(
        self,
        params: PredictorParams,
        speed_bin_mps: float = 1.0,
        accel_bin_mps2: float = 0.25,
        accel_limit_mps2: float = 2.0,
        smoothing: float = 0.5,
    ) -> None:
        super().__init__(params)
        if not (
            speed_bin_mps > 0 and accel_bin_mps2 > 0 and accel_limit_mps2 > accel_bin_mps2 and smoothing > 0
        ):
            raise InputError("markov: bin sizes, accel limit and smoothing must be positive")
        n_v = int(np.ceil(params.v_max_mps / speed_bin_mps))
        self.v_edges_mps = np.linspace(0.0, n_v * speed_bin_mps, n_v + 1)
        half = int(np.ceil(accel_limit_mps2 / accel_bin_mps2 - 0.5))
        self.a_edges_mps2 = accel_bin_mps2 * (np.arange(-half, half + 1) + 0.5)[:-1]
        n_a = self.a_edges_mps2.size + 1
        self.a_centers_mps2 = accel_bin_mps2 * np.arange(-(n_a // 2), n_a // 2 + 1, dtype=np.float64)
        self.smoothing = smoothing
        self.counts = np.zeros((n_v, n_a, n_a))
        self._delta_table_mps: FloatArray = np.zeros((n_v * n_a, params.horizon_steps))

    @property
    def n_states(self) -> int:
        return int(self.counts.shape[0] * self.counts.shape[1])

    def _speed_bin(self, v_mps: FloatArray) -> IntArray:
        n_v = self.counts.shape[0]
        return np.clip(np.searchsorted(self.v_edges_mps, v_mps, side="right") - 1, 0, n_v - 1).astype(
            np.int64
        )

    def _accel_bin(self, a_mps2: FloatArray) -> IntArray:
        return np.searchsorted(self.a_edges_mps2, a_mps2, side="right").astype(np.int64)

    def fit(self, windows: Windows, validation: Windows | None = None) -> None:
        """Count (speed, accel) -> next accel transitions: every window adds v(k-1), v(k) -> v(k+1)."""
        if windows.history_steps < 2:
            raise InputError("markov: fit needs windows with at least 2 history samples")
        dt = self.params.dt_s
        v_prev, v_now = windows.history_mps[:, -2], windows.history_mps[:, -1]
        v_next = windows.target_mps[:, 0]
        sequences = np.stack([v_prev, v_now, v_next], axis=1)
        # Later horizon steps add the clean transitions inside each target sequence.
        full = np.concatenate([windows.history_mps[:, -1:], windows.target_mps], axis=1)
        if full.shape[1] >= 3:
            sequences = np.concatenate([sequences, full[:, :3]])
        iv = self._speed_bin(sequences[:, 1])
        ia = self._accel_bin((sequences[:, 1] - sequences[:, 0]) / dt)
        ja = self._accel_bin((sequences[:, 2] - sequences[:, 1]) / dt)
        self.counts = np.zeros_like(self.counts)
        np.add.at(self.counts, (iv, ia, ja), 1.0)
        self._build_table()

    def transition_probabilities(self) -> FloatArray:
        """P(next accel bin | speed bin, accel bin), (n_v, n_a, n_a), smoothed to the accel-bin marginal."""
        pooled = self.counts.sum(axis=0) + self.smoothing * np.eye(self.counts.shape[1])
        prior = pooled / pooled.sum(axis=1, keepdims=True)
        smoothed = self.counts + self.smoothing * prior[None, :, :]
        return np.asarray(smoothed / smoothed.sum(axis=2, keepdims=True), dtype=np.float64)

    def _build_table(self) -> None:
        """Expected speed change after 1..H_p steps from every start state (precomputed once)."""
        n_v, n_a, _ = self.counts.shape
        dt = self.params.dt_s
        prob = self.transition_probabilities().reshape(n_v * n_a, n_a)
        v_centers = 0.5 * (self.v_edges_mps[:-1] + self.v_edges_mps[1:])
        v_next = np.repeat(v_centers, n_a)[:, None] + dt * self.a_centers_mps2[None, :]
        next_state = (
            self._speed_bin(v_next.reshape(-1)).reshape(n_v * n_a, n_a) * n_a + np.arange(n_a)[None, :]
        )
        transition = np.zeros((n_v * n_a, n_v * n_a))
        np.add.at(
            transition, (np.repeat(np.arange(n_v * n_a), n_a), next_state.reshape(-1)), prob.reshape(-1)
        )
        expected_a = prob @ self.a_centers_mps2
        dist = np.eye(n_v * n_a)
        table = np.zeros((n_v * n_a, self.horizon_steps))
        for i in range(self.horizon_steps):
            table[:, i] = dist @ expected_a
            dist = dist @ transition
        self._delta_table_mps = dt * np.cumsum(table, axis=1)

    def _predict_batch(self, history_mps: FloatArray, plan_mps: FloatArray | None) -> FloatArray:
        v_now = history_mps[:, -1]
        a_now = (v_now - history_mps[:, -2]) / self.params.dt_s if history_mps.shape[1] >= 2 else 0.0 * v_now
        state = self._speed_bin(v_now) * self.counts.shape[1] + self._accel_bin(a_now)
        return np.asarray(v_now[:, None] + self._delta_table_mps[state], dtype=np.float64)

    def save(self, path: Path) -> None:
        """Write the bins and transition counts (compressed .npz)."""
        np.savez_compressed(
            path,
            v_edges_mps=self.v_edges_mps,
            a_edges_mps2=self.a_edges_mps2,
            a_centers_mps2=self.a_centers_mps2,
            counts=self.counts.astype(np.float32),
            smoothing=np.array(self.smoothing),
            dt_s=np.array(self.params.dt_s),
        )

    @classmethod
    def load(cls, path: Path, params: PredictorParams) -> MarkovPredictor:
        """A predictor from a file written by :meth:`save` (same dt as ``params``)."""
        try:
            data = np.load(path)
        except FileNotFoundError:
            raise InputError(f"{path}: markov parameters not found") from None
        if abs(float(data["dt_s"]) - params.dt_s) > 1e-9:
            raise InputError(f"{path}: trained at dt_s={float(data['dt_s'])}, params have dt_s={params.dt_s}")
        model = cls(params, smoothing=float(data["smoothing"]))
        model.v_edges_mps = np.asarray(data["v_edges_mps"], dtype=np.float64)
        model.a_edges_mps2 = np.asarray(data["a_edges_mps2"], dtype=np.float64)
        model.a_centers_mps2 = np.asarray(data["a_centers_mps2"], dtype=np.float64)
        model.counts = np.asarray(data["counts"], dtype=np.float64)
        model._build_table()
        return model
