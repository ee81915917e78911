"""Rollout collection with TorchRL's collectors against hoic's rollout workers, same env.

Both collect transitions of the imitation env (box, the first bundled test sequence's tracker
input, ground truth stripped) with the same policy network (617-256-256-32, GELU, Gaussian with
a fixed std), the policy inside the collecting processes:

- TorchRL: `torchrl.collectors.Collector` (one process) and `MultiSyncCollector` (two worker
  processes) over `GymWrapper(HOImitationEnv)`, with a `ProbabilisticActor`;
- hoic: `RolloutWorker` (one process, 8 envs, batched forward) and `LocalPool` (two workers).

Reported: samples/s after a warm-up batch, and the ratio to hoic's.

    python benchmarks/bench_collectors.py [--samples 24000] [--json OUT]
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import torch
from torch import nn

from hoic.data import load_sequence
from hoic.data.bundled import bundled_sequences
from hoic.io_utils import write_json_atomic
from hoic.train import PPOConfig, TrainConfig
from hoic.train.networks import GaussianPolicy
from hoic.train.normalizer import RunningNormalizer
from hoic.train.rollout import RolloutWorker
from hoic.train.trainer import ImitationEnvFactory
from hoic.train.workers import LocalPool

HIDDEN = (256, 256)


def _sequences() -> list:
    return [dataclasses.replace(load_sequence(bundled_sequences("box")[0]), gt={})]


def make_torchrl_env():
    """One TorchRL-wrapped imitation env (module level: the collectors pickle it)."""
    from torchrl.envs import GymWrapper

    torch.set_num_threads(1)
    return GymWrapper(ImitationEnvFactory("box", _sequences(), TrainConfig().env)())


class MeanAndScale(nn.Module):
    """The policy's mean and its fixed std, as TorchRL's Gaussian actor reads them."""

    def __init__(self) -> None:
        super().__init__()
        self.policy = GaussianPolicy(617, 32, HIDDEN, -2.3)

    def forward(self, observation: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mean = self.policy(observation)
        return mean, torch.full_like(mean, float(torch.exp(torch.tensor(-2.3))))


def torchrl_rate(samples: int, workers: int) -> float:
    """Samples/s of TorchRL's collector with `workers` processes (1: in this process)."""
    from tensordict.nn import TensorDictModule
    from torchrl.collectors import Collector, MultiSyncCollector
    from torchrl.modules import ProbabilisticActor
    from torchrl.modules.distributions import IndependentNormal

    module = TensorDictModule(MeanAndScale(), in_keys=["observation"], out_keys=["loc", "scale"])
    actor = ProbabilisticActor(
        module, in_keys=["loc", "scale"], distribution_class=IndependentNormal
    )
    batch = samples // 4
    if workers == 1:
        collector = Collector(make_torchrl_env, actor, frames_per_batch=batch, total_frames=samples)
    else:
        collector = MultiSyncCollector(
            [make_torchrl_env] * workers, actor, frames_per_batch=batch, total_frames=samples
        )
    stamps, counted = [], 0
    for data in collector:
        stamps.append(time.perf_counter())
        counted += data.numel()
    collector.shutdown()
    return (counted - batch) / (stamps[-1] - stamps[0])


def hoic_rate(samples: int, workers: int) -> float:
    """Samples/s of hoic's rollout workers (1: a `RolloutWorker` in this process)."""
    config = TrainConfig(
        ppo=PPOConfig(samples_per_iteration=samples // 4, policy_hidden=HIDDEN), workers=workers
    )
    factory = ImitationEnvFactory("box", _sequences(), config.env)
    policy = GaussianPolicy(617, 32, HIDDEN, -2.3)
    state = {k: v.numpy() for k, v in policy.state_dict().items()}
    normalizer = RunningNormalizer(617).state()
    if workers == 1:
        worker = RolloutWorker(factory, config, 0)
        collect = lambda i: [worker.collect(state, normalizer, i)]  # noqa: E731
        close = lambda: None  # noqa: E731
    else:
        pool = LocalPool(factory, config)
        collect = lambda i: pool.collect(state, normalizer, i)  # noqa: E731
        close = pool.close
    collect(0)  # warm-up, as TorchRL's first batch
    tic = time.perf_counter()
    counted = sum(sum(s.stats["steps"] for s in collect(i)) for i in range(1, 4))
    close()
    return counted / (time.perf_counter() - tic)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=24000, help="samples per measurement")
    parser.add_argument("--json", default=None, help="write the results to this file")
    args = parser.parse_args()
    rows = []
    for workers in (1, 2):
        ours = hoic_rate(args.samples, workers)
        theirs = torchrl_rate(args.samples, workers)
        rows.append({"workers": workers, "hoic": ours, "torchrl": theirs, "ratio": theirs / ours})
        print(
            f"{workers} process(es): hoic {ours:,.0f} samples/s, TorchRL {theirs:,.0f} "
            f"samples/s (TorchRL / hoic = {theirs / ours:.2f})"
        )
    if args.json:
        write_json_atomic(args.json, {"results": rows}, indent=2)


if __name__ == "__main__":
    main()
