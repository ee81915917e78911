"""The noise artefacts: drift (AR(1)), jitter (white), lag (low-pass) and dropouts.

Positions and finger angles get additive errors; rotation errors are world-frame rotation vectors
r applied on the left, q' = exp(r) ⊗ q. Every channel draws all its components, whatever its
magnitude, so that the random streams do not depend on the settings.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.signal import lfilter

from hoic import constants as C
from hoic.benchmark.tracker.config import (
    CHANNELS,
    ChannelStd,
    DriftConfig,
    DropoutConfig,
    HandSizeConfig,
)
from hoic.benchmark.tracker.intervals import renewal, runs
from hoic.data.sequence import POSE_FIELDS
from hoic.rotations import quat_from_rotvec, quat_multiply, quat_to_matrix

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

_CHANNEL_WIDTHS = {name: 3 for name in CHANNELS} | {"fingers": C.NUM_FINGER_JOINTS}


# ----------------------------------------------------------------------------------------------
# Drift and jitter


def _draw_channels(rng: np.random.Generator, rows: int) -> dict[str, FloatArray]:
    """Standard normal draws for every channel, always all of them (stable streams)."""
    return {name: rng.standard_normal((rows, _CHANNEL_WIDTHS[name])) for name in CHANNELS}


def white_errors(rng: np.random.Generator, std: ChannelStd, rows: int) -> dict[str, FloatArray]:
    """White errors per channel (rows, width): `std` times standard normal draws."""
    draws = _draw_channels(rng, rows)
    return {name: getattr(std, name) * draws[name] for name in CHANNELS}


def ar1_errors(rng: np.random.Generator, cfg: DriftConfig, rows: int) -> dict[str, FloatArray]:
    """Stationary AR(1) errors per channel (rows, width), see `DriftConfig`."""
    a = cfg.coefficient
    draws = _draw_channels(rng, rows + 1)
    errors = {}
    for name in CHANNELS:
        sigma = getattr(cfg.std, name)
        initial = sigma * draws[name][0]
        innovations = np.sqrt(1.0 - a * a) * sigma * draws[name][1:]
        # e_0 = a·e_{−1} + innovation with e_{−1} ~ N(0, σ²): stationary from the first frame.
        errors[name], _ = lfilter([1.0], [1.0, -a], innovations, axis=0, zi=(a * initial)[None])
    return errors


def apply_errors(pose: dict[str, FloatArray], errors: dict[str, FloatArray], follow: float) -> None:
    """Adds errors to a pose: positions add, rotations left-multiply (world frame). The object
    first moves rigidly with `follow` × the root's error, about the root position."""
    root = pose["hand_root_pos"]
    if follow > 0.0:
        coupled = quat_from_rotvec(follow * errors["root_rotation"])
        lever = pose["obj_pos"] - root
        pose["obj_pos"] = (
            root
            + np.einsum("tij,tj->ti", quat_to_matrix(coupled), lever)
            + follow * errors["root_position"]
        )
        pose["obj_quat"] = quat_multiply(coupled, pose["obj_quat"])
    pose["hand_root_pos"] = root + errors["root_position"]
    pose["hand_root_quat"] = quat_multiply(
        quat_from_rotvec(errors["root_rotation"]), pose["hand_root_quat"]
    )
    pose["hand_joints"] = pose["hand_joints"] + errors["fingers"]
    pose["obj_pos"] = pose["obj_pos"] + errors["object_position"]
    pose["obj_quat"] = quat_multiply(quat_from_rotvec(errors["object_rotation"]), pose["obj_quat"])


# ----------------------------------------------------------------------------------------------
# Lag


def _low_pass(values: FloatArray, alpha: float) -> FloatArray:
    filtered, _ = lfilter([alpha], [1.0, alpha - 1.0], values, axis=0, zi=(1 - alpha) * values[:1])
    return filtered


def apply_lag(pose: dict[str, FloatArray], time_constant: float, fps: float) -> None:
    """Low-passes the root and object poses in `pose` with time constant τ (s) at `fps` (Hz)."""
    alpha = 1.0 - np.exp(-1.0 / (fps * time_constant))
    for name in ("hand_root_pos", "obj_pos"):
        pose[name] = _low_pass(pose[name], alpha)
    for name in ("hand_root_quat", "obj_quat"):
        quats = pose[name]
        # Sign-continuous track, so that the component-wise average stays near the rotations.
        flips = np.sum(quats[1:] * quats[:-1], axis=1) < 0.0
        sign = np.concatenate([[1.0], np.where(np.cumsum(flips) % 2 == 1, -1.0, 1.0)])
        filtered = _low_pass(quats * sign[:, None], alpha) * sign[:, None]
        pose[name] = filtered / np.linalg.norm(filtered, axis=1, keepdims=True)


# ----------------------------------------------------------------------------------------------
# Dropouts


def dropout_schedule(
    rng: np.random.Generator, cfg: DropoutConfig, num_frames: int, fps: float
) -> tuple[BoolArray, BoolArray]:
    """Lost frames (T,) and, among them, the frozen ones (T,); the first frame is never lost."""
    dropout = np.zeros(num_frames, dtype=bool)
    frozen = np.zeros(num_frames, dtype=bool)
    for start, stop in renewal(rng, 0, num_frames, cfg.rate / fps, cfg.length):
        freeze = rng.random() < cfg.freeze_probability
        start = max(start, 1)
        dropout[start:stop] = True
        frozen[start:stop] = freeze
    return dropout, frozen


def apply_dropouts(
    rng: np.random.Generator,
    cfg: DropoutConfig,
    pose: dict[str, FloatArray],
    dropout: BoolArray,
    frozen: BoolArray,
) -> None:
    """Perturbs the lost frames of `pose` that are not frozen; frozen ones repeat the last
    reported frame before their run."""
    num_frames = dropout.shape[0]
    errors = white_errors(rng, cfg.perturb_std, num_frames)
    perturbed = dropout & ~frozen
    masked = {name: np.where(perturbed[:, None], value, 0.0) for name, value in errors.items()}
    apply_errors(pose, masked, 0.0)
    for start, stop in runs(frozen):
        for name in POSE_FIELDS:
            pose[name][start:stop] = pose[name][start - 1]


def reported_hand_scale(rng: np.random.Generator, cfg: HandSizeConfig, true_scale: float) -> float:
    """The tracker's estimate of the hand size: `true_scale` · (1 + ε), ε ~ N(0, std²) within
    ±3 std; the true size when the artefact is off."""
    error = float(np.clip(rng.normal(0.0, cfg.std), -3.0 * cfg.std, 3.0 * cfg.std))
    return true_scale * (1.0 + error) if cfg.enabled else true_scale
