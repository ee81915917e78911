"""Plots of sequences: trajectories of the input against the ground truth."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from hoic import constants as C
from hoic.data.sequence import POSE_FIELDS, Sequence
from hoic.evaluate.metrics import fingertip_positions
from hoic.io_utils import atomic_path

FloatArray = NDArray[np.float64]

_PLOTTED_TIPS = ("index_tip", "thumb_tip")


def plot_trajectories(sequence: Sequence, path: str | os.PathLike[str]) -> Path:
    """Draws root, index and thumb tip, and object positions over time, x/y/z, for the pose
    fields and the ground truth when present; frames marked invalid are shaded.

    Args:
        sequence: The sequence.
        path: Output PNG (written atomically).

    Returns:
        The path written.
    """
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    time = np.arange(sequence.num_frames) / sequence.fps
    pose = {name: np.asarray(getattr(sequence, name)) for name in POSE_FIELDS}
    tracks = {"input": _tracks(sequence.object, pose, sequence.hand_scale)}
    if all(name in sequence.gt for name in POSE_FIELDS):
        tracks["ground truth"] = _tracks(sequence.object, sequence.gt, sequence.gt_hand_scale)
    rows = list(tracks["input"])
    figure, axes = plt.subplots(len(rows), 3, figsize=(13, 2.2 * len(rows)), sharex=True)
    invalid = ~sequence.valid_mask
    for r, row in enumerate(rows):
        for k, axis_name in enumerate("xyz"):
            ax = axes[r, k]
            if "ground truth" in tracks:
                truth = tracks["ground truth"][row][:, k] * 100.0
                ax.plot(time, truth, lw=2.2, alpha=0.5, color="tab:green", label="ground truth")
            values = tracks["input"][row][:, k] * 100.0
            ax.plot(time, values, lw=0.8, color="tab:blue", label="input")
            if invalid.any():
                ax.fill_between(
                    time,
                    0,
                    1,
                    where=invalid,
                    transform=ax.get_xaxis_transform(),
                    color="red",
                    alpha=0.15,
                    lw=0,
                    label="invalid frames",
                )
            ax.set_ylabel(f"{row} {axis_name} (cm)")
            ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    axes[0, 0].legend(loc="best", fontsize=8)
    figure.suptitle(f"{sequence.object}: {sequence.num_frames} frames at {sequence.fps:g} Hz")
    figure.tight_layout()
    with atomic_path(path) as tmp:
        figure.savefig(tmp, dpi=90)
    plt.close(figure)
    return Path(path)


def _tracks(
    object_name: str, poses: dict[str, FloatArray], hand_scale: float
) -> dict[str, FloatArray]:
    tips = fingertip_positions(object_name, poses, hand_scale)
    tracks = {"root": np.asarray(poses["hand_root_pos"])}
    for name in _PLOTTED_TIPS:
        tracks[name.replace("_", " ")] = tips[:, C.FINGERTIP_SITES.index(name)]
    tracks["object"] = np.asarray(poses["obj_pos"])
    return tracks
