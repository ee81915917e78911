"""Correctness check of hoic's PPO trainer: Gymnasium's Hopper-v5, hoic against
stable-baselines3 (SB3) PPO with the same sample budget and hyperparameters, several seeds each.

Both libraries train on ``Hopper-v5`` (1000-step time limit, actions clipped to [-1, 1] before
the env sees them: SB3 clips them itself, hoic's runs get `gymnasium.wrappers.ClipAction`, as
Hopper's control cost is computed on the action it is given). Settings, equal wherever the two
libraries allow:

==========================  ===================================  ==============================
setting                     hoic (`TrainConfig`, `PPOConfig`)    SB3 (`PPO`)
==========================  ===================================  ==============================
samples per iteration       2048: workers=2, envs_per_worker=1   2048: 2 envs × n_steps=1024
epochs × minibatches        10 × 32 shuffled minibatches of 64   n_epochs=10, batch_size=64
γ, GAE λ, clip ε            0.99, 0.95, 0.2                      0.99, 0.95, 0.2 (no value clip)
learning rates              3e-4 policy, 3e-4 value (Adam)       3e-4, one Adam (eps 1e-8)
gradient-norm clip          0.5 (policy step)                    0.5 (joint policy+value step)
networks                    separate MLPs (64, 64), GELU         net_arch pi=[64,64] vf=[64,64],
                                                                 GELU
initialisation              PyTorch default, heads ×0.1, bias 0  ortho_init=False, heads ×0.1,
                                                                 bias 0 (set after building)
action std                  fixed, log σ = --log-std (-0.5)      log_std_init=--log-std, frozen
                                                                 (``--sb3-learned-std``: learned)
entropy bonus               none                                 ent_coef=0
observations                running normaliser, clip ±10         VecNormalize(norm_obs=True,
                                                                 norm_reward=False, clip_obs=10)
time-limit truncation       bootstrapped (end_bonus=False)       bootstrapped (SB3's default)
precision                   float32                              float32
==========================  ===================================  ==============================

SB3 has no fixed-std option: its log σ is a learned parameter, frozen here with
``requires_grad_(False)`` (Adam then skips it), so both policies are N(μ(o), σ²I) with the same
σ. Differences that remain, by design of the two libraries:

- hoic normalises advantages over the whole batch, SB3 per minibatch;
- hoic takes a value step (MSE) and then a policy step with two optimisers, clipping only the
  policy's gradient; SB3 takes one step on policy loss + 0.5 × value MSE and clips the joint
  gradient norm (a large value gradient thus also shrinks the policy step);
- hoic's normaliser is updated with each whole batch after the update, SB3's at every step;
- hoic resets every env at the start of each iteration (a collection is a function of the
  weights, the seed and the iteration, which makes resuming exact); each env steps 1024 ≥ 1000
  steps per iteration, so a full-length episode still fits, while SB3's episodes run on across
  rollouts;
- hoic's rollout workers are two processes stepping in parallel; SB3 steps its two envs in turn
  (`DummyVecEnv`). The learner and SB3 use one PyTorch thread (the networks are tiny).

Each run is evaluated the same way at the end: the mean undiscounted return of ``--episodes``
episodes of the deterministic policy (the mean action, clipped to [-1, 1]) with the final
observation normaliser, on resets seeded 10_000, 10_001, ... for every run. Also reported: the
training return of the last iteration (mean undiscounted return of the episodes that ended
during its collection, with exploration noise) and the wall time of each run's training.

Runs go to ``OUT/hoic/seed_N`` (hoic's run folder, ``progress.csv``) and ``OUT/sb3/seed_N``
(``progress.csv`` with the same first columns, ``model.zip``, ``vecnormalize.pkl``); the table is
printed and written to ``OUT/table.md``, the numbers to ``--json`` (default
``OUT/results.json``). Needs ``stable-baselines3`` and Gymnasium's MuJoCo envs
(``gymnasium[mujoco]``, which brings ``imageio``).

    python benchmarks/ppo_hopper.py [--samples 300000] [--seeds 3] [--out DIR] [--json FILE]
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium.wrappers import ClipAction
from numpy.typing import NDArray

from hoic.policy import Policy
from hoic.train import PPOConfig, Precision, TrainConfig
from hoic.train.export import export_policy

ENV_ID = "Hopper-v5"
EVAL_SEED = 10_000
ENVS = 2
SAMPLES_PER_ITERATION = 2048
MINIBATCH = 64
EPOCHS = 10
GAMMA = 0.99
GAE_LAMBDA = 0.95
CLIP = 0.2
LEARNING_RATE = 3e-4
MAX_GRAD_NORM = 0.5
HIDDEN = (64, 64)
OBSERVATION_CLIP = 10.0
HEAD_SCALE = 0.1

Action = Callable[[NDArray[np.float64]], NDArray[np.float32]]
"""The deterministic action of a raw observation."""


def make_training_env() -> gym.Env:
    """Hopper with its actions clipped to the action space (hoic's rollouts do not clip)."""
    return ClipAction(gym.make(ENV_ID))


def evaluate(act: Action, episodes: int) -> list[float]:
    """Undiscounted returns of `episodes` episodes of a deterministic policy.

    Args:
        act: The action of a raw observation.
        episodes: Episodes to run (reset seeds ``EVAL_SEED + k``).

    Returns:
        The return of each episode.
    """
    env = make_training_env()
    returns = []
    for k in range(episodes):
        obs, _ = env.reset(seed=EVAL_SEED + k)
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(np.clip(act(obs), -1.0, 1.0))
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    env.close()
    return returns


def last_training_return(progress: Path) -> float:
    """The ``episode_return`` of the last row of a ``progress.csv`` (NaN when it has none)."""
    with open(progress, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    return float(rows[-1]["episode_return"]) if rows else math.nan


# ------------------------------------------------------------------------------------ hoic


def hoic_config(samples: int, seed: int, log_std: float) -> TrainConfig:
    """The hoic run of one seed (see the module docstring)."""
    ppo = PPOConfig(
        samples_per_iteration=SAMPLES_PER_ITERATION,
        epochs=EPOCHS,
        minibatches=SAMPLES_PER_ITERATION // MINIBATCH,
        gamma=GAMMA,
        gae_lambda=GAE_LAMBDA,
        clip=CLIP,
        log_std=log_std,
        policy_hidden=HIDDEN,
        value_hidden=HIDDEN,
        policy_lr=LEARNING_RATE,
        value_lr=LEARNING_RATE,
        max_grad_norm=MAX_GRAD_NORM,
        end_bonus=False,
        observation_clip=OBSERVATION_CLIP,
        precision=Precision.FLOAT32,
    )
    return TrainConfig(
        ppo=ppo, samples=samples, workers=ENVS, envs_per_worker=1, seed=seed, checkpoint_every=50
    )


def hoic_policy(run_dir: Path) -> Action:
    """The deterministic policy of a hoic run's latest checkpoint, exported as a user would
    (`hoic.train.export.export_policy`), with its normaliser."""
    _, meta = export_policy(run_dir, run_dir / "policy")
    policy = Policy.load(meta)

    def act(obs: NDArray[np.float64]) -> NDArray[np.float32]:
        return policy.act(obs[None])[0]

    return act


def run_hoic(run_dir: Path, samples: int, seed: int, log_std: float, episodes: int) -> dict:
    """Trains and evaluates one hoic seed; returns its numbers."""
    from hoic.train.trainer import train_env

    config = hoic_config(samples, seed, log_std)
    tic = time.perf_counter()
    result = train_env(make_training_env, ENV_ID, run_dir, config, progress=False)
    wall = time.perf_counter() - tic
    returns = evaluate(hoic_policy(run_dir), episodes)
    return {
        "eval_return": float(np.mean(returns)),
        "train_return": last_training_return(run_dir / "progress.csv"),
        "wall_s": wall,
        "samples": result.samples,
        "iterations": result.iterations,
    }


# ------------------------------------------------------------------------------------- SB3


def run_sb3(
    run_dir: Path, samples: int, seed: int, log_std: float, learned_std: bool, episodes: int
) -> dict:
    """Trains and evaluates one SB3 seed; returns its numbers."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    class RolloutLog(BaseCallback):
        """Writes one ``progress.csv`` row per rollout (the episodes that ended in it)."""

        def __init__(self, path: Path) -> None:
            super().__init__()
            self.path, self.rows = path, []
            self.returns: list[float] = []
            self.lengths: list[float] = []
            self.start = time.perf_counter()

        def _on_rollout_start(self) -> None:
            self.returns, self.lengths = [], []

        def _on_step(self) -> bool:
            for info in self.locals["infos"]:
                if "episode" in info:
                    self.returns.append(float(info["episode"]["r"]))
                    self.lengths.append(float(info["episode"]["l"]))
            return True

        def _on_rollout_end(self) -> None:
            self.rows.append(
                {
                    "iteration": len(self.rows) + 1,
                    "samples": self.num_timesteps,
                    "wall_s": round(time.perf_counter() - self.start, 3),
                    "episode_length": np.mean(self.lengths) if self.lengths else math.nan,
                    "episode_return": np.mean(self.returns) if self.returns else math.nan,
                }
            )

        def _on_training_end(self) -> None:
            with open(self.path, "w", newline="", encoding="utf-8") as f:
                out = csv.DictWriter(f, fieldnames=list(self.rows[0]))
                out.writeheader()
                out.writerows(self.rows)

    run_dir.mkdir(parents=True)
    venv = VecNormalize(
        make_vec_env(ENV_ID, n_envs=ENVS, seed=seed),
        norm_obs=True,
        norm_reward=False,
        clip_obs=OBSERVATION_CLIP,
        gamma=GAMMA,
    )
    model = PPO(
        "MlpPolicy",
        venv,
        learning_rate=LEARNING_RATE,
        n_steps=SAMPLES_PER_ITERATION // ENVS,
        batch_size=MINIBATCH,
        n_epochs=EPOCHS,
        gamma=GAMMA,
        gae_lambda=GAE_LAMBDA,
        clip_range=CLIP,
        ent_coef=0.0,
        vf_coef=0.5,
        max_grad_norm=MAX_GRAD_NORM,
        policy_kwargs={
            "net_arch": {"pi": list(HIDDEN), "vf": list(HIDDEN)},
            "activation_fn": torch.nn.GELU,
            "log_std_init": log_std,
            "ortho_init": False,
            "optimizer_kwargs": {"eps": 1e-8},
        },
        seed=seed,
        device="cpu",
        verbose=0,
    )
    with torch.no_grad():
        for head in (model.policy.action_net, model.policy.value_net):
            head.weight.mul_(HEAD_SCALE)
            head.bias.zero_()
    if not learned_std:
        model.policy.log_std.requires_grad_(False)
    tic = time.perf_counter()
    model.learn(total_timesteps=samples, callback=RolloutLog(run_dir / "progress.csv"))
    wall = time.perf_counter() - tic
    model.save(run_dir / "model.zip")
    venv.save(str(run_dir / "vecnormalize.pkl"))

    def act(obs: NDArray[np.float64]) -> NDArray[np.float32]:
        action, _ = model.predict(venv.normalize_obs(obs), deterministic=True)
        return action

    returns = evaluate(act, episodes)
    return {
        "eval_return": float(np.mean(returns)),
        "train_return": last_training_return(run_dir / "progress.csv"),
        "wall_s": wall,
        "samples": int(model.num_timesteps),
        "iterations": int(model.num_timesteps // SAMPLES_PER_ITERATION),
        "final_std": float(torch.exp(model.policy.log_std).mean()),
    }


# ----------------------------------------------------------------------------------- report


def _mean_std(values: list[float]) -> tuple[float, float]:
    """Mean and standard deviation over seeds (n − 1; 0 for one seed)."""
    array = np.asarray(values, dtype=float)
    std = float(array.std(ddof=1)) if len(array) > 1 else 0.0
    return float(array.mean()), std


def summarise(runs: list[dict]) -> dict[str, Any]:
    """The JSON entry of one library."""
    returns = [r["eval_return"] for r in runs]
    train = [r["train_return"] for r in runs]
    mean, std = _mean_std(returns)
    train_mean, train_std = _mean_std(train)
    return {
        "returns": returns,
        "mean": mean,
        "std": std,
        "wall_s": [r["wall_s"] for r in runs],
        "train_returns": train,
        "train_mean": train_mean,
        "train_std": train_std,
        "samples_trained": [r["samples"] for r in runs],
        "iterations": [r["iterations"] for r in runs],
    }


def table(results: dict[str, Any], episodes: int) -> str:
    """The Markdown table of the results."""
    lines = [
        f"{ENV_ID}, {results['samples']:,} samples, seeds {results['seeds']}; eval: mean return "
        f"of {episodes} deterministic episodes; train: last iteration's episodes (with noise)",
        "",
        "| library | seed | eval return | train return | wall s |",
        "| --- | --- | ---: | ---: | ---: |",
    ]
    for name in ("hoic", "sb3"):
        entry = results[name]
        for seed, ret, train, wall in zip(
            results["seeds"], entry["returns"], entry["train_returns"], entry["wall_s"], strict=True
        ):
            lines.append(f"| {name} | {seed} | {ret:.1f} | {train:.1f} | {wall:.0f} |")
        wall_mean = float(np.mean(entry["wall_s"]))
        lines.append(
            f"| **{name}** | mean ± std | **{entry['mean']:.1f} ± {entry['std']:.1f}** | "
            f"{entry['train_mean']:.1f} ± {entry['train_std']:.1f} | {wall_mean:.0f} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    """Runs the comparison and reports it."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=300_000, help="training samples per run")
    parser.add_argument("--seeds", type=int, default=3, help="seeds per library (1, 2, ...)")
    parser.add_argument("--out", type=Path, default=Path("runs/ppo_hopper"), help="run folder")
    parser.add_argument("--json", type=Path, default=None, help="results (OUT/results.json)")
    parser.add_argument("--episodes", type=int, default=10, help="evaluation episodes per run")
    parser.add_argument("--log-std", type=float, default=-0.5, help="log σ of the action noise")
    parser.add_argument(
        "--sb3-learned-std", action="store_true", help="let SB3 learn its log σ (its default)"
    )
    args = parser.parse_args()
    torch.set_num_threads(1)
    seeds = list(range(1, args.seeds + 1))
    folders = [args.out / lib / f"seed_{s}" for lib in ("hoic", "sb3") for s in seeds]
    taken = [str(f) for f in folders if f.exists() and any(f.iterdir())]
    if taken:
        raise SystemExit(f"{', '.join(taken)} already hold runs; choose another --out")
    runs: dict[str, list[dict]] = {"hoic": [], "sb3": []}
    for seed in seeds:
        run = run_hoic(
            args.out / "hoic" / f"seed_{seed}", args.samples, seed, args.log_std, args.episodes
        )
        runs["hoic"].append(run)
        print(f"hoic seed {seed}: {json.dumps(run)}", flush=True)
    for seed in seeds:
        run = run_sb3(
            args.out / "sb3" / f"seed_{seed}",
            args.samples,
            seed,
            args.log_std,
            args.sb3_learned_std,
            args.episodes,
        )
        runs["sb3"].append(run)
        print(f"sb3 seed {seed}: {json.dumps(run)}", flush=True)
    results = {
        "env": ENV_ID,
        "samples": args.samples,
        "seeds": seeds,
        "episodes": args.episodes,
        "hyperparameters": {
            "hoic": asdict(hoic_config(args.samples, seeds[0], args.log_std).ppo),
            "sb3_learned_std": args.sb3_learned_std,
        },
        "hoic": summarise(runs["hoic"]),
        "sb3": summarise(runs["sb3"]),
    }
    for run in runs["sb3"]:
        results["sb3"].setdefault("final_std", []).append(run["final_std"])
    markdown = table(results, args.episodes)
    print()
    print(markdown, end="")
    (args.out / "table.md").write_text(markdown, encoding="utf-8")
    json_path = args.json or args.out / "results.json"
    json_path.parent.mkdir(parents=True, exist_ok=True)
    json_path.write_text(json.dumps(results, indent=1, default=str), encoding="utf-8")


if __name__ == "__main__":
    main()
