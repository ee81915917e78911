"""Training checkpoints: safetensors for every tensor, JSON for everything else (loading never
unpickles). A checkpoint is a folder written under a temporary name and renamed into place;
``checkpoints/latest`` names the newest complete one.

Layout of ``RUN/checkpoints/iter_NNNNNN/``:

- ``tensors.safetensors``: ``policy.*``, ``value.*``, ``policy_optimizer.*``,
  ``value_optimizer.*`` (Adam moments and step counts), ``normalizer.*``, ``torch_rng``;
- ``state.json``: format, iteration, samples, the end-bonus average, the optimisers' parameter
  groups, the resolved config, the git commit and the wall time so far.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from hoic.errors import HoicError
from hoic.io_utils import write_text_atomic

FORMAT = "hoic.checkpoint/1"


class CheckpointError(HoicError):
    """A checkpoint is missing, corrupted, or from another kind of run."""


def git_commit() -> str | None:
    """The commit of the source tree hoic runs from, when it is a git checkout."""
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


def _optimizer_tensors(prefix: str, state: dict[str, Any]) -> tuple[dict, dict]:
    tensors, layout = {}, {}
    for index, entries in state["state"].items():
        layout[str(index)] = sorted(entries)
        for name, value in entries.items():
            tensors[f"{prefix}.{index}.{name}"] = torch.as_tensor(value).clone()
    return tensors, {"param_groups": state["param_groups"], "state": layout}


def _optimizer_state(prefix: str, tensors: dict, meta: dict) -> dict[str, Any]:
    state = {
        int(index): {name: tensors[f"{prefix}.{index}.{name}"] for name in names}
        for index, names in meta["state"].items()
    }
    return {"state": state, "param_groups": meta["param_groups"]}


def save_checkpoint(
    run_dir: str | os.PathLike[str],
    *,
    iteration: int,
    tensors: dict[str, torch.Tensor],
    optimizers: dict[str, dict[str, Any]],
    state: dict[str, Any],
) -> Path:
    """Writes a checkpoint of the state after `iteration` completed iterations.

    Args:
        run_dir: The run folder.
        iteration: Iterations done.
        tensors: Named tensors (networks, normaliser, RNG).
        optimizers: Optimiser `state_dict`s by name.
        state: JSON-able run state (samples, config, ...).

    Returns:
        The checkpoint folder.
    """
    root = Path(run_dir) / "checkpoints"
    root.mkdir(parents=True, exist_ok=True)
    final = root / f"iter_{iteration:06d}"
    tmp = root / f".tmp_{final.name}_{secrets.token_hex(4)}"
    tmp.mkdir()
    try:
        everything = {k: v.detach().cpu().contiguous() for k, v in tensors.items()}
        layouts = {}
        for name, optimizer_state in optimizers.items():
            part, layouts[name] = _optimizer_tensors(name, optimizer_state)
            everything.update(part)
        save_file(everything, str(tmp / "tensors.safetensors"))
        meta = {"format": FORMAT, "iteration": iteration, "optimizers": layouts, **state}
        (tmp / "state.json").write_text(json.dumps(meta, indent=1), encoding="utf-8")
        if final.exists():
            shutil.rmtree(final)
        os.replace(tmp, final)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
    write_text_atomic(root / "latest", final.name + "\n")
    return final


def latest_checkpoint(run_dir: str | os.PathLike[str]) -> Path | None:
    """The newest complete checkpoint of a run, or None when it has none."""
    pointer = Path(run_dir) / "checkpoints" / "latest"
    if not pointer.is_file():
        return None
    folder = pointer.parent / pointer.read_text(encoding="utf-8").strip()
    return folder if folder.is_dir() else None


def load_checkpoint(folder: str | os.PathLike[str]) -> tuple[dict, dict, dict]:
    """Reads a checkpoint folder.

    Returns:
        (tensors, optimizer state_dicts by name, state).

    Raises:
        CheckpointError: The folder is not a complete hoic checkpoint.
    """
    folder = Path(folder)
    try:
        meta = json.loads((folder / "state.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as error:
        raise CheckpointError(
            f"{folder}: no readable state.json ({error}); pass a run folder that hoic train "
            "wrote, or start a new run without --resume"
        ) from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        found = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
        raise CheckpointError(
            f"{folder}: format {found!r} is not {FORMAT!r}; this is not a hoic training checkpoint"
        )
    try:
        tensors = load_file(str(folder / "tensors.safetensors"))
        optimizers = {
            name: _optimizer_state(name, tensors, layout)
            for name, layout in meta.pop("optimizers").items()
        }
    except (OSError, SafetensorError, KeyError, ValueError) as error:
        raise CheckpointError(
            f"{folder}: tensors.safetensors is missing or corrupted ({error}); resume from an "
            "earlier checkpoint (edit checkpoints/latest) or start a new run"
        ) from None
    return tensors, optimizers, meta


def numpy_tensors(prefix: str, arrays: dict[str, np.ndarray]) -> dict[str, torch.Tensor]:
    """Named float64 tensors of numpy arrays, keys prefixed with `prefix`."""
    return {
        f"{prefix}.{k}": torch.from_numpy(np.asarray(v, dtype=np.float64))
        for k, v in arrays.items()
    }


def prefixed(tensors: dict[str, torch.Tensor], prefix: str) -> dict[str, torch.Tensor]:
    """The tensors whose names start with `prefix`, without it (e.g. ``"policy."``)."""
    return {k[len(prefix) :]: v for k, v in tensors.items() if k.startswith(prefix)}
