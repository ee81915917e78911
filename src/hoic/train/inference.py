"""The policy network's mean MLP as a `hoic.policy.inference.NumpyMLP`, the forward pass the
rollout workers run (docs/train.md: why numpy rather than PyTorch there)."""

from __future__ import annotations

import torch
from torch import nn

from hoic.policy.inference import NumpyMLP


def _linears(network: nn.Sequential) -> list[nn.Linear]:
    linears = [m for m in network if isinstance(m, nn.Linear)]
    others = [m for m in network if not isinstance(m, nn.Linear | nn.GELU)]
    if others or any(m.approximate != "none" for m in network if isinstance(m, nn.GELU)):
        raise TypeError("NumpyMLP supports Linear layers with exact GELU between them")
    return linears


def numpy_mlp(network: nn.Sequential) -> NumpyMLP:
    """A numpy copy of `network`, an `nn.Sequential` of Linear layers with exact GELU between."""
    with torch.no_grad():
        linears = _linears(network)
        return NumpyMLP([m.weight.numpy() for m in linears], [m.bias.numpy() for m in linears])


def load_weights(mlp: NumpyMLP, network: nn.Sequential) -> None:
    """Copies the current weights of `network` into `mlp` (made by `numpy_mlp` from a network
    of the same shape)."""
    with torch.no_grad():
        linears = _linears(network)
        mlp.set_weights([m.weight.numpy() for m in linears], [m.bias.numpy() for m in linears])
