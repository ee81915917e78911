"""Ids and addresses of everything hoic touches in a compiled scene, resolved once by name."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from hoic import constants as C
from hoic.errors import AssetError

IntArray = NDArray[np.int64]


def _ids(model: mujoco.MjModel, kind: mujoco.mjtObj, names: tuple[str, ...]) -> IntArray:
    ids = np.array([mujoco.mj_name2id(model, kind, n) for n in names], dtype=np.int64)
    missing = [n for n, i in zip(names, ids, strict=True) if i < 0]
    if missing:
        raise AssetError(
            f"model lacks {kind.name} {missing}; build it with hoic.scene.build_scene or "
            "hoic.assets.hand.build_hand_spec"
        )
    return ids


@dataclass(frozen=True)
class SceneIndex:
    """Indices into a compiled scene's arrays.

    Attributes:
        hand_joints: Joint ids of the 26 hand DoFs, `constants.HAND_DOFS` order.
        hand_qpos: `qpos` addresses of the 26 hand DoFs.
        hand_dofs: `qvel` addresses of the 26 hand DoFs.
        finger_qpos: `qpos` addresses of the 20 finger joints.
        root_hinge_qpos: `qpos` addresses of yaw, pitch, roll.
        actuators: Actuator ids, same order as `hand_joints`.
        palm_body: Body id of the palm (the hand root).
        hand_bodies: Body ids of palm and phalanges, `constants.HAND_BODIES` order.
        hand_geoms: Geom ids of the hand's collision geoms, `constants.HAND_GEOMS` order.
        fingertip_sites: Site ids of the fingertips, `constants.FINGERTIP_SITES` order.
        object_body: Body id of the object.
        object_qpos: `qpos` addresses of the object's free joint (position 3, quaternion 4).
        object_dofs: `qvel` addresses of the free joint (linear world 3, angular body-frame 3).
        object_geoms: Geom ids of the object's collision geoms.
        object_visual_geom: Geom id of the object's visual mesh.
        camera: Camera id of the tracker camera.
    """

    hand_joints: IntArray
    hand_qpos: IntArray
    hand_dofs: IntArray
    finger_qpos: IntArray
    root_hinge_qpos: IntArray
    actuators: IntArray
    palm_body: int
    hand_bodies: IntArray
    hand_geoms: IntArray
    fingertip_sites: IntArray
    object_body: int
    object_qpos: IntArray
    object_dofs: IntArray
    object_geoms: IntArray
    object_visual_geom: int
    camera: int

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> SceneIndex:
        """Resolves every id by name.

        Raises:
            AssetError: If the model is not a hoic scene.
        """
        obj = mujoco.mjtObj
        joints = _ids(model, obj.mjOBJ_JOINT, C.HAND_DOFS)
        qpos = model.jnt_qposadr[joints].astype(np.int64)
        object_body = int(_ids(model, obj.mjOBJ_BODY, (C.OBJECT_BODY,))[0])
        object_joint = int(_ids(model, obj.mjOBJ_JOINT, (C.OBJECT_JOINT,))[0])
        collision_names = tuple(
            model.geom(i).name
            for i in range(model.ngeom)
            if model.geom(i).name.startswith(C.OBJECT_COLLISION_PREFIX)
        )
        if not collision_names:
            raise AssetError("model has no object collision geoms; build it with build_scene")
        finger = len(C.ROOT_JOINTS)
        return cls(
            hand_joints=joints,
            hand_qpos=qpos,
            hand_dofs=model.jnt_dofadr[joints].astype(np.int64),
            finger_qpos=qpos[finger:],
            root_hinge_qpos=qpos[len(C.ROOT_SLIDES) : finger],
            actuators=_ids(model, obj.mjOBJ_ACTUATOR, C.HAND_DOFS),
            palm_body=int(_ids(model, obj.mjOBJ_BODY, (C.PALM_BODY,))[0]),
            hand_bodies=_ids(model, obj.mjOBJ_BODY, C.HAND_BODIES),
            hand_geoms=_ids(model, obj.mjOBJ_GEOM, C.HAND_GEOMS),
            fingertip_sites=_ids(model, obj.mjOBJ_SITE, C.FINGERTIP_SITES),
            object_body=object_body,
            object_qpos=model.jnt_qposadr[object_joint] + np.arange(7, dtype=np.int64),
            object_dofs=model.jnt_dofadr[object_joint] + np.arange(6, dtype=np.int64),
            object_geoms=_ids(model, obj.mjOBJ_GEOM, collision_names),
            object_visual_geom=int(_ids(model, obj.mjOBJ_GEOM, (C.OBJECT_VISUAL_GEOM,))[0]),
            camera=int(_ids(model, obj.mjOBJ_CAMERA, (C.CAMERA,))[0]),
        )
