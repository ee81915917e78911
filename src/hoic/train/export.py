"""Export of a training run's policy as the inference format of `hoic.policy`."""

from __future__ import annotations

import json
import os
from pathlib import Path

import torch
from safetensors.torch import save_file

from hoic.config_io import config_from_dict, config_to_dict
from hoic.io_utils import atomic_path, write_text_atomic
from hoic.policy.io import FORMAT, PolicyError, policy_paths
from hoic.train.checkpoint import latest_checkpoint, load_checkpoint, prefixed
from hoic.train.config import TrainConfig
from hoic.train.normalizer import RunningNormalizer


def export_policy(
    run_dir: str | os.PathLike[str], out: str | os.PathLike[str]
) -> tuple[Path, Path]:
    """Writes the inference policy of a run's latest checkpoint.

    Args:
        run_dir: A training run folder.
        out: The output name; ``OUT.safetensors`` and ``OUT.json`` are written (atomically).

    Returns:
        The two paths.

    Raises:
        PolicyError: The folder holds no training checkpoint.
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
    tensor_path, json_path = policy_paths(out)
    with atomic_path(tensor_path) as tmp:
        save_file({k: v.contiguous() for k, v in weights.items()}, str(tmp))
    write_text_atomic(json_path, json.dumps(meta, indent=1))
    return tensor_path, json_path
