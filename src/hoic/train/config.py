"""Training configuration: PPO (paper and authors' code, `docs/train.md`), workers, schedule."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field, replace

from hoic.envs.config import EnvConfig
from hoic.errors import ConfigError


class Precision(enum.Enum):
    """Arithmetic of the PPO update's matrix products (the weights stay float32).

    Attributes:
        AUTO: bfloat16 where the CPU multiplies bfloat16 natively (AMX or AVX512-BF16) or on a
            GPU, else float32 (`hoic.train.ppo.native_bfloat16_cpu`).
        FLOAT32: float32 throughout.
        BFLOAT16: bfloat16 autocast of the networks' layers.
    """

    AUTO = "auto"
    FLOAT32 = "float32"
    BFLOAT16 = "bfloat16"


class Backend(enum.Enum):
    """Where the rollout workers run.

    Attributes:
        LOCAL: Processes on this machine.
        RAY: Ray actors on a cluster (`TrainConfig.ray_address`).
    """

    LOCAL = "local"
    RAY = "ray"


@dataclass(frozen=True)
class PPOConfig:
    """PPO as in the authors' code, but one pass over each batch in ten minibatches instead
    of their five full-batch epochs (`docs/train.md`: the same learning check learns more per
    sample, at a fifth of the update's arithmetic; ``epochs=5, minibatches=1`` is theirs).

    Attributes:
        samples_per_iteration: Transitions collected per update (split over the envs).
        epochs: Optimisation passes over the batch per update.
        minibatches: Steps per epoch: 1 is the authors' full-batch epoch (one value step, then
            one policy step); more shuffles the batch into that many minibatches, each with a
            value and a policy step.
        gamma: Discount.
        gae_lambda: GAE λ.
        clip: PPO ratio clip ε.
        log_std: Fixed log standard deviation of the Gaussian policy (every action entry).
        policy_hidden: Hidden layer widths of the policy MLP (GELU after each).
        value_hidden: Hidden layer widths of the value MLP.
        policy_lr: Adam learning rate of the policy.
        value_lr: Adam learning rate of the value function.
        max_grad_norm: Gradient-norm clip of the policy step.
        end_bonus: Reward added when an episode reaches the end of its sequence, as the average
            step reward of the previous iteration × γ/(1−γ) (the authors'); the episode then ends
            without bootstrapping. False bootstraps the value there instead.
        observation_clip: The normalised observation is clipped to ± this.
        chunk_size: Rows per forward/backward chunk (gradients accumulate over the full batch).
        precision: Arithmetic of the update.
    """

    samples_per_iteration: int = 50_000
    epochs: int = 1
    minibatches: int = 10
    gamma: float = 0.95
    gae_lambda: float = 0.95
    clip: float = 0.2
    log_std: float = -2.3
    policy_hidden: tuple[int, ...] = (256, 256)
    value_hidden: tuple[int, ...] = (256, 256)
    policy_lr: float = 5e-5
    value_lr: float = 3e-4
    max_grad_norm: float = 40.0
    end_bonus: bool = True
    observation_clip: float = 5.0
    chunk_size: int = 8192
    precision: Precision = Precision.AUTO

    def __post_init__(self) -> None:
        checks = {
            "samples_per_iteration": self.samples_per_iteration >= 1,
            "epochs": self.epochs >= 1,
            "minibatches": self.minibatches >= 1,
            "gamma": 0.0 <= self.gamma < 1.0,
            "gae_lambda": 0.0 <= self.gae_lambda <= 1.0,
            "clip": self.clip > 0.0,
            "log_std": math.isfinite(self.log_std),
            "policy_lr": self.policy_lr > 0.0,
            "value_lr": self.value_lr > 0.0,
            "max_grad_norm": self.max_grad_norm > 0.0,
            "observation_clip": self.observation_clip > 0.0,
            "chunk_size": self.chunk_size >= 1,
            "policy_hidden": all(w >= 1 for w in self.policy_hidden),
            "value_hidden": all(w >= 1 for w in self.value_hidden),
        }
        for name, ok in checks.items():
            if not ok:
                raise ConfigError(f"PPOConfig.{name} = {getattr(self, name)!r} is out of range")


@dataclass(frozen=True)
class CompensationDecay:
    """The compensation curriculum as fractions of a run's iterations: the compensation
    wrench's scale is 1 until `start`, falls linearly to `floor` at `end` and stays there. The
    trainer turns it into the env's `Curriculum.compensation_*` iterations (`TrainConfig.run_env`).

    Attributes:
        start: Fraction of the iterations where the decay begins (0–1).
        end: Fraction where the floor is reached (start–1).
        floor: The final factor (0–1; 0: the policy ends without compensation).
    """

    start: float = 0.25
    end: float = 0.75
    floor: float = 0.0

    def __post_init__(self) -> None:
        if not (0.0 <= self.start <= self.end <= 1.0 and 0.0 <= self.floor <= 1.0):
            raise ConfigError(
                f"CompensationDecay(start={self.start}, end={self.end}, floor={self.floor}) is "
                "invalid; use 0 ≤ start ≤ end ≤ 1 and a floor in [0, 1]"
            )


@dataclass(frozen=True)
class TrainConfig:
    """A training run.

    Attributes:
        ppo: The PPO settings.
        env: The imitation env (its curriculum is driven by the iteration count).
        samples: Total transitions to train on (the run stops after the iteration that
            reaches it).
        workers: Rollout worker processes (or Ray actors).
        envs_per_worker: Envs each worker steps in turn; their policy queries form one batch.
        seed: Seeds the networks, the envs and the exploration noise.
        checkpoint_every: Iterations between checkpoints (one is also written at exit).
        backend: Where the workers run.
        ray_address: The Ray cluster to join (`ray.init(address=...)`). None follows Ray's own
            rules: ``RAY_ADDRESS``, else a cluster started on this machine with ``ray start``,
            else a new local instance. An already initialised Ray is used as it is.
        compensation_decay: The compensation curriculum over the run (None: the env's own
            `Curriculum.compensation_*` values). By default the compensation falls from full to
            none between 25 % and 75 % of the run: the physics experiment's best configuration
            (docs/physics_experiment.md: contact support 0.98 and Phys. ratio 97.6 % on the box
            test sequences, against 0.03 and 82.5 % with the compensation always on).
    """

    ppo: PPOConfig = field(default_factory=PPOConfig)
    env: EnvConfig = field(default_factory=EnvConfig)
    samples: int = 2_000_000
    workers: int = 2
    envs_per_worker: int = 8
    seed: int = 1
    checkpoint_every: int = 10
    backend: Backend = Backend.LOCAL
    ray_address: str | None = None
    compensation_decay: CompensationDecay | None = field(default_factory=CompensationDecay)

    def __post_init__(self) -> None:
        for name in ("samples", "workers", "envs_per_worker", "checkpoint_every"):
            if getattr(self, name) < 1:
                raise ConfigError(f"TrainConfig.{name} = {getattr(self, name)} must be ≥ 1")

    @property
    def steps_per_env(self) -> int:
        """Steps each env takes per iteration (the batch is rounded up to fill every env)."""
        envs = self.workers * self.envs_per_worker
        return -(-self.ppo.samples_per_iteration // envs)

    @property
    def batch_size(self) -> int:
        """Transitions per iteration."""
        return self.steps_per_env * self.workers * self.envs_per_worker

    @property
    def iterations(self) -> int:
        """Iterations of the run (the last one reaches `samples`)."""
        return -(-self.samples // self.batch_size)

    def extended(self, samples: int) -> TrainConfig:
        """This run with a new budget of `samples`, its compensation decay kept at the same
        iterations.

        `compensation_decay` is planned as fractions of the run, so a run continued to a larger
        budget would otherwise re-plan it, and a finished run's compensation would come back
        (at twice the samples, a decay planned over 25–75 % of the run would be back at half
        strength).

        Raises:
            ConfigError: The new budget ends the run before its decay does.
        """
        decay = self.compensation_decay
        longer = replace(self, samples=samples)
        if decay is None:
            return longer
        start = round(decay.start * self.iterations)
        end = round(decay.end * self.iterations)
        if end > longer.iterations:
            raise ConfigError(
                f"samples = {samples:,} ends the run at iteration {longer.iterations}, before its "
                f"compensation decay ends at iteration {end}; give more samples or start a new run"
            )
        # Whole iterations over the new count, so that `run_env` rounds back to them exactly.
        kept = replace(decay, start=start / longer.iterations, end=end / longer.iterations)
        return replace(longer, compensation_decay=kept)

    @property
    def run_env(self) -> EnvConfig:
        """`env` with `compensation_decay` turned into curriculum iterations of this run: what
        the envs train with and what an exported policy refines with."""
        decay = self.compensation_decay
        if decay is None:
            return self.env
        iterations = self.iterations
        curriculum = replace(
            self.env.curriculum,
            compensation_start=round(decay.start * iterations),
            compensation_end=round(decay.end * iterations),
            compensation_floor=decay.floor,
        )
        return replace(self.env, curriculum=curriculum)
