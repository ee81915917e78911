"""Metric functions that compare a sequence with its ground truth."""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

from hoic import constants as C
from hoic.config import HandConfig, SceneConfig
from hoic.data.sequence import POSE_FIELDS, Sequence
from hoic.errors import SequenceError
from hoic.scene import build_scene
from hoic.scene.state import HandObjectState, hand_qpos

FloatArray = NDArray[np.float64]


def fingertip_positions(
    object_name: str, poses: dict[str, FloatArray], hand_scale: float = 1.0
) -> FloatArray:
    """World positions of the 5 fingertips by forward kinematics (m), shape (T, 5, 3).

    Args:
        object_name: The sequence's object (the scene is built for it).
        poses: The pose fields (`hoic.data.sequence.POSE_FIELDS` keys), each (T, width).
        hand_scale: Size of the hand the poses describe.
    """
    scene = build_scene(object_name, SceneConfig(hand=HandConfig(scale=hand_scale)))
    model, data, index = scene.model, scene.data, scene.index
    tips = np.empty((len(poses["hand_root_pos"]), len(C.FINGERTIP_SITES), 3))
    for t in range(tips.shape[0]):
        state = HandObjectState(*(poses[name][t] for name in POSE_FIELDS))
        data.qpos[index.hand_qpos] = hand_qpos(scene, state)
        mujoco.mj_kinematics(model, data)
        tips[t] = data.site_xpos[index.fingertip_sites]
    return tips


def fingertip_error(sequence: Sequence) -> FloatArray:
    """3-D distance of each fingertip from its ground-truth position (m), shape (T, 5).

    The pose fields are placed on a hand of `Sequence.hand_scale` and the ground truth on one of
    `Sequence.gt_hand_scale`, so a tracker's wrong hand size counts as error.

    Raises:
        SequenceError: The sequence has no ground truth.
    """
    missing = [name for name in POSE_FIELDS if name not in sequence.gt]
    if missing:
        raise SequenceError(
            "gt_" + missing[0], "is missing", "evaluate a file that carries the gt_* fields"
        )
    poses = {name: np.asarray(getattr(sequence, name)) for name in POSE_FIELDS}
    tracked = fingertip_positions(sequence.object, poses, sequence.hand_scale)
    truth = fingertip_positions(sequence.object, dict(sequence.gt), sequence.gt_hand_scale)
    return np.linalg.norm(tracked - truth, axis=-1)
