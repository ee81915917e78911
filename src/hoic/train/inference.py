"""The policy's forward pass for the rollout workers, compiled.

A worker queries its policy once per step for a handful of envs, right after the simulator has
filled the caches with its own data. PyTorch's batched forward of the 617-256-256-32 policy on 8
rows then measured ~700 µs per call (163 µs warm): its dispatcher, MKL's packing of the weights
and their code all start cold. This loop over the weights, compiled with numba, computes the same
function (float32, exact GELU; sums in another order, so results agree to float32 rounding) with
none of that; the learner keeps PyTorch (`docs/train.md` has the measurements).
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
def _forward(
    x: FloatArray, weights: tuple[FloatArray, ...], biases: tuple[FloatArray, ...]
) -> FloatArray:  # pragma: no cover
    h = x
    layers = len(weights)
    inv_sqrt2 = np.float32(1.0 / math.sqrt(2.0))
    for layer in range(layers):
        w, b = weights[layer], biases[layer]
        rows, outputs = h.shape[0], w.shape[1]
        out = np.empty((rows, outputs), dtype=np.float32)
        for i in range(rows):
            out[i, :] = b
        for k in range(w.shape[0]):  # each weight row is read once for all rows of h
            wk = w[k]
            for i in range(rows):
                hik = h[i, k]
                for j in range(outputs):
                    out[i, j] += hik * wk[j]
        if layer < layers - 1:
            for i in range(rows):
                for j in range(outputs):
                    v = out[i, j]
                    out[i, j] = np.float32(0.5) * v * (np.float32(1.0) + math.erf(v * inv_sqrt2))
        h = out
    return h


class CompiledMLP:
    """The mean network of a `GaussianPolicy` (Linear and GELU layers) as numpy weights.

    Args:
        network: The policy's `nn.Sequential` of alternating Linear and GELU layers.
    """

    def __init__(self, network: nn.Sequential) -> None:
        linears = [m for m in network if isinstance(m, nn.Linear)]
        others = [m for m in network if not isinstance(m, nn.Linear | nn.GELU)]
        if others or any(m.approximate != "none" for m in network if isinstance(m, nn.GELU)):
            raise TypeError("CompiledMLP supports Linear layers with exact GELU between them")
        with torch.no_grad():
            self.weights = tuple(
                np.ascontiguousarray(m.weight.T.numpy(), dtype=np.float32) for m in linears
            )
            self.biases = tuple(np.array(m.bias.numpy(), dtype=np.float32) for m in linears)

    def load(self, network: nn.Sequential) -> None:
        """Copies the current weights of `network` in."""
        linears = [m for m in network if isinstance(m, nn.Linear)]
        with torch.no_grad():
            for w, b, m in zip(self.weights, self.biases, linears, strict=True):
                w[:] = m.weight.T.numpy()
                b[:] = m.bias.numpy()

    def __call__(self, x: FloatArray) -> FloatArray:
        """The outputs (B, A) of inputs (B, I), float32."""
        return _forward(np.ascontiguousarray(x, dtype=np.float32), self.weights, self.biases)
