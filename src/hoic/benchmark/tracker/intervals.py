"""Intervals on the frame axis, shared by the artefacts' schedules: runs, ramps, renewals."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def runs(mask: BoolArray) -> list[tuple[int, int]]:
    """Maximal runs [start, stop) of true values of a 1-D mask."""
    padded = np.concatenate([[False], mask, [False]])
    edges = np.flatnonzero(padded[1:] != padded[:-1])
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def ramp_weights(length: int, ramp_frames: int) -> FloatArray:
    """Trapezoid weights (length,): linear in over `ramp_frames`, 1, linear out."""
    k = np.arange(length)
    return np.clip(np.minimum(k + 1, length - k) / ramp_frames, 0.0, 1.0)


def renewal(
    rng: np.random.Generator,
    start: int,
    stop: int,
    rate_per_frame: float,
    length: tuple[int, int],
) -> list[tuple[int, int]]:
    """Intervals [a, b) in [start, stop): exponential gaps of mean 1/rate, then a length drawn
    uniformly from `length` (cut at `stop`); consecutive intervals are at least one frame apart."""
    intervals: list[tuple[int, int]] = []
    if rate_per_frame <= 0.0:
        return intervals
    position = float(start)
    while True:
        position += rng.exponential(1.0 / rate_per_frame)
        begin = int(np.ceil(position))
        size = int(rng.integers(length[0], length[1] + 1))
        if begin >= stop:
            return intervals
        intervals.append((begin, min(begin + size, stop)))
        position = begin + size + 1.0
