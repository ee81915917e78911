"""The policy's forward pass in numpy: observation normalisation and the mean network, for the
refinement loop and the rollout workers, without PyTorch.

A worker queries its policy once per step for a handful of envs, right after the simulator has
filled the caches with its own data. PyTorch's batched forward of the 617-256-256-32 policy on 8
rows then measured ~700 µs per call (163 µs warm): its dispatcher and MKL's packing of the weights
start cold. `NumpyMLP` computes the same function on numpy weights: the matrix products through
numpy's BLAS (into preallocated buffers) and the exact GELU in a compiled loop.

Why BLAS and not a compiled loop for the products as well: a numba loop of the same speed
(~20 µs per row) slowed the `mj_step` calls that followed it by 15–17 % on this machine, measured
side by side on the same recorded states (`docs/train.md`); BLAS's products and the compiled GELU
slow them by ≤ 5 %. Results agree with PyTorch to float32 rounding.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numba
import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float32]


def normalize(
    observation: NDArray, mean: NDArray, std: NDArray, clip: float
) -> NDArray[np.float32]:
    """(o − μ)/σ clipped to ± clip, in float32 (the one normalisation of training and
    inference)."""
    return normalize_scaled(
        observation, mean.astype(np.float32), (1.0 / std).astype(np.float32), clip
    )


def normalize_scaled(
    observation: NDArray, shift: FloatArray, scale: FloatArray, clip: float
) -> NDArray[np.float32]:
    """`normalize` with μ and 1/σ already in float32 (`shift`, `scale`), for a caller that
    normalises often with the same statistics."""
    out = np.subtract(observation, shift, dtype=np.float32)
    out *= scale
    return np.clip(out, -clip, clip, out=out)


@numba.njit(cache=True, nogil=True, fastmath={"contract", "arcp", "reassoc"})
def _gelu(h: FloatArray) -> None:  # pragma: no cover
    """Exact GELU in place: x · Φ(x), with Φ by the error function."""
    inv_sqrt2 = np.float32(1.0 / math.sqrt(2.0))
    for i in range(h.shape[0]):
        for j in range(h.shape[1]):
            v = h[i, j]
            h[i, j] = np.float32(0.5) * v * (np.float32(1.0) + math.erf(v * inv_sqrt2))


class NumpyMLP:
    """A multilayer perceptron of linear layers with the exact GELU between them.

    Run `threadpoolctl.threadpool_limits(1)` in a process that steps a simulator per core
    (the rollout workers do): BLAS would otherwise spread an 8-row product over every core.

    Args:
        weights: Each layer's weight matrix as PyTorch stores it, (out, in).
        biases: Each layer's bias (out,).

    Raises:
        ValueError: The layers do not chain (a layer's input is not the previous one's output).
    """

    def __init__(self, weights: Sequence[NDArray], biases: Sequence[NDArray]) -> None:
        if len(weights) != len(biases) or not weights:
            raise ValueError(f"{len(weights)} weight matrices and {len(biases)} biases")
        for k, (w, b) in enumerate(zip(weights, biases, strict=True)):
            if np.ndim(w) != 2 or np.shape(b) != (np.shape(w)[0],):
                raise ValueError(f"layer {k}: weight {np.shape(w)}, bias {np.shape(b)}")
            if k and np.shape(w)[1] != np.shape(weights[k - 1])[0]:
                raise ValueError(
                    f"layer {k} takes {np.shape(w)[1]} inputs, layer {k - 1} gives "
                    f"{np.shape(weights[k - 1])[0]}"
                )
        self.weights = tuple(
            np.ascontiguousarray(np.transpose(w), dtype=np.float32) for w in weights
        )
        self.biases = tuple(np.array(b, dtype=np.float32) for b in biases)
        self._buffers: dict[int, tuple[FloatArray, ...]] = {}

    @property
    def sizes(self) -> tuple[int, ...]:
        """The layer widths, input first."""
        return (self.weights[0].shape[0], *(w.shape[1] for w in self.weights))

    def copy(self) -> NumpyMLP:
        """An MLP of the same weights with buffers of its own (one per caller: the buffers make
        a call unsafe to share between threads)."""
        return NumpyMLP([np.transpose(w) for w in self.weights], self.biases)

    def set_weights(self, weights: Sequence[NDArray], biases: Sequence[NDArray]) -> None:
        """Copies new weights (out, in) and biases of the same shapes in."""
        for w, b, new_w, new_b in zip(self.weights, self.biases, weights, biases, strict=True):
            w[:] = np.transpose(new_w)
            b[:] = new_b

    def __call__(self, x: FloatArray) -> FloatArray:
        """The outputs (B, A) of inputs (B, I), float32; a new array on every call."""
        h = np.ascontiguousarray(x, dtype=np.float32)
        buffers = self._buffers.get(h.shape[0])
        if buffers is None:
            buffers = tuple(np.empty((h.shape[0], w.shape[1]), np.float32) for w in self.weights)
            self._buffers[h.shape[0]] = buffers
        last = len(self.weights) - 1
        for layer, (w, b, out) in enumerate(zip(self.weights, self.biases, buffers, strict=True)):
            np.matmul(h, w, out=out)
            out += b
            if layer < last:
                _gelu(out)
            h = out
        return h.copy()
