"""The tracker model itself: `corrupt` applies the artefacts in order, each from its own stream."""

from __future__ import annotations

import dataclasses
import logging
from typing import TYPE_CHECKING

import numpy as np

from hoic import constants as C
from hoic.benchmark.tracker.config import ARTEFACTS, PRESETS, TrackerConfig
from hoic.benchmark.tracker.contacts import (
    apply_slides,
    finger_contact,
    frame_qpos,
    ground_truth_contacts,
    lift_schedule,
    move_fingers,
    push_schedule,
    scene_for,
    slide_schedule,
)
from hoic.benchmark.tracker.events import TrackerEvents, no_events
from hoic.benchmark.tracker.noise import (
    apply_dropouts,
    apply_errors,
    apply_lag,
    ar1_errors,
    dropout_schedule,
    reported_hand_scale,
    white_errors,
)
from hoic.constants import JOINT_LOWER, JOINT_UPPER
from hoic.data.sequence import (
    GT_HAND_SCALE_KEY,
    HAND_SCALE_KEY,
    POSE_FIELDS,
    SERVO_TARGETS,
    Sequence,
)
from hoic.errors import ConfigError, SequenceError

if TYPE_CHECKING:
    from hoic.scene.build import Scene

logger = logging.getLogger(__name__)

MODEL = "hoic.tracker/1"
"""Name and version of the corruption model, recorded in the output's ``meta``."""


def corrupt(
    ground_truth: Sequence, config: TrackerConfig, seed: int, scene: Scene | None = None
) -> Sequence:
    """Returns what the tracker model reports for a ground-truth sequence.

    Args:
        ground_truth: The truth: its pose fields are taken as ground truth; it must have no
            ``gt`` of its own.
        config: The tracker model (e.g. ``TrackerConfig.preset("default")``).
        seed: Seed of the random draws (a non-negative integer).
        scene: A scene of the sequence's object, used (and its state overwritten) to read the
            ground-truth contacts; built with the default `SceneConfig` when None and a
            contact-dependent artefact is enabled (with the hand scale of
            ``meta["hand_scale"]`` when the ground truth records one). Contacts depend only on
            geometry, so the scene that generated the ground truth, or any scene with the same
            hand scale and object, gives the same result.

    Returns:
        The tracked sequence: corrupted pose fields with unit quaternions and finger angles
        inside their ranges, ``gt`` = the ground-truth pose fields (and the truth's
        ``servo_targets`` when it has them), ``valid`` = false in dropped
        frames (and wherever the ground truth was invalid), camera fields kept, ``extras``
        dropped, and ``meta`` = the ground truth's plus ``"tracker"`` (model, preset name when
        the configuration equals one, enabled artefacts, settings, seed, event counts).

    Raises:
        SequenceError: The ground truth already carries ``gt`` fields.
        ConfigError: The configuration, the seed or the scene does not fit.
    """
    return corrupt_with_events(ground_truth, config, seed, scene)[0]


def corrupt_with_events(
    ground_truth: Sequence, config: TrackerConfig, seed: int, scene: Scene | None = None
) -> tuple[Sequence, TrackerEvents]:
    """Like `corrupt`, and also returns what was drawn (for tests and calibration)."""
    if not isinstance(config, TrackerConfig):
        raise ConfigError(
            f"config = {config!r}: expected a TrackerConfig. Fix: pass "
            'TrackerConfig.preset("default") or another TrackerConfig.'
        )
    if ground_truth.gt:
        raise SequenceError(
            "gt",
            f"the ground truth already has {', '.join('gt_' + k for k in ground_truth.gt)}",
            "pass the ground-truth sequence itself (pose fields = truth, no gt_* fields)",
        )
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ConfigError(f"seed = {seed!r}: expected an integer ≥ 0. Fix: pass e.g. seed=0.")
    children = np.random.SeedSequence(int(seed)).spawn(len(ARTEFACTS))
    streams = {
        name: np.random.default_rng(child) for name, child in zip(ARTEFACTS, children, strict=True)
    }
    gt = {name: np.array(getattr(ground_truth, name), dtype=np.float64) for name in POSE_FIELDS}
    num_frames, fps = ground_truth.num_frames, float(ground_truth.fps)
    pose = {name: value.copy() for name, value in gt.items()}
    events = no_events(num_frames)

    needs_contacts = config.push_in.enabled or config.lift.enabled or config.sliding.enabled
    if needs_contacts:
        scene = scene_for(ground_truth, scene)
        qpos = frame_qpos(scene, gt)
        contacts = ground_truth_contacts(scene, qpos)
        finger_any = finger_contact(contacts, scene, C.SEGMENTS)
        events = dataclasses.replace(events, contact=finger_any)
        if config.push_in.enabled:
            finger_push = finger_contact(contacts, scene, config.push_in.phalanges)
            push = push_schedule(streams["push_in"], config.push_in, finger_push)
            events = dataclasses.replace(events, push_depth=push)
        if config.lift.enabled:
            lift = lift_schedule(streams["lift"], config.lift, finger_any, fps)
            events = dataclasses.replace(events, lift_height=lift)
        if config.push_in.enabled or config.lift.enabled:
            pose["hand_joints"] = move_fingers(
                scene, pose["hand_joints"], qpos, contacts, events, config.push_in.phalanges
            )
        if config.sliding.enabled:
            offset, rotation = slide_schedule(
                streams["sliding"], config.sliding, contacts, gt["hand_root_quat"], fps
            )
            events = dataclasses.replace(events, slide_offset=offset, slide_rotation=rotation)
            apply_slides(pose, offset, rotation)
    if config.drift.enabled:
        errors = ar1_errors(streams["drift"], config.drift, num_frames)
        apply_errors(pose, errors, config.drift.object_follows_hand)
    if config.jitter.enabled:
        errors = white_errors(streams["jitter"], config.jitter.std, num_frames)
        apply_errors(pose, errors, config.jitter.object_follows_hand)
    if config.lag.enabled and config.lag.time_constant > 0.0:
        apply_lag(pose, config.lag.time_constant, fps)
    if config.dropout.enabled:
        dropout, frozen = dropout_schedule(streams["dropout"], config.dropout, num_frames, fps)
        events = dataclasses.replace(events, dropout=dropout, frozen=frozen)
        apply_dropouts(streams["dropout"], config.dropout, pose, dropout, frozen)

    pose["hand_joints"] = np.clip(pose["hand_joints"], JOINT_LOWER, JOINT_UPPER)
    for name in ("hand_root_quat", "obj_quat"):
        # Renormalise where products have drifted; untouched rows keep their exact values.
        norms = np.linalg.norm(pose[name], axis=1, keepdims=True)
        pose[name] = np.where(np.abs(norms - 1.0) > 1e-12, pose[name] / norms, pose[name])
    valid = ground_truth.valid_mask & ~events.dropout
    meta = dict(ground_truth.meta)
    # The truth keeps the size of the hand that made it; the report carries the tracker's estimate.
    meta[GT_HAND_SCALE_KEY] = ground_truth.hand_scale
    meta[HAND_SCALE_KEY] = reported_hand_scale(
        streams["hand_size"], config.hand_size, ground_truth.hand_scale
    )
    meta["tracker"] = {
        "model": MODEL,
        "preset": next((n for n in PRESETS if TrackerConfig.preset(n) == config), None),
        "enabled": list(config.enabled),
        "order": list(ARTEFACTS),
        "seed": int(seed),
        "settings": config.to_dict(),
        "events": events.summary(),
    }
    if SERVO_TARGETS in ground_truth.extras:  # what made the truth stays with the truth
        gt[SERVO_TARGETS] = np.array(ground_truth.extras[SERVO_TARGETS], dtype=np.float64)
    for value in (*pose.values(), *gt.values(), valid):
        value.flags.writeable = False
    tracked = dataclasses.replace(ground_truth, **pose, valid=valid, gt=gt, meta=meta, extras={})
    logger.debug("tracker: %d frames, events %s", num_frames, meta["tracker"]["events"])
    return tracked, events


def strip_ground_truth(sequence: Sequence) -> Sequence:
    """Returns the sequence without ``gt`` (for training files); ``meta`` notes the removal."""
    meta = dict(sequence.meta)
    if sequence.gt:
        meta["ground_truth_stripped"] = True
    return dataclasses.replace(sequence, gt={}, meta=meta)
