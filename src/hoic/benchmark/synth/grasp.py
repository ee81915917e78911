"""Grasps found by simulation: close the fingers on a floating object, keep what holds it."""

from __future__ import annotations

import logging
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from hoic import constants as C
from hoic.assets.hand import MM, finger_axis_elevation
from hoic.assets.hand_geometry import PALM_BOX_CENTRES, PALM_BOX_HALF_SIZE
from hoic.benchmark.synth.config import GraspSearchConfig
from hoic.errors import HoicError
from hoic.rotations import quat_normalize, quat_to_matrix
from hoic.scene import HandObjectState, Scene, set_state

logger = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]

PALM = len(C.FINGERS)
"""Label of the palm in `ContactReader` results; fingers are 0–4 in `constants.FINGERS` order."""

_PALM_SURFACE = (PALM_BOX_CENTRES[0][2] - PALM_BOX_HALF_SIZE[2]) * MM
"""Palm-frame z of the palm's grasping surface at scale 1 (m)."""

# Open and closed finger angles (rad, `HAND_JOINTS` order per finger): the fingers open straight,
# the thumb out to the side in the palm plane; closing curls the fingers and swings the thumb
# across the palm. Each attempt draws its closed pose from these ranges.
_OPEN_FINGER = (0.0, 0.0, 0.0, 0.0)
_OPEN_THUMB = (-0.9, 1.0, 0.2, 0.1)
_CLOSED_FINGER_LOW = (-0.1, 1.3, 1.5, 1.2)
_CLOSED_FINGER_HIGH = (0.1, 1.6, 1.9, 1.6)
_CLOSED_THUMB_LOW = (-0.8, -0.5, -0.9, -0.9)
_CLOSED_THUMB_HIGH = (-0.2, 0.3, -0.3, -0.3)


class GenerationError(HoicError):
    """The generator could not produce a sequence with the given settings."""


class ContactReader:
    """Classifies the scene's current contacts by hand part.

    Args:
        scene: The scene whose `data.contact` is read.
    """

    def __init__(self, scene: Scene) -> None:
        model = scene.model
        self._scene = scene
        self._part = np.full(model.ngeom, -1, dtype=np.int64)
        for geom in scene.index.hand_geoms:
            body = model.body(model.geom_bodyid[geom]).name
            finger = body.split("_")[0]
            self._part[geom] = C.FINGERS.index(finger) if finger in C.FINGERS else PALM
        self._is_object = np.zeros(model.ngeom, dtype=bool)
        self._is_object[scene.index.object_geoms] = True

    def _pairs(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        data = self._scene.data
        geoms = data.contact.geom[: data.ncon]
        return geoms[:, 0], geoms[:, 1]

    def touching_parts(self) -> set[int]:
        """Hand parts (fingers 0–4, `PALM`) that touch the object."""
        g1, g2 = self._pairs()
        parts = np.concatenate(
            [self._part[g1][self._is_object[g2]], self._part[g2][self._is_object[g1]]]
        )
        return {int(p) for p in parts if p >= 0}

    def _hand_object(self) -> NDArray[np.bool_]:
        """Which of the current contacts are between the hand and the object."""
        g1, g2 = self._pairs()
        hand1, hand2 = self._part[g1] >= 0, self._part[g2] >= 0
        return (hand1 & self._is_object[g2]) | (hand2 & self._is_object[g1])

    def hand_object_count(self) -> int:
        """Number of hand–object contacts."""
        return int(np.sum(self._hand_object()))

    def deepest_overlap(self) -> float:
        """How deep the hand's geoms overlap the object's at the deepest hand–object contact
        (m, ≥ 0; 0 without contacts)."""
        data = self._scene.data
        overlaps = -data.contact.dist[: data.ncon][self._hand_object()]
        return float(max(overlaps.max(), 0.0)) if overlaps.size else 0.0

    def object_touches_other(self) -> bool:
        """Whether the object touches anything but the hand (the table, say)."""
        g1, g2 = self._pairs()
        other1 = (self._part[g1] < 0) & ~self._is_object[g1]
        other2 = (self._part[g2] < 0) & ~self._is_object[g2]
        return bool(np.any(self._is_object[g2] & other1) or np.any(self._is_object[g1] & other2))


@dataclass(frozen=True)
class Grasp:
    """A grasp that held the object, and the simulation state it left.

    Attributes:
        touch_angles: Finger angles at which each finger first touched the object (rad, (20,)),
            or its closed angles for fingers that never touched.
        flex_direction: Per finger joint, +1 or −1 towards closing, 0 for the finger abductions
            (20,).
        touching: Hand parts in contact after the hold test (fingers 0–4, `PALM`).
        squeeze: Grip flexion beyond the touching angles (rad).
        attempts: Attempts the search needed.
    """

    touch_angles: FloatArray
    flex_direction: FloatArray
    touching: frozenset[int]
    squeeze: float
    attempts: int

    def grip(self, squeeze: float | FloatArray) -> FloatArray:
        """Finger targets (20,) that squeeze `squeeze` rad beyond touching (per finger if (5,))."""
        per_joint = np.repeat(np.broadcast_to(np.asarray(squeeze, dtype=np.float64), (5,)), 4)
        return self.touch_angles + per_joint * self.flex_direction


def _random_quat(rng: np.random.Generator) -> FloatArray:
    return quat_normalize(rng.normal(size=4))


def _closed_pose(rng: np.random.Generator) -> tuple[FloatArray, FloatArray]:
    opened = np.array(_OPEN_FINGER * 4 + _OPEN_THUMB)
    closed = np.concatenate(
        [rng.uniform(_CLOSED_FINGER_LOW, _CLOSED_FINGER_HIGH) for _ in range(4)]
        + [rng.uniform(_CLOSED_THUMB_LOW, _CLOSED_THUMB_HIGH)]
    )
    return opened, closed


def _hand_orientation(rng: np.random.Generator, max_elevation: float) -> FloatArray:
    while True:
        quat = _random_quat(rng)
        if abs(float(finger_axis_elevation(quat))) <= max_elevation:
            return quat


def _step(scene: Scene, steps: int, hold: HandObjectState | None = None) -> None:
    """Steps the simulation; with `hold`, the object is put back to its pose after every step."""
    model, data, index = scene.model, scene.data, scene.index
    for _ in range(steps):
        mujoco.mj_step(model, data)
        if hold is not None:
            data.qpos[index.object_qpos[:3]] = hold.obj_pos
            data.qpos[index.object_qpos[3:]] = hold.obj_quat
            data.qvel[index.object_dofs] = 0.0


def object_in_palm(scene: Scene) -> FloatArray:
    """The object's centre of mass in the palm frame (m), shape (3,)."""
    data, index = scene.data, scene.index
    rotation = data.xmat[index.palm_body].reshape(3, 3)
    return rotation.T @ (data.xipos[index.object_body] - data.xpos[index.palm_body])


def _attempt(
    scene: Scene,
    reader: ContactReader,
    config: GraspSearchConfig,
    centre: FloatArray,
    rng: np.random.Generator,
) -> Grasp | None:
    model, index = scene.model, scene.index
    hand_quat = _hand_orientation(rng, config.max_finger_elevation)
    obj_quat = _random_quat(rng)
    hand_rotation = quat_to_matrix(hand_quat)
    vertices = scene.object.visual_vertices @ quat_to_matrix(obj_quat).T
    # Distance from the object's origin to its surface towards the palm (palm normal is +z).
    reach = float(np.max(vertices @ hand_rotation[:, 2]))
    offset = rng.uniform(config.palm_offset_low, config.palm_offset_high)
    scale = scene.config.hand.scale
    offset_palm = np.array(
        [offset[0] * scale, offset[1] * scale, _PALM_SURFACE * scale - reach - offset[2]]
    )
    opened, closed = _closed_pose(rng)
    start = HandObjectState(
        hand_root_pos=centre - hand_rotation @ offset_palm,
        hand_root_quat=hand_quat,
        hand_joints=opened,
        obj_pos=centre,
        obj_quat=obj_quat,
    )
    set_state(scene, start)
    if reader.hand_object_count() > 0:
        return None
    gravity = model.opt.gravity.copy()
    model.opt.gravity[:] = 0.0
    try:
        return _close_and_test(scene, reader, config, start, opened, closed, gravity, rng)
    finally:
        model.opt.gravity[:] = gravity
        model.dof_damping[index.object_dofs] = 0.0


def _close_and_test(
    scene: Scene,
    reader: ContactReader,
    config: GraspSearchConfig,
    start: HandObjectState,
    opened: FloatArray,
    closed: FloatArray,
    gravity: FloatArray,
    rng: np.random.Generator,
) -> Grasp | None:
    model, data, index = scene.model, scene.data, scene.index
    dt = model.opt.timestep
    fingers = index.actuators[len(C.ROOT_JOINTS) :]
    direction = np.sign(closed - opened)
    direction[[4 * f for f in range(4)]] = 0.0  # finger abductions stay where they are
    touch = closed.copy()
    touched = np.zeros(len(C.FINGERS), dtype=bool)
    steps = max(1, round(config.close_time / dt))
    for k in range(1, steps + 1):
        parts = reader.touching_parts()
        for f in range(len(C.FINGERS)):
            joints = slice(4 * f, 4 * f + 4)
            if touched[f]:
                continue
            if f in parts:
                touched[f] = True
                touch[joints] = data.qpos[index.finger_qpos[joints]]
                data.ctrl[fingers[joints]] = (
                    touch[joints] + config.touch_squeeze * direction[joints]
                )
            else:
                data.ctrl[fingers[joints]] = opened[joints] + (closed - opened)[joints] * k / steps
        _step(scene, 1, hold=start)
    if not touched[C.FINGERS.index("thumb")] or touched.sum() < 2:
        return None
    # Tighten with the object free (gravity off, lightly damped, so it settles between the
    # fingers instead of being flung by unbalanced squeezes), then test against gravity.
    squeeze = float(rng.uniform(*config.squeeze))
    model.dof_damping[index.object_dofs] = (3.0, 3.0, 3.0, 0.003, 0.003, 0.003)
    settle = max(1, round(config.settle_time / dt))
    ramp = settle * 2 // 3
    for k in range(1, settle + 1):
        s = config.touch_squeeze + (squeeze - config.touch_squeeze) * min(1.0, k / ramp)
        grip = np.where(np.repeat(touched, 4), touch + s * direction, closed)
        data.ctrl[fingers] = grip
        _step(scene, 1)
    model.dof_damping[index.object_dofs] = 0.0
    model.opt.gravity[:] = gravity
    before = object_in_palm(scene)
    warnings = sum(w.number for w in data.warning)
    hold_steps = max(2, round(config.hold_time / dt))
    _step(scene, hold_steps // 2)
    halfway = object_in_palm(scene)
    _step(scene, hold_steps - hold_steps // 2)
    after = object_in_palm(scene)
    drift = float(np.linalg.norm(after - before))
    creep = float(np.linalg.norm(after - halfway))
    parts = reader.touching_parts()
    if (
        drift > config.max_hold_drift
        or creep > config.max_hold_creep
        or sum(w.number for w in data.warning) > warnings
        or reader.object_touches_other()
        or C.FINGERS.index("thumb") not in parts
        or len(parts) < config.min_touching
        or reader.deepest_overlap() > config.max_overlap
    ):
        return None
    return Grasp(
        touch_angles=np.where(np.repeat(touched, 4), touch, closed),
        flex_direction=direction,
        touching=frozenset(parts),
        squeeze=squeeze,
        attempts=0,
    )


def find_grasp(
    scene: Scene,
    config: GraspSearchConfig,
    centre: FloatArray,
    rng: np.random.Generator,
) -> Grasp:
    """Searches for a grasp of the scene's object floating at `centre`.

    On success the scene is left in the held state (gravity on, the object free in the hand),
    ready for manipulation.

    Args:
        scene: A scene built with `build_ground_truth_scene`.
        config: Search settings.
        centre: Where the object's origin floats, world (m), shape (3,).
        rng: Random source.

    Returns:
        The grasp.

    Raises:
        GenerationError: No attempt held the object.
    """
    reader = ContactReader(scene)
    for attempt in range(1, config.max_attempts + 1):
        grasp = _attempt(scene, reader, config, centre, rng)
        if grasp is not None:
            logger.debug("grasp found after %d attempts", attempt)
            return Grasp(
                grasp.touch_angles, grasp.flex_direction, grasp.touching, grasp.squeeze, attempt
            )
    raise GenerationError(
        f"no grasp of {scene.object.name!r} held the object in {config.max_attempts} attempts; "
        "fix: raise grasp.max_attempts or widen grasp.palm_offset_low/high"
    )
