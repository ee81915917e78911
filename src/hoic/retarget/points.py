"""Where a layout's keypoints are on a motion of hoic's hand: forward kinematics of the hand
alone (`hoic.retarget.ik.ik_model`), per frame."""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hoic.retarget.ik import ik_model
from hoic.retarget.layouts import KeypointLayout
from hoic.rotations import quat_normalize

FloatArray = NDArray[np.float64]


def hand_keypoints(
    layout: KeypointLayout,
    hand_scale: float,
    root_pos: ArrayLike,
    root_quat: ArrayLike,
    joints: ArrayLike,
    model: mujoco.MjModel | None = None,
) -> FloatArray:
    """The layout's keypoints on a hand motion (T, K, 3), m, world frame.

    Args:
        layout: The keypoints.
        hand_scale: The hand's size.
        root_pos: Palm positions (T, 3), m.
        root_quat: Palm orientations (T, 4), wxyz.
        joints: Finger angles (T, 20), rad, `hoic.constants.HAND_JOINTS` order.
        model: The hand model of that size (`ik_model(hand_scale)`), to reuse one.
    """
    model = model if model is not None else ik_model(hand_scale)
    data = mujoco.MjData(model)
    sites = np.array([model.site(name).id for name in layout.sites], dtype=np.int64)
    qpos = np.concatenate(
        [np.asarray(root_pos), quat_normalize(root_quat), np.asarray(joints)], axis=1
    )
    out = np.empty((qpos.shape[0], len(sites), 3))
    for t, q in enumerate(qpos):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        out[t] = data.site_xpos[sites]
    return out
