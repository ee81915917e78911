"""The kinematic reference of one sequence, precomputed once: joint positions and velocities,
forward kinematics of the hand, and the object's pose and velocity, per frame.

Velocities are finite differences at the sequence's rate (central, second-order one-sided at the
ends). Angular velocities are in the **world** frame; MuJoCo's free joint stores the object's
angular velocity in its body frame, so `obj_qvel` converts deliberately.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np
from numpy.typing import NDArray

from hoic.assets.hand import root_hinge_angles
from hoic.errors import SequenceError
from hoic.physics.audit import world_angular_velocity
from hoic.rotations import quat_normalize, quat_to_matrix

if TYPE_CHECKING:
    from hoic.data.sequence import Sequence
    from hoic.scene.build import Scene

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Reference:
    """Per-frame reference arrays of one sequence (T frames), all world frame.

    Attributes:
        fps: Frame rate (Hz).
        hand_qpos: Hand joint positions (T, 26): root slides (m), root hinges (rad, continuous),
            finger angles (rad).
        hand_qvel: Their finite-difference rates (T, 26).
        root_pos: Palm origin (T, 3), m.
        root_rot: Palm orientation (T, 3, 3).
        points: Hand points (T, 21, 3), m: the 16 body origins (palm first) then the 5 fingertip
            sites.
        body_quat: Orientations of the 16 hand bodies (T, 16, 4), wxyz.
        obj_pos: Object body origin (T, 3), m.
        obj_quat: Object orientation (T, 4), wxyz.
        obj_rot: Object orientation (T, 3, 3).
        obj_vel: Velocity of the object's body origin (T, 3), m/s.
        obj_omega: Object angular velocity (T, 3), rad/s, world frame.
        obj_qvel: The free-joint velocity (T, 6) in MuJoCo's convention: linear (world, m/s),
            angular (object body frame, rad/s).
    """

    fps: float
    hand_qpos: FloatArray
    hand_qvel: FloatArray
    root_pos: FloatArray
    root_rot: FloatArray
    points: FloatArray
    body_quat: FloatArray
    obj_pos: FloatArray
    obj_quat: FloatArray
    obj_rot: FloatArray
    obj_vel: FloatArray
    obj_omega: FloatArray
    obj_qvel: FloatArray

    @property
    def num_frames(self) -> int:
        """Number of frames T."""
        return int(self.hand_qpos.shape[0])


def _derivative(x: FloatArray, fps: float) -> FloatArray:
    edge = 2 if x.shape[0] >= 3 else 1
    return np.gradient(x, axis=0, edge_order=edge) * fps


def build_reference(scene: Scene, sequence: Sequence) -> Reference:
    """Computes the reference arrays of a sequence on a scene's model (which it does not modify).

    Args:
        scene: A scene built with the sequence's hand scale.
        sequence: A kinematic sequence of at least 2 frames.

    Raises:
        SequenceError: The sequence has fewer than 2 frames.
    """
    num = sequence.num_frames
    if num < 2:
        raise SequenceError("frames", f"{num} frame(s)", "use a sequence of at least 2 frames")
    model, index = scene.model, scene.index
    hinges = root_hinge_angles(sequence.hand_root_quat)
    qpos = np.concatenate([sequence.hand_root_pos, hinges, sequence.hand_joints], axis=1)
    obj_quat = quat_normalize(sequence.obj_quat)
    data = mujoco.MjData(model)
    bodies = np.concatenate([[index.palm_body], index.hand_bodies[1:]])
    points = np.empty((num, len(bodies) + len(index.fingertip_sites), 3))
    body_quat = np.empty((num, len(bodies), 4))
    for t in range(num):
        data.qpos[index.hand_qpos] = qpos[t]
        data.qpos[index.object_qpos[:3]] = sequence.obj_pos[t]
        data.qpos[index.object_qpos[3:]] = obj_quat[t]
        mujoco.mj_kinematics(model, data)
        points[t, : len(bodies)] = data.xpos[bodies]
        points[t, len(bodies) :] = data.site_xpos[index.fingertip_sites]
        body_quat[t] = data.xquat[bodies]
    fps = float(sequence.fps)
    obj_rot = quat_to_matrix(obj_quat)
    obj_vel = _derivative(np.asarray(sequence.obj_pos, dtype=np.float64), fps)
    obj_omega = world_angular_velocity(obj_quat, fps)
    return Reference(
        fps=fps,
        hand_qpos=qpos,
        hand_qvel=_derivative(qpos, fps),
        root_pos=points[:, 0].copy(),
        root_rot=quat_to_matrix(body_quat[:, 0]),
        points=points,
        body_quat=quat_normalize(body_quat),
        obj_pos=np.array(sequence.obj_pos, dtype=np.float64),
        obj_quat=obj_quat,
        obj_rot=obj_rot,
        obj_vel=obj_vel,
        obj_omega=obj_omega,
        obj_qvel=np.concatenate(
            [obj_vel, np.stack([r.T @ w for r, w in zip(obj_rot, obj_omega, strict=True)])], axis=1
        ),
    )
