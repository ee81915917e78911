"""The policy's forward pass for the rollout workers and the refinement loop, outside PyTorch.

A worker queries its policy once per step for a handful of envs, right after the simulator has
filled the caches with its own data. PyTorch's batched forward of the 617-256-256-32 policy on 8
rows then measured ~700 µs per call (163 µs warm): its dispatcher and MKL's packing of the weights
start cold. This module computes the same function on numpy copies of the weights: the matrix
products through numpy's BLAS (into preallocated buffers) and the exact GELU in a compiled loop.

Why BLAS and not a compiled loop for the products as well: a numba loop of the same speed
(~20 µs per row) slowed the `mj_step` calls that followed it by 15–17 % on this machine, measured
side by side on the same recorded states (`docs/train.md`); BLAS's products and the compiled GELU
slow them by ≤ 5 %. Results agree with PyTorch to float32 rounding.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import torch
from numpy.typing import NDArray
from torch import nn

FloatArray = NDArray[np.float32]


@numba.njit(cache=True, nogil=True, fastmath={"contract", "arcp", "reassoc"})
def _gelu(h: FloatArray) -> None:  # pragma: no cover
    """Exact GELU in place: x · Φ(x), with Φ by the error function."""
    inv_sqrt2 = np.float32(1.0 / math.sqrt(2.0))
    for i in range(h.shape[0]):
        for j in range(h.shape[1]):
            v = h[i, j]
            h[i, j] = np.float32(0.5) * v * (np.float32(1.0) + math.erf(v * inv_sqrt2))


def _linears(network: nn.Sequential) -> list[nn.Linear]:
    linears = [m for m in network if isinstance(m, nn.Linear)]
    others = [m for m in network if not isinstance(m, nn.Linear | nn.GELU)]
    if others or any(m.approximate != "none" for m in network if isinstance(m, nn.GELU)):
        raise TypeError("NumpyMLP supports Linear layers with exact GELU between them")
    return linears


class NumpyMLP:
    """The mean network of a `GaussianPolicy` (Linear and GELU layers) as numpy weights.

    Run `threadpoolctl.threadpool_limits(1)` in a process that steps a simulator per core
    (the rollout workers do): BLAS would otherwise spread an 8-row product over every core.

    Args:
        network: The policy's `nn.Sequential` of alternating Linear and GELU layers.
    """

    def __init__(self, network: nn.Sequential) -> None:
        linears = _linears(network)
        with torch.no_grad():
            self.weights = tuple(
                np.ascontiguousarray(m.weight.T.numpy(), dtype=np.float32) for m in linears
            )
            self.biases = tuple(np.array(m.bias.numpy(), dtype=np.float32) for m in linears)
        self._buffers: dict[int, tuple[FloatArray, ...]] = {}

    def load(self, network: nn.Sequential) -> None:
        """Copies the current weights of `network` in."""
        with torch.no_grad():
            for w, b, m in zip(self.weights, self.biases, _linears(network), strict=True):
                w[:] = m.weight.T.numpy()
                b[:] = m.bias.numpy()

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
