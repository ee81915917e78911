"""Moving the scene to a sequence frame and reading the frame back."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hoic.assets.hand import root_hinge_angles
from hoic.rotations import quat_normalize

if TYPE_CHECKING:
    from hoic.data.sequence import Sequence
    from hoic.scene.build import Scene

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class HandObjectState:
    """The pose of hand and object in one frame, in the sequence format's terms.

    Attributes:
        hand_root_pos: Palm origin in the world (3,), m.
        hand_root_quat: Palm orientation (4,), wxyz.
        hand_joints: Finger angles (20,), rad, `constants.HAND_JOINTS` order.
        obj_pos: Object body origin in the world (3,), m.
        obj_quat: Object orientation (4,), wxyz.
    """

    hand_root_pos: FloatArray
    hand_root_quat: FloatArray
    hand_joints: FloatArray
    obj_pos: FloatArray
    obj_quat: FloatArray


def frame_state(sequence: Sequence, t: int) -> HandObjectState:
    """Returns frame `t` of a sequence as a state."""
    return HandObjectState(
        hand_root_pos=sequence.hand_root_pos[t],
        hand_root_quat=sequence.hand_root_quat[t],
        hand_joints=sequence.hand_joints[t],
        obj_pos=sequence.obj_pos[t],
        obj_quat=sequence.obj_quat[t],
    )


def hand_qpos(scene: Scene, state: HandObjectState) -> FloatArray:
    """Returns the 26 hand joint positions of a state.

    The root hinge angles are chosen nearest to the scene's current ones (yaw and roll turn
    freely, so several angle triples give the same orientation).
    """
    current = scene.data.qpos[scene.index.root_hinge_qpos]
    hinges = root_hinge_angles(np.asarray(state.hand_root_quat)[None], reference=current)[0]
    return np.concatenate([state.hand_root_pos, hinges, state.hand_joints])


def set_state(
    scene: Scene,
    state: HandObjectState,
    hand_velocity: ArrayLike | None = None,
    object_velocity: ArrayLike | None = None,
) -> None:
    """Puts hand and object in `state`, sets the actuator targets to it, and runs `mj_forward`.

    Args:
        scene: The scene to modify.
        state: The pose to set.
        hand_velocity: Hand joint velocities (26,) in `HAND_DOFS` order; zero if None.
        object_velocity: Free-joint velocity (6,): linear (world, m/s) then angular (object
            body frame, rad/s, MuJoCo's convention); zero if None.
    """
    index, data = scene.index, scene.data
    qpos = hand_qpos(scene, state)
    data.qpos[index.hand_qpos] = qpos
    data.qpos[index.object_qpos[:3]] = state.obj_pos
    data.qpos[index.object_qpos[3:]] = quat_normalize(state.obj_quat)
    data.qvel[:] = 0.0
    if hand_velocity is not None:
        data.qvel[index.hand_dofs] = hand_velocity
    if object_velocity is not None:
        data.qvel[index.object_dofs] = object_velocity
    data.ctrl[index.actuators] = qpos
    mujoco.mj_forward(scene.model, data)


def read_state(scene: Scene) -> HandObjectState:
    """Returns the current pose of hand and object (forward kinematics must be current)."""
    index, data = scene.index, scene.data
    return HandObjectState(
        hand_root_pos=data.xpos[index.palm_body].copy(),
        hand_root_quat=quat_normalize(data.xquat[index.palm_body]),
        hand_joints=data.qpos[index.finger_qpos].copy(),
        obj_pos=data.qpos[index.object_qpos[:3]].copy(),
        obj_quat=quat_normalize(data.qpos[index.object_qpos[3:]]),
    )


def motion_qpos(
    scene: Scene,
    hand_root_pos: ArrayLike,
    hand_root_quat: ArrayLike,
    hand_joints: ArrayLike,
    obj_pos: ArrayLike,
    obj_quat: ArrayLike,
) -> tuple[FloatArray, FloatArray]:
    """The joint positions of a motion (the sequence format's pose fields, each (T, width)):
    the hand's 26 (T, 26), root hinges continuous from the scene's current ones, and the
    object's free joint (T, 7), quaternions normalised."""
    reference = scene.data.qpos[scene.index.root_hinge_qpos]
    hinges = root_hinge_angles(np.asarray(hand_root_quat), reference=reference)
    hand = np.concatenate([hand_root_pos, hinges, hand_joints], axis=1)
    return hand, np.concatenate([obj_pos, quat_normalize(obj_quat)], axis=1)


def read_hand_points(scene: Scene, out: FloatArray) -> None:
    """Writes the 21 hand points of the scene's current kinematics into `out` (21, 3), m: the
    16 body origins in `constants.HAND_BODIES` order (palm first), then the 5 fingertip sites
    in `constants.FINGERTIP_SITES` order."""
    index, data = scene.index, scene.data
    split = len(index.hand_bodies)
    out[:split] = data.xpos[index.hand_bodies]
    out[split:] = data.site_xpos[index.fingertip_sites]
