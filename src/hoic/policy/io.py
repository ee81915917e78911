"""Export of a training run's policy and its loading for inference."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from hoic.config_io import config_from_dict, config_to_dict
from hoic.envs import EnvConfig
from hoic.envs.action import action_size
from hoic.envs.observation import observation_size
from hoic.errors import HoicError
from hoic.io_utils import atomic_path, write_text_atomic
from hoic.train.checkpoint import latest_checkpoint, load_checkpoint, prefixed
from hoic.train.config import TrainConfig
from hoic.train.networks import GaussianPolicy
from hoic.train.normalizer import RunningNormalizer, normalize

FORMAT = "hoic.policy/1"

FIELDS_ADDED_LATER: dict[str, Any] = {
    "scene": {"cone": "pyramidal", "impratio": 1.0},
    "action": {"grip": 0.0},
    "reward": {"w_orel": 0.0},
    "curriculum": {"termination_end": 0},
    "push_out_start": False,
    "smoothing_window": 1,
}
"""Env settings added after the format's first version, with the values that applied to the
policies written before them: a file that lacks one was trained with that value, whatever
today's default."""


def _with_fields_added_later(env: dict[str, Any], added: dict[str, Any]) -> dict[str, Any]:
    """`env` (a policy file's env settings) with the missing `added` keys filled in."""
    merged = dict(env)
    for key, value in added.items():
        if isinstance(value, dict):
            merged[key] = _with_fields_added_later(dict(env.get(key, {})), value)
        else:
            merged.setdefault(key, value)
    return merged


class PolicyError(HoicError):
    """A policy file is missing, corrupted or not a hoic policy."""


def _paths(path: str | os.PathLike[str]) -> tuple[Path, Path]:
    base = Path(path)
    if base.suffix in (".json", ".safetensors"):
        base = base.with_suffix("")
    return base.with_suffix(".safetensors"), base.with_suffix(".json")


def export_policy(
    run_dir: str | os.PathLike[str], out: str | os.PathLike[str]
) -> tuple[Path, Path]:
    """Writes the inference policy of a run's latest checkpoint.

    Args:
        run_dir: A training run folder.
        out: The output name; ``OUT.safetensors`` and ``OUT.json`` are written (atomically).

    Returns:
        The two paths.
    """
    folder = latest_checkpoint(run_dir)
    if folder is None:
        raise PolicyError(f"{run_dir} holds no training checkpoint; pass a hoic train run folder")
    tensors, _, state = load_checkpoint(folder)
    config = config_from_dict(TrainConfig, state["config"])
    weights = prefixed(tensors, "policy.")
    normalizer = RunningNormalizer(0)
    normalizer.load_state({k: v.numpy() for k, v in prefixed(tensors, "normalizer.").items()})
    weights["normalizer.mean"] = torch.from_numpy(normalizer.mean)
    weights["normalizer.std"] = torch.from_numpy(normalizer.std)
    layers = sorted(
        (k for k in weights if k.startswith("mean.") and k.endswith(".weight")),
        key=lambda k: int(k.split(".")[1]),
    )  # the sizes come from the weights, so runs of `train_env` on any env export too
    meta = {
        "format": FORMAT,
        "object": state["object"],
        "observation_size": int(weights[layers[0]].shape[1]),
        "action_size": int(weights[layers[-1]].shape[0]),
        "hidden": list(config.ppo.policy_hidden),
        "log_std": config.ppo.log_std,
        "observation_clip": config.ppo.observation_clip,
        "env": config_to_dict(config.run_env),
        "training": {
            "iterations": state["iteration"],
            "samples": state["samples"],
            "wall_s": state["wall_s"],
            "git_commit": state.get("git_commit"),
        },
    }
    tensor_path, json_path = _paths(out)
    with atomic_path(tensor_path) as tmp:
        save_file({k: v.contiguous() for k, v in weights.items()}, str(tmp))
    write_text_atomic(json_path, json.dumps(meta, indent=1))
    return tensor_path, json_path


def _read_meta(json_path: Path) -> dict[str, Any]:
    try:
        meta = json.loads(json_path.read_text(encoding="utf-8"))
    except OSError as error:
        raise PolicyError(f"{json_path}: cannot read the policy ({error.strerror})") from None
    except ValueError as error:
        raise PolicyError(f"{json_path}: not valid JSON ({error})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise PolicyError(f"{json_path}: not a {FORMAT} file; export one with hoic policy export")
    missing = [key for key in _META_KEYS if key not in meta]
    if missing:
        raise PolicyError(
            f"{json_path}: the key {missing[0]!r} is missing; re-export the policy with "
            "hoic policy export"
        )
    return meta


_META_KEYS = ("object", "env", "training", "observation_size", "action_size", "hidden", "log_std")
"""The keys every policy description has."""


def _check_sizes(meta: dict[str, Any], env: EnvConfig, json_path: Path) -> None:
    """Refuses a description whose env settings do not give its network's sizes."""
    for key, size in (
        ("observation_size", observation_size(env.future_frames)),
        ("action_size", action_size(env.action)),
    ):
        if meta[key] != size:
            raise PolicyError(
                f"{json_path}: {key} = {meta[key]} but its env settings give {size} "
                "(env.future_frames, env.action.compensation); fix: restore the file's env "
                "settings, or re-export the policy with hoic policy export"
            )


@dataclass
class Policy:
    """A trained policy for inference: normalise, then the mean action (deterministic).

    Attributes:
        object_name: The object it was trained for.
        env_config: The env configuration it expects (observation layout, action scales).
        meta: The whole JSON description.
    """

    object_name: str
    env_config: EnvConfig
    meta: dict[str, Any]
    network: GaussianPolicy
    normalizer_mean: NDArray[np.float64]
    normalizer_std: NDArray[np.float64]

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Policy:
        """Loads ``PATH.safetensors`` + ``PATH.json`` (either name, or the stem)."""
        tensor_path, json_path = _paths(path)
        meta = _read_meta(json_path)
        try:
            tensors = load_file(str(tensor_path))
            network = GaussianPolicy(
                meta["observation_size"], meta["action_size"], meta["hidden"], meta["log_std"]
            )
            mean, std = tensors.pop("normalizer.mean"), tensors.pop("normalizer.std")
            network.load_state_dict(tensors)
        except (OSError, SafetensorError, KeyError, RuntimeError) as error:
            raise PolicyError(
                f"{tensor_path}: missing or corrupted policy weights ({error})"
            ) from None
        network.eval()
        env = config_from_dict(EnvConfig, _with_fields_added_later(meta["env"], FIELDS_ADDED_LATER))
        _check_sizes(meta, env, json_path)
        return cls(
            object_name=meta["object"],
            env_config=env,
            meta=meta,
            network=network,
            normalizer_mean=mean.numpy(),
            normalizer_std=std.numpy(),
        )

    @property
    def curriculum_iteration(self) -> int:
        """The training iteration whose curriculum (reward constants, compensation scale) the
        policy last trained under: refinement runs the env in that state."""
        return max(int(self.meta["training"]["iterations"]) - 1, 0)

    def act(self, observation: NDArray) -> NDArray[np.float32]:
        """The mean action (..., A) for raw observations (..., O)."""
        clip = float(self.meta["observation_clip"])
        normalized = normalize(observation, self.normalizer_mean, self.normalizer_std, clip)
        with torch.no_grad():
            return self.network(torch.from_numpy(normalized)).numpy()


def describe_policy(path: str | os.PathLike[str]) -> str:
    """A human-readable summary of a policy file."""
    meta = _read_meta(_paths(path)[1])
    training = meta["training"]
    env = meta["env"]
    network = f"{meta['observation_size']} -> {meta['hidden']} -> {meta['action_size']} (GELU)"
    compensation = "on" if env["action"]["compensation"] else "off"
    hours = training["wall_s"] / 3600
    return "\n".join(
        [
            f"object:       {meta['object']}",
            f"network:      {network}",
            f"observation:  {env['future_frames']} future frames, clip ±{meta['observation_clip']}",
            f"rates:        policy {env['policy_frequency']} Hz, {env['substeps']} substeps",
            f"compensation: {compensation}, contact model {env['physics']['model']}",
            f"training:     {training['samples']:,} samples, {training['iterations']} iterations, "
            f"{hours:.2f} h, commit {training['git_commit'] or 'unknown'}",
        ]
    )
