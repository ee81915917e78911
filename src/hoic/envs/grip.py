"""The grip prior: where the reference puts a finger on the object, the joint direction that
presses it in.

Poses carry no force: a hand that reaches the tracked finger angles exactly touches the object
without squeezing it, and the object slips out (`hoic experiment ceiling`: 20–90 drops a minute
on the true poses, 0.2–3.6 with the ground truth's own servo targets, which squeeze). For each
finger, `GripProbe.directions` finds its segment nearest to the object at a reference frame; when
that segment is within `GRIP_FULL` of the object (or inside it), the finger's direction is the
unit joint-space vector Jᵀn/‖Jᵀn‖ (n: the direction into the object at the nearest point, J: the
point's Jacobian over the finger's 4 joints) that moves the point into the object fastest; its
weight falls linearly to 0 at `GRIP_NONE`. `ActionConfig.grip` scales it into the PD targets.
The same gradient lifts fingers that a tracker sank deep into the object
(`GripProbe.push_out`), where an episode starts (`EnvConfig.push_out_start`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import mujoco
import numpy as np
from numpy.typing import NDArray

from hoic import constants as C

if TYPE_CHECKING:
    from hoic.scene.index import SceneIndex

FloatArray = NDArray[np.float64]

GRIP_FULL = 0.004
"""Distance (m) up to which a finger segment counts as on the object (full weight)."""
GRIP_NONE = 0.008
"""Distance (m) from which it counts as off the object (no weight)."""
PUSH_OUT_DEPTH = 5e-4
"""Depth (m) down to which `GripProbe.push_out` lifts a finger that sinks deeper into the
object. A held grasp's own fingers sit a fraction of a millimetre deep; lifting those clear
would release the object exactly where the simulation restarts."""

_SEGMENTS = len(C.SEGMENTS)
_JOINTS = C.NUM_FINGER_JOINTS // len(C.FINGERS)
_PALM_GEOMS = len(C.PALM_GEOMS)


class GripProbe:
    """Computes grip directions on a model whose data holds a reference pose.

    Args:
        model: A hoic scene's model.
        index: Its ids.
    """

    def __init__(self, model: mujoco.MjModel, index: SceneIndex) -> None:
        self._model = model
        self._finger_geoms = index.hand_geoms[_PALM_GEOMS:].reshape(len(C.FINGERS), _SEGMENTS)
        self._object_geoms = index.object_geoms
        self._dofs = index.hand_dofs[6:].reshape(len(C.FINGERS), _JOINTS)
        self._joints = index.hand_joints[6:].reshape(len(C.FINGERS), _JOINTS)
        self._fromto = np.zeros(6)
        self._jacobian = np.zeros((3, model.nv))

    def _nearest(self, data: mujoco.MjData, finger: int) -> tuple[float, FloatArray | None]:
        """The finger's signed distance to the object (m, < `GRIP_NONE`) and the joint-space
        gradient Jᵀn by which moving its joints presses its nearest point in (None when it is
        farther, touching exactly, or cannot press in); `mj_comPos` must be current."""
        model, fromto = self._model, self._fromto
        best, best_fromto, best_geom = GRIP_NONE, None, -1
        for geom in self._finger_geoms[finger]:
            for other in self._object_geoms:
                distance = mujoco.mj_geomDistance(model, data, geom, other, GRIP_NONE, fromto)
                if distance < best:
                    best, best_fromto, best_geom = distance, fromto.copy(), int(geom)
        if best_fromto is None or abs(best) < 1e-6:
            return best, None
        into = (best_fromto[3:] - best_fromto[:3]) / best  # towards the inside either way
        body = int(model.geom_bodyid[best_geom])
        mujoco.mj_jac(model, data, self._jacobian, None, best_fromto[:3], body)
        pull = self._jacobian[:, self._dofs[finger]].T @ into
        return best, (pull if float(np.linalg.norm(pull)) > 1e-9 else None)

    def directions(self, data: mujoco.MjData, out: FloatArray) -> None:
        """Writes the weighted grip directions of the pose in `data` (after `mj_kinematics`)
        into `out` (20,), `constants.HAND_JOINTS` order; zero for fingers off the object."""
        out[:] = 0.0
        mujoco.mj_comPos(self._model, data)  # the Jacobian needs the com-based motion axes
        for finger in range(len(self._finger_geoms)):
            distance, pull = self._nearest(data, finger)
            if pull is None:
                continue
            weight = min(1.0, (GRIP_NONE - distance) / (GRIP_NONE - GRIP_FULL))
            out[finger * _JOINTS : (finger + 1) * _JOINTS] = weight * pull / np.linalg.norm(pull)

    def push_out(
        self, data: mujoco.MjData, qpos: NDArray[np.int64], close: bool = False, rounds: int = 3
    ) -> None:
        """Moves every finger that is deeper inside the object than `PUSH_OUT_DEPTH` out to it,
        by Gauss–Newton steps along its press-in gradient (the other joints stay), and updates
        the kinematics. A tracker's fingers sink into the object by millimetres; starting the
        simulation there kicks the object out of the hand within a few frames. With `close`,
        the fingers off the object but within `GRIP_NONE` of it (the ones the grip prior
        presses in) are closed onto it to the same depth: a tracker that lifted the fingers of
        a pinch puts the object in the air, and a simulation started there drops it at once.
        A step that does not move the finger towards that depth is undone (deep inside, the
        nearest points can give a poor direction), as is one that a joint limit stops.

        Args:
            data: The state to change (after `mj_kinematics`).
            qpos: The `qpos` addresses of the 20 finger joints.
            close: Also close the fingers near the object onto it.
            rounds: Steps per finger (each linearises the distance anew).
        """
        model, target = self._model, -PUSH_OUT_DEPTH
        for finger in range(len(self._finger_geoms)):
            joints = qpos[finger * _JOINTS : (finger + 1) * _JOINTS]
            low = model.jnt_range[self._joints[finger], 0]
            high = model.jnt_range[self._joints[finger], 1]
            for _ in range(rounds):
                mujoco.mj_comPos(model, data)
                distance, pull = self._nearest(data, finger)
                if pull is None or not (distance < target or (close and distance > 0.0)):
                    break
                start = data.qpos[joints].copy()
                step = (distance - target) * pull / float(pull @ pull)
                data.qpos[joints] = np.clip(start + step, low, high)
                mujoco.mj_kinematics(model, data)
                moved = self._nearest(data, finger)[0]
                if (moved <= distance) if distance < target else (moved >= distance):
                    data.qpos[joints] = start
                    mujoco.mj_kinematics(model, data)
                    break
