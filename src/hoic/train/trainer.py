"""The training loop: collect with the workers, update with PPO, log, checkpoint, resume."""

from __future__ import annotations

import csv
import json
import logging
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import torch

from hoic.config_io import config_from_dict, config_to_dict
from hoic.data.io import load_sequence, sequence_files
from hoic.data.sequence import Sequence
from hoic.envs import EnvConfig, HOImitationEnv
from hoic.errors import ConfigError, SequenceError
from hoic.io_utils import atomic_path, write_text_atomic
from hoic.train.checkpoint import (
    CheckpointError,
    git_commit,
    latest_checkpoint,
    load_checkpoint,
    numpy_tensors,
    prefixed,
    save_checkpoint,
)
from hoic.train.config import TrainConfig
from hoic.train.memory import retain_freed_memory
from hoic.train.networks import GaussianPolicy, ValueFunction
from hoic.train.normalizer import RunningNormalizer
from hoic.train.ppo import Batch, PPOUpdate, gae
from hoic.train.rollout import ENDINGS, LOGGED_INFO, EnvFactory, Segment
from hoic.train.workers import WorkerPool, start_pool

logger = logging.getLogger(__name__)

PROGRESS_COLUMNS = (
    "iteration",
    "samples",
    "wall_s",
    "samples_per_s",
    "reward",
    "episode_length",
    "episode_return",
    "loss/value",
    "loss/policy",
    "policy/kl",
    "time/collect_s",
    "time/batch_s",
    "time/update_s",
    "info/r_phys",
    "info/residual_force",
    "info/comp_share",
    "info/contact_support",
    "info/compensation_factor",
)
"""Columns of ``progress.csv``."""


def load_training_data(object_name: str, data: str | os.PathLike[str]) -> list[Sequence]:
    """Loads and checks every ``*.npz`` of a folder (or one file) for training.

    Raises:
        SequenceError: The folder is missing or empty, or a file is of another object or
            carries ground truth.
    """
    path = Path(data)
    if path.is_file():
        files = [path]
    elif path.is_dir():
        files = sequence_files(path)
    else:
        raise SequenceError("--data", f"{path} does not exist", "pass a folder of .npz sequences")
    if not files:
        raise SequenceError(
            "--data", f"{path} holds no .npz sequence", "pass a folder made by hoic data synth"
        )
    sequences = []
    for file in files:
        seq = load_sequence(file)
        if seq.object != object_name:
            raise SequenceError(
                f"{file.name}: object",
                f"is {seq.object!r}, training is for {object_name!r}",
                f"pass only {object_name} sequences, or train with --object {seq.object}",
            )
        if seq.has_ground_truth:
            raise SequenceError(
                f"{file.name}: gt_*",
                "the file carries ground truth, which training must never see",
                "train on the benchmark's train split (kinematic input only), or strip the "
                "gt_* fields first",
            )
        sequences.append(seq)
    return sequences


def read_config_file(path: str | os.PathLike[str]) -> TrainConfig:
    """Reads a JSON file of `TrainConfig` overrides (nested tables; unknown keys refused)."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as error:
        raise ConfigError(f"--config {path}: cannot read it ({error.strerror})") from None
    except ValueError as error:
        raise ConfigError(f"--config {path}: not valid JSON ({error})") from None
    return config_from_dict(TrainConfig, data)


PRESETS = Path(__file__).resolve().parent / "presets"
"""Bundled `TrainConfig` override files, one per preset name (``NAME.json``).

``fidelity``: the design of the shipped policies (docs/fidelity.md): the benchmark world's
servos and contact model, no compensation, lead targets, the grip prior, smoothed input, sharp
constant kernels and small residuals. The defaults stay the authors' settings."""


def preset_names() -> tuple[str, ...]:
    """The bundled presets' names."""
    return tuple(sorted(path.stem for path in PRESETS.glob("*.json")))


def preset_config(name: str) -> TrainConfig:
    """The `TrainConfig` of a bundled preset (`PRESETS`).

    Raises:
        ConfigError: No preset has that name.
    """
    if name not in preset_names():
        raise ConfigError(f"preset {name!r} is unknown; use one of {', '.join(preset_names())}")
    return read_config_file(PRESETS / f"{name}.json")


@dataclass(frozen=True)
class TrainResult:
    """What a run did.

    Attributes:
        run_dir: The run folder.
        iterations: Iterations completed (in total, across resumes).
        samples: Transitions trained on (in total).
        checkpoint: The last checkpoint written.
        interrupted: The signal that stopped it (SIGINT: Ctrl-C; SIGTERM: what ``timeout``,
            schedulers and container stops send), or None when it finished.
    """

    run_dir: Path
    iterations: int
    samples: int
    checkpoint: Path | None
    interrupted: signal.Signals | None


def _start_run(run_dir: Path, config: TrainConfig, object_name: str) -> None:
    """Creates a new run folder with its ``config.json``."""
    if run_dir.exists() and any(run_dir.iterdir()):
        raise ConfigError(
            f"--out {run_dir} already holds a run; continue it with --resume or choose a new folder"
        )
    run_dir.mkdir(parents=True, exist_ok=True)
    _write_config(run_dir, config, object_name)


def _decay_floor(config: TrainConfig) -> float | None:
    """The compensation decay's floor (None: no decay); on resume its iterations are the run's
    own, whatever fractions a given config names."""
    return None if config.compensation_decay is None else config.compensation_decay.floor


def _write_config(run_dir: Path, config: TrainConfig, object_name: str) -> None:
    document = {"object": object_name, "config": config_to_dict(config)}
    write_text_atomic(run_dir / "config.json", json.dumps(document, indent=1))


def stored_run_config(run_dir: str | os.PathLike[str]) -> tuple[str, TrainConfig]:
    """The object and the config of the run in `run_dir`, from its ``config.json``.

    Raises:
        CheckpointError: The folder holds no run with a checkpoint, or a broken config.
    """
    config_file = Path(run_dir) / "config.json"
    if latest_checkpoint(Path(run_dir)) is None or not config_file.is_file():
        raise CheckpointError(
            f"--resume: {run_dir} holds no hoic run with a checkpoint; start it without --resume"
        )
    try:
        stored = json.loads(config_file.read_text(encoding="utf-8"))
        return str(stored.get("object")), config_from_dict(TrainConfig, stored["config"])
    except (ValueError, KeyError, TypeError) as error:
        raise CheckpointError(
            f"--resume: {config_file} is not a hoic run config ({error})"
        ) from None


def _resumed_config(run_dir: Path, object_name: str, given: TrainConfig | None) -> TrainConfig:
    """The config of the run to resume; a given config may change `samples` only. The
    compensation decay keeps the run's iterations (`TrainConfig.extended`) and the new plan is
    written to the run's ``config.json``."""
    config_file = run_dir / "config.json"
    stored_object, config = stored_run_config(run_dir)
    if stored_object != object_name:
        raise ConfigError(f"--resume: {run_dir} trains {stored_object!r}, not {object_name!r}")
    if given is None:
        return config
    if replace(given, samples=config.samples, compensation_decay=None) != replace(
        config, compensation_decay=None
    ) or _decay_floor(given) != _decay_floor(config):
        raise ConfigError(
            f"--resume: the given config differs from {config_file} in more than `samples`; "
            "resume without --config, or start a new run"
        )
    if given.samples == config.samples:
        return config
    extended = config.extended(given.samples)
    _write_config(run_dir, extended, object_name)
    return extended


class ImitationEnvFactory:
    """Builds imitation envs; the envs of one hand size share one compiled scene model per
    process.

    An env simulates one hand, so the sequences are grouped by hand size (``meta.hand_scale``)
    and env slot s (the worker's index × envs per worker + the env's) gets group s mod G: with
    at least as many envs as hand sizes, every sequence is trained on.

    Args:
        object_name: The object.
        sequences: The kinematic references.
        config: The env configuration.
    """

    def __init__(self, object_name: str, sequences: list[Sequence], config: EnvConfig) -> None:
        self.object_name, self.sequences, self.config = object_name, sequences, config
        scales = sorted({seq.hand_scale for seq in sequences})
        self.groups = [[s for s in sequences if s.hand_scale == scale] for scale in scales]
        self._models: dict[int, mujoco.MjModel] = {}

    def make(self, slot: int) -> HOImitationEnv:
        """The env of one slot (0-based, over all workers)."""
        group = slot % len(self.groups)
        model = self._models.get(group)
        env = HOImitationEnv(self.object_name, self.groups[group], self.config, model=model)
        self._models[group] = env.scene.model
        return env

    def __call__(self) -> HOImitationEnv:
        return self.make(0)

    def __getstate__(self) -> dict[str, Any]:
        return {**self.__dict__, "_models": {}}  # each process compiles its own


class Trainer:
    """The learner's state and one iteration (see `train`).

    Args:
        name: What is trained (the object; checked on resume).
        config: The run's configuration.
        run_dir: The run folder.
        observations: Observation size.
        actions: Action size.
    """

    def __init__(
        self, name: str, config: TrainConfig, run_dir: Path, observations: int, actions: int
    ) -> None:
        self.object_name, self.config, self.run_dir = name, config, run_dir
        retain_freed_memory()
        torch.manual_seed(config.seed)
        ppo = config.ppo
        self.device = torch.device("cpu")
        self.policy = GaussianPolicy(observations, actions, ppo.policy_hidden, ppo.log_std)
        self.value = ValueFunction(observations, ppo.value_hidden)
        self.update = PPOUpdate(self.policy, self.value, ppo, self.device)
        self.normalizer = RunningNormalizer(observations, ppo.observation_clip)
        self.iteration = 0
        self.samples = 0
        self.wall = 0.0
        self.average_reward = 0.0

    # ---------------------------------------------------------------- checkpoints

    def state_tensors(self) -> dict[str, torch.Tensor]:
        """The tensors of a checkpoint."""
        tensors = {f"policy.{k}": v for k, v in self.policy.state_dict().items()}
        tensors.update({f"value.{k}": v for k, v in self.value.state_dict().items()})
        tensors.update(numpy_tensors("normalizer", self.normalizer.state()))
        tensors["torch_rng"] = torch.get_rng_state()
        return tensors

    def save(self) -> Path:
        """Writes a checkpoint of the state after the last completed iteration."""
        return save_checkpoint(
            self.run_dir,
            iteration=self.iteration,
            tensors=self.state_tensors(),
            optimizers={
                "policy_optimizer": self.update.policy_optimizer.state_dict(),
                "value_optimizer": self.update.value_optimizer.state_dict(),
            },
            state={
                "object": self.object_name,
                "samples": self.samples,
                "wall_s": self.wall,
                "average_reward": self.average_reward,
                "config": config_to_dict(self.config),
                "git_commit": git_commit(),
            },
        )

    def restore(self, folder: Path) -> None:
        """Loads a checkpoint of this run."""
        tensors, optimizers, state = load_checkpoint(folder)
        if state.get("object") != self.object_name:
            raise CheckpointError(
                f"{folder} trains {state.get('object')!r}, not {self.object_name!r}"
            )
        try:
            self.policy.load_state_dict(prefixed(tensors, "policy."))
            self.value.load_state_dict(prefixed(tensors, "value."))
            self.update.policy_optimizer.load_state_dict(optimizers["policy_optimizer"])
            self.update.value_optimizer.load_state_dict(optimizers["value_optimizer"])
        except (RuntimeError, KeyError, ValueError) as error:
            raise CheckpointError(
                f"{folder} does not fit this run's networks ({error}); resume with the run's "
                "own config.json"
            ) from None
        self.normalizer.load_state(
            {k: v.numpy() for k, v in prefixed(tensors, "normalizer.").items()}
        )
        torch.set_rng_state(tensors["torch_rng"])
        self.iteration = int(state["iteration"])
        self.samples = int(state["samples"])
        self.wall = float(state["wall_s"])
        self.average_reward = float(state["average_reward"])

    # ---------------------------------------------------------------- one iteration

    def _batch(self, segments: list[Segment]) -> tuple[Batch, dict[str, float], np.ndarray]:
        """Turns the workers' segments into the update's batch (GAE on the learner); returns
        it, the collection's statistics and the raw observations (N, O)."""
        cfg = self.config.ppo
        obs = np.concatenate([s.observations for s in segments], axis=1)  # (T, E, O)
        steps, envs = obs.shape[:2]
        rewards = np.concatenate([s.rewards for s in segments], axis=1)
        terminated = np.concatenate([s.terminated for s in segments], axis=1)
        truncated = np.concatenate([s.truncated for s in segments], axis=1)
        final = np.concatenate([s.final_observations for s in segments], axis=0)
        norm = self.update.cast_inputs(
            torch.from_numpy(self.normalizer.normalize(obs.reshape(steps * envs, -1)))
        )
        values = self.update.evaluate(self.value, norm).numpy().reshape(steps, envs)
        next_values = np.zeros((steps, envs))
        next_values[:-1] = values[1:]
        next_values[-1] = self.update.evaluate(
            self.value, torch.from_numpy(self.normalizer.normalize(final))
        ).numpy()
        next_values[terminated | truncated] = 0.0
        if cfg.end_bonus:
            rewards = rewards + truncated * (self.average_reward * cfg.gamma / (1.0 - cfg.gamma))
        else:
            offset = 0
            for s in segments:
                if len(s.truncation_index):
                    v = self.update.evaluate(
                        self.value,
                        torch.from_numpy(self.normalizer.normalize(s.truncation_observations)),
                    ).numpy()
                    t, k = s.truncation_index.T
                    next_values[t, k + offset] = v
                offset += s.rewards.shape[1]
        ends = terminated | truncated
        ends[-1] = True
        advantages = gae(rewards, values, next_values, ends, cfg.gamma, cfg.gae_lambda)
        returns = advantages + values
        flat = advantages.reshape(-1)
        flat = (flat - flat.mean()) / (flat.std() + 1e-8)
        actions = np.concatenate([s.actions for s in segments], axis=1).reshape(steps * envs, -1)
        batch = Batch(
            observations=norm,
            actions=torch.from_numpy(actions),
            advantages=torch.from_numpy(flat.astype(np.float32)),
            returns=torch.from_numpy(returns.reshape(-1).astype(np.float32)),
        )
        raw_rewards = np.concatenate([s.rewards for s in segments], axis=1)
        stats = _merge_stats(segments)
        stats["reward"] = float(raw_rewards.mean())
        stats["value/mean"] = float(values.mean())
        return batch, stats, obs.reshape(steps * envs, -1)

    def run_iteration(
        self, pool: WorkerPool, on_collected: Callable[[], None] | None = None
    ) -> dict[str, float]:
        """Collects one batch and updates on it; returns the iteration's statistics.

        Args:
            pool: The rollout workers.
            on_collected: Called once the batch is in, before the trainer's state changes.
        """
        tic = time.perf_counter()
        policy_state = {k: v.numpy() for k, v in self.policy.state_dict().items()}
        segments = pool.collect(policy_state, self.normalizer.state(), self.iteration)
        if on_collected is not None:
            on_collected()
        collected = time.perf_counter()
        batch, stats, raw_observations = self._batch(segments)
        assembled = time.perf_counter()
        stats.update(self.update.step(batch, self.iteration))
        self.normalizer.update(raw_observations)
        self.average_reward = stats["reward"]
        self.iteration += 1
        self.samples += int(stats["steps"])
        done = time.perf_counter()
        self.wall += done - tic
        stats.update(
            {
                "time/collect_s": collected - tic,
                "time/batch_s": assembled - collected,
                "time/update_s": done - assembled,
                "samples_per_s": stats["steps"] / (done - tic),
            }
        )
        return stats


def _merge_stats(segments: list[Segment]) -> dict[str, float]:
    total: dict[str, float] = {}
    for s in segments:
        for k, v in s.stats.items():
            total[k] = total.get(k, 0.0) + v
    seconds = [s.stats["seconds"] for s in segments]
    steps = max(total["steps"], 1.0)
    episodes = total["episodes"]
    # core-seconds the faster workers waited for the slowest
    out = {
        "steps": total["steps"],
        "episodes": episodes,
        "time/worker_wait_s": max(seconds) * len(seconds) - sum(seconds),
    }
    for key in LOGGED_INFO:
        out[f"info/{key}"] = total[f"info/{key}"] / steps
    for key in ENDINGS:
        out[f"end/{key}"] = total[f"end/{key}"] / episodes if episodes else 0.0
    out["episode_length"] = total["episode_length"] / episodes if episodes else math.nan
    out["episode_return"] = total["episode_return"] / episodes if episodes else math.nan
    return out


def train(
    object_name: str,
    data: str | os.PathLike[str],
    run_dir: str | os.PathLike[str],
    config: TrainConfig | None = None,
    *,
    resume: bool = False,
    progress: bool = True,
    on_start: Callable[[Path], None] | None = None,
) -> TrainResult:
    """Trains a policy for one object on the kinematic sequences of a folder.

    Every input is checked before any work starts. The run folder gets ``config.json``,
    ``checkpoints/``, TensorBoard logs in ``tensorboard/`` and ``progress.csv``. A checkpoint is
    written every `config.checkpoint_every` iterations and at exit, Ctrl-C included.

    Args:
        object_name: The object.
        data: A folder of ``.npz`` sequences (or one file), kinematic input only.
        run_dir: The run folder (new, or the one to resume).
        config: The configuration of a new run (`TrainConfig()` if None); a resumed run keeps
            its own (a given config may change only `samples`).
        resume: Continue the run in `run_dir` from its latest checkpoint.
        progress: Show a progress bar.
        on_start: Called with the run folder once every input is checked, before training.

    Raises:
        SequenceError: Bad training data.
        ConfigError: A bad config, or a run folder that does not match `resume`.
        CheckpointError: The checkpoint to resume is missing or corrupted.
    """
    run_dir = Path(run_dir)
    sequences = load_training_data(object_name, data)
    config = _resumed_config(run_dir, object_name, config) if resume else config or TrainConfig()
    make_env = ImitationEnvFactory(object_name, sequences, config.run_env)
    envs = config.workers * config.envs_per_worker
    if len(make_env.groups) > envs:
        raise ConfigError(
            f"the training data has {len(make_env.groups)} hand sizes (meta.hand_scale) but "
            f"the run has {envs} envs, and each env simulates one hand; raise workers or "
            "envs_per_worker to at least the number of hand sizes, or train on fewer hands"
        )
    return train_env(
        make_env, object_name, run_dir, config, resume=resume, progress=progress, on_start=on_start
    )


def train_env(
    make_env: EnvFactory,
    name: str,
    run_dir: str | os.PathLike[str],
    config: TrainConfig,
    *,
    resume: bool = False,
    progress: bool = True,
    on_start: Callable[[Path], None] | None = None,
) -> TrainResult:
    """Trains on any Gymnasium env with Box spaces (`train` does it for the imitation env).

    Args:
        make_env: Builds one env (picklable: it is sent to the workers).
        name: What is trained (stored with the run, checked on resume).
        run_dir: The run folder.
        config: The configuration (of the run to resume, when `resume`).
        resume: Continue from the run's latest checkpoint.
        progress: Show a progress bar.
        on_start: Called with the run folder once it is ready, before training.
    """
    run_dir = Path(run_dir)
    probe = make_env()  # refuses a bad env configuration before any work starts
    sizes = int(probe.observation_space.shape[0]), int(probe.action_space.shape[0])
    probe.close()
    trainer = Trainer(name, config, run_dir, *sizes)
    if resume:
        folder = latest_checkpoint(run_dir)
        if folder is None:
            raise CheckpointError(f"--resume: {run_dir} holds no checkpoint")
        trainer.restore(folder)
        message = _resume_message(run_dir, folder, trainer)
        if progress:
            print(message, file=sys.stderr, flush=True)
        else:
            logger.info(message)
    else:
        _start_run(run_dir, config, name)
        trainer.save()  # iteration 0: a run folder always holds a checkpoint to resume
    if on_start is not None:
        on_start(run_dir)
    from torch.utils.tensorboard import SummaryWriter
    from tqdm import tqdm

    writer = SummaryWriter(str(run_dir / "tensorboard"), purge_step=trainer.samples)
    bar = tqdm(
        total=config.samples,
        initial=min(trainer.samples, config.samples),
        unit="sample",
        unit_scale=True,
        disable=not progress,
        dynamic_ncols=True,
    )
    checkpoint: Path | None = latest_checkpoint(run_dir)
    interrupted: signal.Signals | None = None
    pool: WorkerPool | None = None
    stop = _StopSignals()
    stop.install()
    try:
        pool = start_pool(make_env, config)
        while trainer.samples < config.samples:
            stats = trainer.run_iteration(pool, on_collected=stop.defer)
            _log(writer, run_dir, trainer, stats)
            bar.update(min(int(stats["steps"]), config.samples - bar.n))
            bar.set_postfix(
                {"samples/s": f"{stats['samples_per_s']:.0f}", "reward": f"{stats['reward']:.3f}"}
            )
            if trainer.iteration % config.checkpoint_every == 0:
                checkpoint = trainer.save()
            stop.allow()
    except (KeyboardInterrupt, _StopError):
        interrupted = stop.signal or signal.SIGINT
        logger.warning(
            "%s: saving a checkpoint of iteration %d (the unfinished iteration's samples are "
            "not kept)",
            interrupted.name,
            trainer.iteration,
        )
    finally:
        stop.restore()
        if pool is not None:
            pool.close()
        bar.close()
        writer.close()
    if checkpoint is None or checkpoint.name != f"iter_{trainer.iteration:06d}":
        checkpoint = trainer.save()
    return TrainResult(run_dir, trainer.iteration, trainer.samples, checkpoint, interrupted)


def _resume_message(run_dir: Path, folder: Path, trainer: Trainer) -> str:
    """What a resume continues from, and what it discards: the iterations logged after the
    checkpoint (a run killed between checkpoints) and the unfinished one."""
    logged = []
    path = run_dir / "progress.csv"
    if path.is_file():
        with open(path, newline="", encoding="utf-8") as f:
            logged = [int(row["iteration"]) for row in csv.DictReader(f)]
    later = sorted(i for i in logged if i > trainer.iteration)
    discarded = (
        f"iterations {later[0]}–{later[-1]} ({len(later)}, logged after the checkpoint) and any "
        "unfinished one are discarded and run again"
        if later
        else "an unfinished iteration, if any, is discarded and run again"
    )
    return (
        f"resuming {run_dir} from {folder.name} (iteration {trainer.iteration}, "
        f"{trainer.samples:,} samples); {discarded}"
    )


class _StopError(BaseException):
    """SIGINT or SIGTERM stopped training."""


class _StopSignals:
    """SIGINT and SIGTERM during training: raised at once while the workers collect (the
    unfinished iteration is discarded), deferred while the learner updates, logs and saves, so
    that the checkpoint written on a stop is always that of a finished, logged iteration and a
    resume continues bit for bit. Python handles signals in the main thread only; elsewhere
    nothing is installed and Ctrl-C stays a `KeyboardInterrupt`."""

    def __init__(self) -> None:
        self.signal: signal.Signals | None = None
        self._deferring = False
        self._previous: dict[signal.Signals, Any] = {}

    def install(self) -> None:
        if threading.current_thread() is threading.main_thread():
            for number in (signal.SIGINT, signal.SIGTERM):
                self._previous[number] = signal.signal(number, self._handle)

    def restore(self) -> None:
        for number, handler in self._previous.items():
            signal.signal(number, handler)
        self._previous.clear()

    def defer(self) -> None:
        """From now on a signal only marks the stop (the trainer's state is changing)."""
        self._deferring = True

    def allow(self) -> None:
        """Stops now if a signal came while deferred; otherwise signals stop at once again."""
        self._deferring = False
        if self.signal is not None:
            raise _StopError

    def _handle(self, number: int, frame: Any) -> None:
        self.signal = signal.Signals(number)
        if not self._deferring:
            raise _StopError


def _log(writer: Any, run_dir: Path, trainer: Trainer, stats: dict[str, float]) -> None:
    step = trainer.samples
    for key, value in stats.items():
        if math.isfinite(value):
            writer.add_scalar(key, value, step)
    writer.add_scalar("iteration", trainer.iteration, step)
    row = {
        "iteration": trainer.iteration,
        "samples": trainer.samples,
        "wall_s": round(trainer.wall, 3),
        **{k: stats.get(k, math.nan) for k in PROGRESS_COLUMNS[3:]},
    }
    path = run_dir / "progress.csv"
    rows = []
    if path.is_file():
        with open(path, newline="", encoding="utf-8") as f:
            rows = [r for r in csv.DictReader(f) if int(r["iteration"]) < trainer.iteration]
    rows.append(row)
    with atomic_path(path) as tmp, open(tmp, "w", newline="", encoding="utf-8") as f:
        out = csv.DictWriter(f, fieldnames=PROGRESS_COLUMNS)
        out.writeheader()
        out.writerows(rows)


__all__ = [
    "TrainResult",
    "Trainer",
    "load_training_data",
    "read_config_file",
    "train",
    "train_env",
]
