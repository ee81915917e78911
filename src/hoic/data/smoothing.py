"""Savitzky–Golay smoothing of pose tracks, evaluated frame by frame.

Each frame t of a track of T frames is the value at t of a polynomial of degree `order` fitted
to the `window` frames around it: centred where the track allows, shifted inwards at its ends
(scipy's ``savgol_filter`` with ``mode="interp"``). Frames are evaluated individually, so a
stream can recompute just the frames a new arrival changes and still end with exactly the
values of the whole track smoothed at once, bit for bit: a frame is final once `window` // 2
frames follow it (and the track has at least `window` frames). A track shorter than `window` is
returned as it is.
"""

from __future__ import annotations

import functools

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.signal import savgol_coeffs

from hoic.rotations import quat_conjugate, quat_from_rotvec, quat_multiply, quat_to_rotvec

FloatArray = NDArray[np.float64]


def _plan(
    num: int, frames: ArrayLike | None, window: int
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The frames to evaluate (all when None) and the first frame of each one's window."""
    frames = np.arange(num) if frames is None else np.asarray(frames, dtype=np.int64)
    return frames, np.clip(frames - window // 2, 0, num - window)


@functools.lru_cache(maxsize=1024)
def _coefficients(window: int, order: int, pos: int) -> FloatArray:
    """The weights (window,) that evaluate the fitted polynomial at `pos` in its window."""
    weights = savgol_coeffs(window, order, pos=pos, use="dot")
    weights.setflags(write=False)
    return weights


def _weights(
    frames: NDArray[np.int64], starts: NDArray[np.int64], window: int, order: int
) -> FloatArray:
    """Each frame's weights (K, window): frame t's polynomial evaluated at t."""
    return np.array([_coefficients(window, order, int(pos)) for pos in frames - starts]).reshape(
        frames.size, window
    )


def smooth_values(
    values: ArrayLike, window: int, order: int, frames: ArrayLike | None = None
) -> FloatArray:
    """Smoothed values of a track at some of its frames.

    Args:
        values: The track (T, ...), e.g. positions (m) or angles (rad).
        window: Window length (frames, odd, > `order`).
        order: Polynomial degree.
        frames: The frames to evaluate (K,); all when None.

    Returns:
        (K, ...) smoothed values; the values themselves when T < `window`.
    """
    values = np.asarray(values, dtype=np.float64)
    frames, starts = _plan(values.shape[0], frames, window)
    if values.shape[0] < window:
        return values[frames].copy()
    weights = _weights(frames, starts, window, order)
    rows = starts[:, None] + np.arange(window)  # (K, window)
    terms = weights.reshape(weights.shape + (1,) * (values.ndim - 1)) * values[rows]
    total = np.zeros((frames.size, *values.shape[1:]))
    for k in range(window):  # elementwise, in window order: the same sums for any frames
        total += terms[:, k]
    return total


def smooth_rotations(
    quats: ArrayLike, window: int, order: int, frames: ArrayLike | None = None
) -> FloatArray:
    """Savitzky–Golay smoothing of orientations in each frame's tangent space.

    q'_t = q_t ⊗ exp(Σ_k c_k log(q_t⁻¹ q_{s+k})), with s the start of frame t's window and c the
    Savitzky–Golay weights that evaluate the fitted polynomial at t. Exact for a rotation at
    constant angular velocity about a fixed axis.

    Args:
        quats: Orientations (T, 4), wxyz, unit.
        window: Window length (frames, odd, > `order`).
        order: Polynomial degree.
        frames: The frames to evaluate (K,); all when None.

    Returns:
        Unit quaternions (K, 4) with the sign of the input's; the input's when T < `window`.
    """
    quats = np.asarray(quats, dtype=np.float64)
    frames, starts = _plan(quats.shape[0], frames, window)
    if quats.shape[0] < window:
        return quats[frames].copy()
    inverse = quat_conjugate(quats[frames])
    weights = _weights(frames, starts, window, order)
    rows = starts[:, None] + np.arange(window)  # (K, window)
    terms = weights[..., None] * quat_to_rotvec(quat_multiply(inverse[:, None], quats[rows]))
    delta = np.zeros((frames.size, 3))
    for k in range(window):  # summed in window order: the same sums for any frames
        delta += terms[:, k]
    return quat_multiply(quats[frames], quat_from_rotvec(delta))
