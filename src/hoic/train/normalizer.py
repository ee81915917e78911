"""The running observation normaliser (the authors' ZFilter, updated with every batch)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from hoic.policy.inference import normalize_scaled

FloatArray = NDArray[np.float64]


class RunningNormalizer:
    """Running mean and variance of observations; normalises to (o − μ)/σ clipped to ± clip.

    The statistics are updated by the learner with each iteration's whole batch (exact
    parallel-variance merge), so every worker's samples count; workers use them frozen. They
    change only through `update` and `load_state`, which also refresh the float32 shift and
    scale that `normalize` applies (a worker normalises once per step: deriving σ there cost
    ~35 µs of the ~40 µs call).

    Args:
        size: Observation size.
        clip: Clip of the normalised values.
    """

    def __init__(self, size: int, clip: float = 5.0) -> None:
        self.clip = float(clip)
        self.count = 0.0
        self.mean = np.zeros(size)
        self.m2 = np.zeros(size)
        self._refresh()

    @property
    def std(self) -> FloatArray:
        """Standard deviation per entry (1 before any data; never below 1e-8)."""
        if self.count < 2:
            return np.ones_like(self.mean)
        return np.sqrt(np.maximum(self.m2 / (self.count - 1.0), 1e-16))

    def update(self, batch: NDArray) -> None:
        """Adds a batch of observations (N, size); sums are accumulated in float64."""
        batch = np.asarray(batch)
        n = float(batch.shape[0])
        if n == 0:
            return
        mean = batch.mean(axis=0, dtype=np.float64)
        deviation = batch - mean.astype(batch.dtype)
        m2 = np.square(deviation).sum(axis=0, dtype=np.float64)
        total = self.count + n
        delta = mean - self.mean
        self.mean = self.mean + delta * (n / total)
        self.m2 = self.m2 + m2 + delta * delta * (self.count * n / total)
        self.count = total
        self._refresh()

    def _refresh(self) -> None:
        self._shift = self.mean.astype(np.float32)
        self._scale = (1.0 / self.std).astype(np.float32)

    def normalize(self, observation: NDArray) -> NDArray[np.float32]:
        """Returns the normalised, clipped observations (float32, same shape): the same values
        as `hoic.policy.inference.normalize` with this mean and σ."""
        return normalize_scaled(observation, self._shift, self._scale, self.clip)

    def state(self) -> dict[str, NDArray]:
        """Returns the arrays that define the normaliser (count as a 0-d array)."""
        return {"count": np.array(self.count), "mean": self.mean.copy(), "m2": self.m2.copy()}

    def load_state(self, state: dict[str, NDArray]) -> None:
        """Restores `state()`'s arrays."""
        self.count = float(state["count"])
        self.mean = np.array(state["mean"], dtype=np.float64)
        self.m2 = np.array(state["m2"], dtype=np.float64)
        self._refresh()
