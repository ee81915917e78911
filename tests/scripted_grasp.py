"""A scripted grasp: the hand closes on an object lying on the table, lifts it and holds it,
through MuJoCo's PD actuators alone. The tests use it as a motion known to be physically real."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from hoic import constants as C
from hoic.rotations import quat_from_axis_angle
from hoic.scene import HandObjectState, Scene, set_state

# The grasp: hand pose relative to the object lying on the table, thumb pre-shape, closed-hand
# finger targets (beyond the contact pose, so that the servos squeeze), all rad in
# `constants.HAND_JOINTS` order per finger (abduction, then three flexion joints). Found by a
# small random search over these values that maximised the banana's lift with < 2 mm slip.
_ROOT_OFFSET = np.array([0.027, -0.08, 0.047])
_PRESHAPE_THUMB = (-0.07, 0.91, -0.88, -0.78)
_GRASP_TARGETS: dict[str, tuple[float, float, float, float]] = {
    "index": (0.0, 0.89, 1.09, 1.0),
    "middle": (0.0, 0.89, 1.09, 1.0),
    "ring": (0.0, 0.89, 1.09, 1.0),
    "little": (0.0, 0.89, 1.09, 1.0),
    "thumb": (-0.6, -0.36, -0.24, -0.64),
}
_LIFT = 0.15
"""Height the hand's root target rises after closing (m)."""


@dataclass(frozen=True)
class GraspResult:
    """What the scripted grasp achieved.

    Attributes:
        lift: Height the object's body origin rose (m).
        hand_contacts: Hand–object contacts at the end.
        warnings: MuJoCo warnings raised during the run.
    """

    lift: float
    hand_contacts: int
    warnings: int


def _hand_object_contacts(scene: Scene) -> int:
    hand = set(scene.index.hand_geoms.tolist())
    obj = set(scene.index.object_geoms.tolist())
    return sum(
        1
        for c in scene.data.contact[: scene.data.ncon]
        if (c.geom1 in hand and c.geom2 in obj) or (c.geom2 in hand and c.geom1 in obj)
    )


def _step_towards(scene: Scene, target: np.ndarray, seconds: float) -> None:
    """Moves the actuator targets linearly from their current values to `target`."""
    actuators = scene.index.actuators
    start = scene.data.ctrl[actuators].copy()
    steps = max(1, round(seconds / scene.model.opt.timestep))
    for k in range(1, steps + 1):
        scene.data.ctrl[actuators] = start + (target - start) * k / steps
        mujoco.mj_step(scene.model, scene.data)


def scripted_grasp(scene: Scene) -> GraspResult:
    """Grasps the object lying on the table from above, lifts it 15 cm and holds it.

    Args:
        scene: A scene built with a table; the object is placed on it.
    """
    table = scene.config.table_height or 0.0
    half_thickness = float(np.ptp(scene.object.visual_vertices[:, 0])) / 2
    x, y, _ = scene.config.workspace
    # Lie the object down along world x: body z (its long axis) → world x, body x → world −z.
    lying = quat_from_axis_angle(np.array([0.0, 1.0, 0.0]), np.pi / 2)
    obj_pos = np.array([x, y, table + half_thickness + 0.001])
    joints = np.zeros(C.NUM_FINGER_JOINTS)
    joints[16:] = _PRESHAPE_THUMB
    start = HandObjectState(
        hand_root_pos=obj_pos + _ROOT_OFFSET,
        hand_root_quat=np.array([1.0, 0.0, 0.0, 0.0]),
        hand_joints=joints,
        obj_pos=obj_pos,
        obj_quat=lying,
    )
    set_state(scene, start)
    z0 = float(scene.data.xpos[scene.index.object_body, 2])
    target = scene.data.ctrl[scene.index.actuators].copy()
    _step_towards(scene, target, 0.2)
    target[6:] = np.concatenate([_GRASP_TARGETS[f] for f in C.FINGERS])
    _step_towards(scene, target, 0.6)
    target[2] += _LIFT
    _step_towards(scene, target, 0.6)
    _step_towards(scene, target, 0.3)
    return GraspResult(
        lift=float(scene.data.xpos[scene.index.object_body, 2]) - z0,
        hand_contacts=_hand_object_contacts(scene),
        warnings=int(sum(w.number for w in scene.data.warning)),
    )
