"""The PPO update as in the authors' code: GAE over the batch, normalised advantages, and per
epoch one full-batch value step (MSE) then one full-batch policy step (clipped surrogate, no
entropy term, gradient-norm clip). Full-batch steps are computed in chunks whose gradients add
up to the full batch's (same result, cache-sized work)."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
import torch
from numpy.typing import NDArray

from hoic.train.config import PPOConfig, Precision
from hoic.train.networks import GaussianPolicy, ValueFunction


def gae(
    rewards: NDArray,
    values: NDArray,
    next_values: NDArray,
    ends: NDArray,
    gamma: float,
    lam: float,
) -> NDArray[np.float64]:
    """Generalised advantage estimates of T steps of E envs.

    Args:
        rewards: r_t (T, E).
        values: V(s_t) (T, E).
        next_values: The value the step's successor contributes: V(s_{t+1}) while the episode
            goes on, 0 after a failure (or an end scored by a bonus), V of the last state where
            the data stops without the episode ending (T, E).
        ends: Whether the episode ended (or the data stops) after step t (T, E); the estimate
            does not look past such a step.
        gamma: Discount.
        lam: GAE λ.

    Returns:
        The advantages (T, E); the value targets are advantages + values.
    """
    advantages = np.zeros(np.shape(rewards))
    last = np.zeros(advantages.shape[1])
    for t in range(advantages.shape[0] - 1, -1, -1):
        delta = rewards[t] + gamma * next_values[t] - values[t]
        last = delta + gamma * lam * np.where(ends[t], 0.0, last)
        advantages[t] = last
    return advantages


def clipped_surrogate(
    log_prob: torch.Tensor, old_log_prob: torch.Tensor, advantages: torch.Tensor, clip: float
) -> torch.Tensor:
    """The summed PPO-clip loss −Σ min(ρ A, clip(ρ, 1 ± ε) A), ρ = exp(log π − log π_old)."""
    ratio = torch.exp(log_prob - old_log_prob)
    return -torch.min(ratio * advantages, ratio.clamp(1.0 - clip, 1.0 + clip) * advantages).sum()


def resolve_precision(precision: Precision, device: torch.device) -> torch.dtype:
    """The dtype of the update's matrix products for `precision` on `device`."""
    if precision is Precision.FLOAT32:
        return torch.float32
    if precision is Precision.BFLOAT16:
        return torch.bfloat16
    if device.type == "cuda":
        return torch.bfloat16
    return torch.bfloat16 if native_bfloat16_cpu() else torch.float32


def native_bfloat16_cpu() -> bool:
    """Whether oneDNN multiplies bfloat16 natively on this CPU: AMX tiles or AVX512-BF16 dot
    products, and no ``ONEDNN_MAX_CPU_ISA`` (or ``DNNL_MAX_CPU_ISA``) below them. Without
    them bfloat16 is emulated and far slower than float32 (`benchmarks/bench_matmul.py` on an
    AVX512-BF16 CPU: 806 GFLOP/s in bfloat16 against 167 in float32; held to AVX2, 2 against
    173)."""
    limit = os.environ.get("ONEDNN_MAX_CPU_ISA", os.environ.get("DNNL_MAX_CPU_ISA", "ALL"))
    if limit.upper() != "ALL" and not any(k in limit.upper() for k in ("BF16", "AMX")):
        return False
    supported = (
        getattr(torch.cpu, name, lambda: False)()
        for name in ("_is_amx_tile_supported", "_is_avx512_bf16_supported")
    )
    return any(supported)


@dataclass(frozen=True)
class Batch:
    """One iteration's training data, flattened over steps and envs (N rows).

    Attributes:
        observations: Normalised observations (N, O), in the update's dtype
            (`PPOUpdate.cast_inputs`).
        actions: Sampled actions (N, A).
        advantages: Normalised advantages (N,).
        returns: Value targets (N,).
    """

    observations: torch.Tensor
    actions: torch.Tensor
    advantages: torch.Tensor
    returns: torch.Tensor


class PPOUpdate:
    """The optimisers and the update step.

    Args:
        policy: The policy.
        value: The value function.
        config: The PPO settings.
        device: Where the update runs.
    """

    def __init__(
        self,
        policy: GaussianPolicy,
        value: ValueFunction,
        config: PPOConfig,
        device: torch.device,
    ) -> None:
        self.policy, self.value, self.config = policy, value, config
        self.policy_optimizer = torch.optim.Adam(policy.parameters(), lr=config.policy_lr)
        self.value_optimizer = torch.optim.Adam(value.parameters(), lr=config.value_lr)
        self.device = device
        self.dtype = resolve_precision(config.precision, device)

    def _autocast(self) -> contextlib.AbstractContextManager:
        if self.dtype is torch.float32:
            return contextlib.nullcontext()
        return torch.autocast(self.device.type, dtype=self.dtype)

    def _chunks(self, rows: int) -> Iterator[slice]:
        size = self.config.chunk_size
        for start in range(0, rows, size):
            yield slice(start, min(start + size, rows))

    def cast_inputs(self, observations: torch.Tensor) -> torch.Tensor:
        """The networks' input in the update's dtype, cast once per batch: autocast would cast
        it identically at every layer call (0.3 s of 1.2 s per update at 50 k rows)."""
        return observations.to(self.dtype)

    def evaluate(self, function: Callable[[torch.Tensor], torch.Tensor], x: torch.Tensor):
        """Applies a network to rows of `x` chunk by chunk without gradients (float32 out)."""
        with torch.no_grad(), self._autocast():
            return torch.cat([function(x[c]).float() for c in self._chunks(x.shape[0])])

    def _value_step(self, batch: Batch, rows: torch.Tensor | slice, n: int) -> float:
        self.value_optimizer.zero_grad(set_to_none=True)
        total = 0.0
        observations, returns = batch.observations[rows], batch.returns[rows]
        for c in self._chunks(n):
            with self._autocast():
                prediction = self.value(observations[c]).float()
            loss = ((prediction - returns[c]) ** 2).sum() / n
            loss.backward()
            total += loss.item()
        self.value_optimizer.step()
        return total

    def _policy_step(
        self, batch: Batch, old_log_prob: torch.Tensor, rows: torch.Tensor | slice, n: int
    ) -> dict[str, float]:
        cfg = self.config
        self.policy_optimizer.zero_grad(set_to_none=True)
        observations, actions = batch.observations[rows], batch.actions[rows]
        advantages, old = batch.advantages[rows], old_log_prob[rows]
        loss_sum = kl = clipped = 0.0
        for c in self._chunks(n):
            with self._autocast():
                mean = self.policy(observations[c]).float()
            log_prob = self.policy.log_prob(mean, actions[c])
            loss = clipped_surrogate(log_prob, old[c], advantages[c], cfg.clip)
            (loss / n).backward()
            with torch.no_grad():
                log_ratio = log_prob - old[c]
                loss_sum += loss.item() / n
                kl += float(((log_ratio.exp() - 1.0) - log_ratio).sum()) / n
                clipped += float(((log_ratio.exp() - 1.0).abs() > cfg.clip).sum()) / n
        grad_norm = torch.nn.utils.clip_grad_norm_(self.policy.parameters(), cfg.max_grad_norm)
        self.policy_optimizer.step()
        return {
            "loss/policy": loss_sum,
            "policy/kl": kl,
            "policy/clip_fraction": clipped,
            "policy/grad_norm": float(grad_norm),
        }

    def step(self, batch: Batch, iteration: int = 0) -> dict[str, float]:
        """Runs `config.epochs` epochs on a batch.

        Args:
            batch: The iteration's data.
            iteration: Seeds the minibatch shuffling (with `config.minibatches` > 1), so that a
                resumed run repeats it.

        Returns:
            The value and policy losses, the KL (before the step) and clip fraction of the last
            step.
        """
        cfg, n = self.config, batch.observations.shape[0]
        old_log_prob = self.policy.log_prob(
            self.evaluate(self.policy, batch.observations), batch.actions
        )
        generator = torch.Generator().manual_seed(iteration)
        metrics: dict[str, float] = {}
        for _ in range(cfg.epochs):
            if cfg.minibatches == 1:
                parts: list[torch.Tensor | slice] = [slice(None)]
            else:
                parts = list(torch.randperm(n, generator=generator).chunk(cfg.minibatches))
            for rows in parts:
                size = n if isinstance(rows, slice) else int(rows.shape[0])
                value_loss = self._value_step(batch, rows, size)
                metrics = {
                    "loss/value": value_loss,
                    **self._policy_step(batch, old_log_prob, rows, size),
                }
        return metrics
