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
(`GripProbe.push_out`), where an episode starts (`EnvConfig.push_out_start`). Where the
tracker put the object itself beside the grasp, so that even the pushed-out and closed pose
drops it, `GripProbe.start` moves the object onto the hand instead
(`EnvConfig.fit_object_start`).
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
HELD_DRIFT = 0.02
"""Displacement (m) of the object, while the hand holds a start pose for a few policy steps,
from which the start counts as dropping it (a held object moves by millimetres; a dropped one
falls ~5 cm in 0.1 s)."""
FIT_LIMIT = 0.012
"""Largest translation (m) of the object that `GripProbe.fit_object` applies (a few times the
tracker's mean object error of ~4 mm)."""
FIT_DAMPING = 0.05
"""Damping of the object fit's Gauss–Newton step: with one or two segments near the object it
keeps the translation small along the directions they do not fix."""

_STATE = mujoco.mjtState.mjSTATE_INTEGRATION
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
        self._palm_geoms = index.hand_geoms[:_PALM_GEOMS]
        self._object_position = index.object_qpos[:3]
        self._object_body = int(index.object_body)
        self._hand_qpos = index.hand_qpos
        self._fromto = np.zeros(6)
        self._jacobian = np.zeros((3, model.nv))
        self._state = np.empty(mujoco.mj_stateSize(model, _STATE))
        self._scratch: mujoco.MjData | None = None

    def _closest(
        self, data: mujoco.MjData, geoms: NDArray[np.int64]
    ) -> tuple[float, FloatArray | None, int]:
        """The smallest signed distance (m, < `GRIP_NONE`) of `geoms` to the object, with its
        nearest points (6,) and geom (None and −1 when all are farther)."""
        model, fromto = self._model, self._fromto
        best, best_fromto, best_geom = GRIP_NONE, None, -1
        for geom in geoms:
            for other in self._object_geoms:
                distance = mujoco.mj_geomDistance(model, data, geom, other, GRIP_NONE, fromto)
                if distance < best:
                    best, best_fromto, best_geom = distance, fromto.copy(), int(geom)
        return best, best_fromto, best_geom

    def _nearest(self, data: mujoco.MjData, finger: int) -> tuple[float, FloatArray | None]:
        """The finger's signed distance to the object (m, < `GRIP_NONE`) and the joint-space
        gradient Jᵀn by which moving its joints presses its nearest point in (None when it is
        farther, touching exactly, or cannot press in); `mj_comPos` must be current."""
        model = self._model
        best, best_fromto, best_geom = self._closest(data, self._finger_geoms[finger])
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

    def fit_object(self, data: mujoco.MjData, rounds: int = 3) -> None:
        """Translates the object so that the palm and each finger near it (within `GRIP_NONE`)
        touch it at `PUSH_OUT_DEPTH` as nearly as possible (damped Gauss–Newton on their signed
        distances, at most `FIT_LIMIT` in all; needs two of them near the object), and updates
        the kinematics.

        Args:
            data: The state to change (after `mj_kinematics`).
            rounds: Steps (each linearises the distances anew).
        """
        model, position = self._model, self._object_position
        start = data.qpos[position].copy()
        groups = [*self._finger_geoms, self._palm_geoms]
        for _ in range(rounds):
            rows, gaps = [], []
            for geoms in groups:
                distance, fromto, _ = self._closest(data, geoms)
                if fromto is None or abs(distance) < 1e-6:
                    continue
                into = (fromto[3:] - fromto[:3]) / distance  # the object moved along it sinks in
                rows.append(into)
                gaps.append(distance + PUSH_OUT_DEPTH)
            if len(rows) < 2:
                return
            jacobian, gap = np.array(rows), np.array(gaps)  # d(distance)/d(translation)
            normal = jacobian.T @ jacobian + FIT_DAMPING * np.eye(3)
            step = -np.linalg.solve(normal, jacobian.T @ gap)
            moved = data.qpos[position] + step - start
            length = float(np.linalg.norm(moved))
            if length > FIT_LIMIT:
                moved *= FIT_LIMIT / length
            data.qpos[position] = start + moved
            mujoco.mj_kinematics(model, data)
            if float(np.linalg.norm(step)) < 2e-4:
                return

    def drift(self, data: mujoco.MjData, nstep: int) -> float:
        """How far (m) the object moves in `nstep` simulator steps from the state in `data`
        while the hand's servos hold its pose and nothing else acts (on a copy; `data` stays).
        Infinite where the copy's state stops being finite."""
        model = self._model
        if self._scratch is None:
            self._scratch = mujoco.MjData(model)
        scratch = self._scratch
        mujoco.mj_getState(model, data, self._state, _STATE)
        mujoco.mj_setState(model, scratch, self._state, _STATE)
        scratch.ctrl[: len(self._hand_qpos)] = scratch.qpos[self._hand_qpos]
        scratch.xfrc_applied[:] = 0.0
        before = data.xpos[self._object_body].copy()
        mujoco.mj_step(model, scratch, nstep=nstep)
        mujoco.mj_kinematics(model, scratch)
        after = scratch.xpos[self._object_body]
        return float(np.linalg.norm(after - before)) if np.all(np.isfinite(after)) else np.inf

    def start(
        self,
        data: mujoco.MjData,
        qpos: NDArray[np.int64],
        close: bool,
        fit_object: bool,
        nstep: int,
    ) -> None:
        """Prepares a start pose: `push_out` (with `close`); then, with `fit_object`, where that
        pose drops the object (`drift` over `nstep` steps ≥ `HELD_DRIFT`), the same from the
        pose with the object fitted onto the hand (`fit_object`), kept if the object drifts
        less from it. A start that holds is left as `push_out` made it.

        Args:
            data: The reference pose (after `mj_kinematics`), changed in place.
            qpos: The `qpos` addresses of the 20 finger joints.
            close: `push_out`'s ``close``.
            fit_object: Try the object fitted onto the hand where the pose drops it.
            nstep: Simulator steps of the hold check (a few policy steps).
        """
        given = data.qpos.copy() if fit_object else None
        self.push_out(data, qpos, close)
        if given is None:
            return
        dropped = self.drift(data, nstep)
        if dropped < HELD_DRIFT:
            return
        pushed = data.qpos.copy()
        data.qpos[:] = given
        mujoco.mj_kinematics(self._model, data)
        self.fit_object(data)
        self.push_out(data, qpos, close)
        if self.drift(data, nstep) >= dropped:
            data.qpos[:] = pushed
            mujoco.mj_kinematics(self._model, data)
