"""Rollout workers: each steps a few envs with a local copy of the policy and returns whole
segments (never one message per step).

An iteration's collection is a pure function of the policy weights, the normaliser, the run's
seed and the iteration number: every iteration starts each env with a reset seeded from
``(seed, iteration, worker)`` (later resets continue the env's own generator; seeding each one
would cost ~0.1 ms) and draws the exploration noise from the same generator. That is
what makes `--resume` exact without saving simulator states.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
import torch
from numpy.typing import NDArray
from threadpoolctl import threadpool_limits

from hoic.envs.layout import ERROR_NAMES
from hoic.envs.reward import REWARD_TERMS
from hoic.envs.termination import TERMINATION_REASONS
from hoic.train.config import TrainConfig
from hoic.train.inference import load_weights, numpy_mlp
from hoic.train.memory import retain_freed_memory
from hoic.train.networks import GaussianPolicy
from hoic.train.normalizer import RunningNormalizer

LOGGED_INFO = (
    *REWARD_TERMS,
    *ERROR_NAMES,
    "residual_force",
    "residual_torque",
    "num_contacts",
    "comp_share",
    "contact_support",
    "compensation_factor",
)
"""`info` entries whose per-step means a segment reports."""
ENDINGS = (*TERMINATION_REASONS, "nan", "warning", "terminated", "end_of_sequence")
"""Ways an episode ends; a segment counts each (``terminated``: an env that names no reason)."""


class _StepLog:
    """Steps one env and sums its `LOGGED_INFO` values over the steps of a segment.

    An unwrapped `HOImitationEnv` is stepped by `step_record`, whose record is summed as one
    array (building and reading `step`'s info dict of ~40 entries cost ~12 µs of a ~400 µs
    step); any other env by `step`, summing its info dict.
    """

    def __init__(self, env: gym.Env) -> None:
        self.env = env
        self.ok_steps = 0  # steps with a record (not a simulation failure)
        self.step_record = getattr(env, "step_record", None) if env is env.unwrapped else None
        if self.step_record is None:
            self.info_sums = dict.fromkeys(LOGGED_INFO, 0.0)
            return
        names = env.record_names
        self.record_sums = np.zeros(len(names))
        self.record_at = {key: names.index(key) for key in LOGGED_INFO if key in names}

    def step(
        self, action: NDArray[np.float32]
    ) -> tuple[NDArray[np.float32], float, bool, bool, str | None]:
        """Steps the env; returns observation, reward, terminated, truncated and the
        termination reason (None where the env names none)."""
        if self.step_record is None:
            obs, reward, term, trunc, info = self.env.step(action)
            sums = self.info_sums
            for key in LOGGED_INFO:
                sums[key] += info.get(key, 0.0)
            return obs, float(reward), bool(term), bool(trunc), info.get("termination")
        obs, reward, term, trunc, reason, record = self.step_record(action)
        if record is not None:
            self.record_sums += record
            self.ok_steps += 1
        return obs, reward, term, trunc, reason

    def sums(self) -> dict[str, float]:
        """The summed values of every `LOGGED_INFO` key (0 for those the env never gave)."""
        if self.step_record is None:
            return self.info_sums
        sums = dict.fromkeys(LOGGED_INFO, 0.0)
        for key, at in self.record_at.items():
            sums[key] = float(self.record_sums[at])
        # the curriculum sets the factor before a segment, never during it
        sums["compensation_factor"] = self.ok_steps * float(self.env.compensation_factor)
        return sums


EnvFactory = Callable[[], gym.Env]
"""Builds one env (picklable, e.g. a `functools.partial` of `HOImitationEnv`). A factory with a
``make(slot)`` method gets each env's slot (worker index × envs per worker + the env's), so that
it can spread different data over the envs (`hoic.train.trainer.ImitationEnvFactory`)."""


@dataclass
class Segment:
    """What one worker collected in one iteration: T steps of each of its M envs.

    Attributes:
        observations: Raw observations before each step (T, M, O), float32.
        actions: The sampled actions, before the env's clipping (T, M, A), float32.
        rewards: (T, M).
        terminated: The step ended the episode by failure (T, M).
        truncated: The step reached the end of the sequence (T, M).
        final_observations: The observation after the last step (M, O), for bootstrapping.
        truncation_index: (step, env) of each truncation (K, 2).
        truncation_observations: The observation each truncation ended on (K, O).
        stats: Sums for logging: ``info/<key>`` sums over steps, ``end/<reason>`` counts,
            ``episodes``, ``episode_length`` and ``episode_return`` sums over finished episodes,
            ``seconds`` the collection's wall time.
    """

    observations: NDArray[np.float32]
    actions: NDArray[np.float32]
    rewards: NDArray[np.float64]
    terminated: NDArray[np.bool_]
    truncated: NDArray[np.bool_]
    final_observations: NDArray[np.float32]
    truncation_index: NDArray[np.int64]
    truncation_observations: NDArray[np.float32]
    stats: dict[str, float] = field(default_factory=dict)


def iteration_generator(seed: int, iteration: int, worker: int) -> np.random.Generator:
    """The generator of one worker's resets and noise in one iteration."""
    return np.random.default_rng(np.random.SeedSequence([seed, iteration, worker]))


class RolloutWorker:
    """Steps `envs_per_worker` envs with a local copy of the policy.

    Envs with a ``set_curriculum_iteration`` method (`HOImitationEnv`) get the iteration at
    every collection.

    Args:
        make_env: Builds one env (Box observations and actions).
        config: The run's configuration.
        index: This worker's number (0-based; part of its seeds).
    """

    def __init__(self, make_env: EnvFactory, config: TrainConfig, index: int) -> None:
        torch.set_num_threads(1)
        threadpool_limits(1)  # one core per worker: BLAS must not spread the forward pass
        retain_freed_memory()
        self.config = config
        self.index = index
        count = config.envs_per_worker
        make = getattr(make_env, "make", None)
        slots = range(index * count, (index + 1) * count)
        self.envs = [make(slot) if make else make_env() for slot in slots]
        obs_size = int(self.envs[0].observation_space.shape[0])
        self.num_actions = int(self.envs[0].action_space.shape[0])
        self.policy = GaussianPolicy(
            obs_size, self.num_actions, config.ppo.policy_hidden, config.ppo.log_std
        )
        self.policy.eval()
        self.mean = numpy_mlp(self.policy.mean)
        self.normalizer = RunningNormalizer(obs_size, config.ppo.observation_clip)

    @property
    def transition_shapes(self) -> tuple[tuple[int, int, int], tuple[int, int, int]]:
        """The shapes of a segment's observations (T, M, O) and actions (T, M, A)."""
        steps, m = self.config.steps_per_env, len(self.envs)
        return (steps, m, self.normalizer.mean.shape[0]), (steps, m, self.num_actions)

    def collect(
        self,
        policy_state: dict[str, NDArray],
        normalizer_state: dict[str, NDArray],
        iteration: int,
        out: tuple[NDArray[np.float32], NDArray[np.float32]] | None = None,
    ) -> Segment:
        """Collects `config.steps_per_env` steps of every env with the given policy.

        Args:
            policy_state: The policy's `state_dict` as numpy arrays.
            normalizer_state: The normaliser's `state()`.
            iteration: The iteration number (seeds, curriculum).
            out: Float32 arrays of `transition_shapes` to write the observations and actions
                into (the segment then holds them) instead of new ones.
        """
        started = time.perf_counter()
        self.policy.load_state_dict({k: torch.from_numpy(v) for k, v in policy_state.items()})
        load_weights(self.mean, self.policy.mean)
        self.normalizer.load_state(normalizer_state)
        steps, envs = self.config.steps_per_env, self.envs
        m = len(envs)
        obs_size = self.normalizer.mean.shape[0]
        num_actions = self.num_actions
        if out is None:
            observations = np.empty((steps, m, obs_size), dtype=np.float32)
            actions = np.empty((steps, m, num_actions), dtype=np.float32)
        else:
            observations, actions = out
        rewards = np.zeros((steps, m))
        terminated = np.zeros((steps, m), dtype=bool)
        truncated = np.zeros((steps, m), dtype=bool)
        trunc_index: list[tuple[int, int]] = []
        trunc_obs: list[NDArray[np.float32]] = []
        stats = dict.fromkeys([f"info/{k}" for k in LOGGED_INFO], 0.0)
        stats.update(dict.fromkeys([f"end/{k}" for k in ENDINGS], 0.0))
        stats.update(episodes=0.0, episode_length=0.0, episode_return=0.0)
        rng = iteration_generator(self.config.seed, iteration, self.index)
        std = float(np.exp(self.config.ppo.log_std))
        current = np.empty((m, obs_size), dtype=np.float32)
        lengths = [0] * m
        returns = [0.0] * m
        logs = [_StepLog(env) for env in envs]
        for k, env in enumerate(envs):
            curriculum = getattr(env.unwrapped, "set_curriculum_iteration", None)
            if curriculum is not None:
                curriculum(iteration)
            current[k], _ = env.reset(seed=int(rng.integers(1 << 63)))
        step_rewards = [0.0] * m
        for t in range(steps):
            observations[t] = current
            mean = self.mean(self.normalizer.normalize(current))
            action = mean + std * rng.standard_normal(mean.shape).astype(np.float32)
            actions[t] = action
            for k, log in enumerate(logs):
                obs, reward, term, trunc, reason = log.step(action[k])
                step_rewards[k] = reward
                lengths[k] += 1
                returns[k] += reward
                if term or trunc:
                    trunc = trunc and not term  # a failure is never bootstrapped
                    terminated[t, k], truncated[t, k] = term, trunc
                    ending = (reason or "terminated") if term else "end_of_sequence"
                    stats[f"end/{ending}"] += 1.0
                    stats["episodes"] += 1.0
                    stats["episode_length"] += lengths[k]
                    stats["episode_return"] += returns[k]
                    lengths[k], returns[k] = 0, 0.0
                    if trunc:
                        trunc_index.append((t, k))
                        trunc_obs.append(obs)
                    obs, _ = log.env.reset()  # the env's generator, seeded above, goes on
                current[k] = obs
            rewards[t] = step_rewards
        for log in logs:
            for key, value in log.sums().items():
                stats[f"info/{key}"] += value
        stats["steps"] = float(steps * m)
        stats["seconds"] = time.perf_counter() - started
        return Segment(
            observations=observations,
            actions=actions,
            rewards=rewards,
            terminated=terminated,
            truncated=truncated,
            final_observations=current.copy(),
            truncation_index=np.array(trunc_index, dtype=np.int64).reshape(-1, 2),
            truncation_observations=np.array(trunc_obs, dtype=np.float32).reshape(-1, obs_size),
            stats=stats,
        )
