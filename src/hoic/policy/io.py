"""The policy file format (``NAME.safetensors`` + ``NAME.json``) and its loading for inference,
in numpy (no PyTorch: a refinement needs none; `hoic.train.export` writes the files)."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from safetensors import SafetensorError
from safetensors.numpy import load_file

from hoic.config_io import config_from_dict
from hoic.envs import EnvConfig
from hoic.envs.action import action_size
from hoic.envs.observation import observation_size
from hoic.errors import HoicError
from hoic.policy.inference import NumpyMLP, normalize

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
today's default. Left out on purpose: `EnvConfig.bridge_frames`, `EnvConfig.close_start` and
`EnvConfig.fit_object_start`, which decide how a refinement bridges lost frames and where it
restarts, not what the policy learned; a file without them refines with today's defaults
(docs/refine.md, docs/fidelity.md §5b)."""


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


def policy_paths(path: str | os.PathLike[str]) -> tuple[Path, Path]:
    """The weights' and the description's paths of a policy named ``NAME``, ``NAME.json`` or
    ``NAME.safetensors``."""
    base = Path(path)
    if base.suffix in (".json", ".safetensors"):
        base = base.with_suffix("")
    return base.with_suffix(".safetensors"), base.with_suffix(".json")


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
        mean_network: The network of the action's mean (the Gaussian policy's mean MLP).
        normalizer_mean: The observation normaliser's mean (O,).
        normalizer_std: Its standard deviation (O,).
    """

    object_name: str
    env_config: EnvConfig
    meta: dict[str, Any]
    mean_network: NumpyMLP
    normalizer_mean: NDArray[np.float64]
    normalizer_std: NDArray[np.float64]

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Policy:
        """Loads ``PATH.safetensors`` + ``PATH.json`` (either name, or the stem).

        Raises:
            PolicyError: A file is missing or corrupted, or the weights do not match the
                description.
        """
        tensor_path, json_path = policy_paths(path)
        meta = _read_meta(json_path)
        try:
            tensors = load_file(str(tensor_path))
            mean, std = tensors["normalizer.mean"], tensors["normalizer.std"]
            network = _mean_network(tensors)
        except (OSError, SafetensorError, KeyError, ValueError) as error:
            raise PolicyError(
                f"{tensor_path}: missing or corrupted policy weights ({error})"
            ) from None
        sizes = (meta["observation_size"], *meta["hidden"], meta["action_size"])
        if network.sizes != tuple(sizes) or {mean.shape, std.shape} != {(sizes[0],)}:
            raise PolicyError(
                f"{tensor_path}: the weights' layer sizes {list(network.sizes)} (normaliser "
                f"{list(mean.shape)}) differ from {json_path.name}'s {list(sizes)}; export the "
                "policy again with hoic policy export"
            )
        env = config_from_dict(EnvConfig, _with_fields_added_later(meta["env"], FIELDS_ADDED_LATER))
        _check_sizes(meta, env, json_path)
        return cls(
            object_name=meta["object"],
            env_config=env,
            meta=meta,
            mean_network=network,
            normalizer_mean=mean.astype(np.float64),
            normalizer_std=std.astype(np.float64),
        )

    @property
    def curriculum_iteration(self) -> int:
        """The training iteration whose curriculum (reward constants, compensation scale) the
        policy last trained under: refinement runs the env in that state."""
        return max(int(self.meta["training"]["iterations"]) - 1, 0)

    def act(self, observation: NDArray) -> NDArray[np.float32]:
        """The mean action (B, A) for raw observations (B, O)."""
        clip = float(self.meta["observation_clip"])
        normalized = normalize(observation, self.normalizer_mean, self.normalizer_std, clip)
        return self.mean_network(normalized)


def _mean_network(tensors: dict[str, NDArray]) -> NumpyMLP:
    """The mean MLP of the file's ``mean.K.weight`` / ``mean.K.bias`` tensors (PyTorch's
    `nn.Sequential` numbering: linear layers at even K, GELU between them)."""
    layers = sorted(
        int(key.split(".")[1])
        for key in tensors
        if key.startswith("mean.") and key.endswith("weight")
    )
    if not layers:
        raise KeyError("no mean.K.weight tensors")
    return NumpyMLP(
        [tensors[f"mean.{k}.weight"] for k in layers], [tensors[f"mean.{k}.bias"] for k in layers]
    )


def describe_policy(path: str | os.PathLike[str]) -> str:
    """A human-readable summary of a policy file."""
    meta = _read_meta(policy_paths(path)[1])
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
