"""The policy and value networks: separate MLPs with GELU after every hidden layer (the authors'
layout), a Gaussian policy with a fixed standard deviation."""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn


def mlp(inputs: int, hidden: Sequence[int], outputs: int, head_scale: float = 0.1) -> nn.Sequential:
    """Returns Linear-GELU layers of the given widths and a linear head whose initial weights
    are scaled by `head_scale` and whose bias is zero (the authors' initialisation)."""
    layers: list[nn.Module] = []
    width = inputs
    for size in hidden:
        layers += [nn.Linear(width, size), nn.GELU()]
        width = size
    head = nn.Linear(width, outputs)
    with torch.no_grad():
        head.weight.mul_(head_scale)
        head.bias.zero_()
    layers.append(head)
    return nn.Sequential(*layers)


class GaussianPolicy(nn.Module):
    """π(a | o) = N(μ(o), σ² I) with a fixed σ = exp(log_std); μ from an MLP.

    Args:
        observations: Observation size.
        actions: Action size.
        hidden: Hidden layer widths.
        log_std: The fixed log standard deviation.
    """

    def __init__(self, observations: int, actions: int, hidden: Sequence[int], log_std: float):
        super().__init__()
        self.mean = mlp(observations, hidden, actions)
        self.log_std = float(log_std)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        """Returns the mean action (..., actions) of normalised observations (..., observations)."""
        return self.mean(observation)

    def log_prob(self, mean: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Returns log π(action) (...,) under N(mean, σ² I)."""
        std = math.exp(self.log_std)
        z = (action - mean) / std
        per_entry = -0.5 * z * z - self.log_std - 0.5 * math.log(2.0 * math.pi)
        return per_entry.sum(-1)


class ValueFunction(nn.Module):
    """V(o): an MLP with a scalar head.

    Args:
        observations: Observation size.
        hidden: Hidden layer widths.
    """

    def __init__(self, observations: int, hidden: Sequence[int]):
        super().__init__()
        self.net = mlp(observations, hidden, 1)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        """Returns V (...,) of normalised observations (..., observations)."""
        return self.net(observation).squeeze(-1)
