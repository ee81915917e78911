"""The contact-dependent artefacts: push-in, lift and sliding, from the ground-truth contacts.

The ground-truth contacts are read once per frame from MuJoCo at the kinematic pose; push-ins and
lifts then move the finger's flexion joints so that its contact points move along the contact
normals (`move_contact_points`), and slides move the object in the hand-root frame.

The scene and physics packages are imported inside the functions that need them, so that
importing `hoic.data` stays free of them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hoic import constants as C
from hoic.benchmark.tracker.config import LiftConfig, PushInConfig, SlidingConfig
from hoic.benchmark.tracker.events import TrackerEvents
from hoic.benchmark.tracker.intervals import ramp_weights, renewal, runs
from hoic.constants import JOINT_LOWER, JOINT_UPPER
from hoic.data.sequence import HAND_SCALE_KEY, Sequence
from hoic.errors import ConfigError
from hoic.rotations import quat_from_rotvec, quat_multiply, quat_to_matrix

if TYPE_CHECKING:
    from hoic.physics.contacts import Contacts
    from hoic.scene.build import Scene

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

_JOINTS_PER_FINGER = 4
_DAMPING = 0.005
"""Damping λ (m/rad) of the least-squares joint step; directions the finger cannot move along
(singular values of the Jacobian well below λ) are left alone."""


# ----------------------------------------------------------------------------------------------
# Ground-truth contacts


def scene_for(ground_truth: Sequence, scene: Scene | None) -> Scene:
    """The given scene after checks, or one built for the ground truth's object and hand size."""
    scale = ground_truth.hand_scale
    if scene is None:
        from hoic.config import HandConfig, SceneConfig
        from hoic.scene.build import build_scene

        return build_scene(ground_truth.object, SceneConfig(hand=HandConfig(scale=scale)))
    if scene.object.name != ground_truth.object:
        raise ConfigError(
            f"scene object = {scene.object.name!r} but the sequence's object is "
            f"{ground_truth.object!r}. Fix: pass build_scene({ground_truth.object!r}, ...) "
            "or scene=None."
        )
    if abs(scene.config.hand.scale - scale) > 1e-9:
        raise ConfigError(
            f"scene hand scale = {scene.config.hand.scale:g} but the ground truth's "
            f"meta[{HAND_SCALE_KEY!r}] = {scale:g}. Fix: build the scene with "
            f"HandConfig(scale={scale:g}), or pass scene=None."
        )
    return scene


def _forward_kinematics(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Positions and the quantities `mj_jac` needs (`cdof`, `subtree_com`)."""
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)


def frame_qpos(scene: Scene, gt: dict[str, FloatArray]) -> FloatArray:
    """The scene's full ``qpos`` in every ground-truth frame (T, nq), as `set_state` sets it."""
    from hoic.assets.hand import root_hinge_angles

    index = scene.index
    qpos = np.tile(scene.data.qpos, (gt["hand_root_pos"].shape[0], 1))
    hinges = root_hinge_angles(gt["hand_root_quat"])
    qpos[:, index.hand_qpos] = np.concatenate(
        [gt["hand_root_pos"], hinges, gt["hand_joints"]], axis=1
    )
    qpos[:, index.object_qpos[:3]] = gt["obj_pos"]
    quats = gt["obj_quat"]
    qpos[:, index.object_qpos[3:]] = quats / np.linalg.norm(quats, axis=1, keepdims=True)
    return qpos


def _pose_frame(scene: Scene, qpos: FloatArray) -> None:
    """Puts the scene in one frame's pose and runs its kinematics (what `set_state`'s
    `mj_forward` computes for positions, without the dynamics)."""
    scene.data.qpos[:] = qpos
    _forward_kinematics(scene.model, scene.data)


def ground_truth_contacts(scene: Scene, qpos: FloatArray) -> list[Contacts]:
    """The hand–object contacts of every ground-truth frame (one collision pass per frame)."""
    from hoic.physics.contacts import geom_roles, hand_object_contacts

    roles = geom_roles(scene)
    contacts = []
    for row in qpos:
        _pose_frame(scene, row)
        mujoco.mj_collision(scene.model, scene.data)
        contacts.append(hand_object_contacts(scene, velocity=False, roles=roles))
    return contacts


def _geom_segments(scene: Scene) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Per geom of the model: finger index and segment index of hand phalanges, else −1."""
    finger = np.full(scene.model.ngeom, -1, dtype=np.int64)
    segment = np.full(scene.model.ngeom, -1, dtype=np.int64)
    phalanges = scene.index.hand_geoms[len(C.PALM_GEOMS) :]
    k = np.arange(len(phalanges))
    finger[phalanges] = k // len(C.SEGMENTS)
    segment[phalanges] = k % len(C.SEGMENTS)
    return finger, segment


def finger_contact(contacts: list[Contacts], scene: Scene, phalanges: tuple[str, ...]) -> BoolArray:
    """Whether each finger touches the object with one of `phalanges`, (T, 5)."""
    finger, segment = _geom_segments(scene)
    wanted = np.array([s in phalanges for s in C.SEGMENTS])
    out = np.zeros((len(contacts), len(C.FINGERS)), dtype=bool)
    counts = [c.count for c in contacts]
    if sum(counts):
        frames = np.repeat(np.arange(len(contacts)), counts)
        geoms = np.concatenate([c.hand_geom for c in contacts])
        f, s = finger[geoms], segment[geoms]
        keep = (f >= 0) & wanted[np.maximum(s, 0)]
        out[frames[keep], f[keep]] = True
    return out


# ----------------------------------------------------------------------------------------------
# Push-in and lift schedules


def push_schedule(rng: np.random.Generator, cfg: PushInConfig, contact: BoolArray) -> FloatArray:
    """Push-in depth (m, 0 = none) per frame and finger (T, 5) from the contact mask (T, 5)."""
    depth = np.zeros(contact.shape)
    for f in range(contact.shape[1]):
        for start, stop in runs(contact[:, f]):
            value, pushed = rng.uniform(*cfg.depth), rng.random() < cfg.probability
            if pushed:
                depth[start:stop, f] = value * ramp_weights(stop - start, cfg.ramp_frames)
    return depth


def lift_schedule(
    rng: np.random.Generator, cfg: LiftConfig, contact: BoolArray, fps: float
) -> FloatArray:
    """Lift height (m, 0 = none) per frame and finger (T, 5) from the contact mask (T, 5)."""
    height = np.zeros(contact.shape)
    for f in range(contact.shape[1]):
        for start, stop in runs(contact[:, f]):
            for a, b in renewal(rng, start, stop, cfg.rate / fps, cfg.duration):
                height[a:b, f] = rng.uniform(*cfg.height) * ramp_weights(b - a, cfg.ramp_frames)
    return height


# ----------------------------------------------------------------------------------------------
# Moving the fingers


def move_contact_points(
    scene: Scene,
    finger: str,
    bodies: ArrayLike,
    points_w: ArrayLike,
    displacements_w: ArrayLike,
    *,
    normal_only: bool = True,
    iterations: int = 1,
) -> FloatArray:
    """Returns the finger-angle change that moves points of a finger by given displacements.

    Damped Gauss–Newton on the translational Jacobians (`mujoco.mj_jac`) of the body-fixed
    points with respect to the finger's flexion hinges (all its hinges but the first, the
    abduction), with the angles kept inside their ranges. With `normal_only`, only the component
    of each point's motion along its displacement is matched (one row per point), so that the
    point may slide sideways: that is what sets a contact's depth, and a finger with several
    contacts can then meet all of them. The scene's kinematics must be current (after
    `mj_forward`, or `mj_kinematics` and `mj_comPos`); its ``qpos`` and kinematics are the same on
    return.

    Args:
        scene: The scene, posed.
        finger: A name from `constants.FINGERS`.
        bodies: Body id of each point's phalanx (K,).
        points_w: Points on those bodies (K, 3), world frame, m.
        displacements_w: Wanted displacement of each point (K, 3), world frame, m; e.g. a depth
            times the contact normal.
        normal_only: Match only the displacements' own directions (else all 3 components).
        iterations: Gauss–Newton steps. One step misses the wanted normal displacement by 5 %
            (median; mean 10 %) for 4–8 mm on a held banana, two by 3 % (mean 4 %); each
            further step re-evaluates the kinematics.

    Returns:
        Changes of the 20 finger angles (20,), rad, `constants.HAND_JOINTS` order; zero outside
        `finger`'s flexion hinges.

    Raises:
        ConfigError: The finger name is unknown.
    """
    if finger not in C.FINGERS:
        raise ConfigError(f"finger = {finger!r} is unknown. Fix: use one of {C.FINGERS}.")
    model, data, index = scene.model, scene.data, scene.index
    bodies = np.asarray(bodies, dtype=np.int64).reshape(-1)
    points_w = np.asarray(points_w, dtype=np.float64).reshape(-1, 3)
    wanted = np.asarray(displacements_w, dtype=np.float64).reshape(-1, 3)
    length = np.linalg.norm(wanted, axis=1)
    directions = wanted / np.maximum(length, 1e-300)[:, None]
    first = C.FINGERS.index(finger) * _JOINTS_PER_FINGER
    joints = np.arange(first + 1, first + _JOINTS_PER_FINGER)
    qpos_adr = index.finger_qpos[joints]
    dof_adr = index.hand_dofs[len(C.ROOT_JOINTS) + joints]
    start = data.qpos[qpos_adr].copy()
    if iterations > 1:
        rot = data.xmat[bodies].reshape(-1, 3, 3)
        local = np.einsum("kji,kj->ki", rot, points_w - data.xpos[bodies])
    jacp = np.zeros((3, model.nv))
    jac = np.zeros((len(bodies), 3, len(joints)))
    low, high = JOINT_LOWER[joints], JOINT_UPPER[joints]
    angles, current = start.copy(), points_w
    for iteration in range(iterations):
        for k, (body, point) in enumerate(zip(bodies, current, strict=True)):
            mujoco.mj_jac(model, data, jacp, None, point, int(body))
            jac[k] = jacp[:, dof_adr]
        moved = current - points_w
        if normal_only:
            rows = np.einsum("ki,kij->kj", directions, jac)
            residual = length - np.einsum("ki,ki->k", directions, moved)
        else:
            rows = jac.reshape(-1, len(joints))
            residual = (wanted - moved).reshape(-1)
        normal = rows.T @ rows + _DAMPING**2 * np.eye(len(joints))
        angles = np.clip(angles + np.linalg.solve(normal, rows.T @ residual), low, high)
        if iteration + 1 < iterations:
            data.qpos[qpos_adr] = angles
            _forward_kinematics(model, data)
            rot = data.xmat[bodies].reshape(-1, 3, 3)
            current = data.xpos[bodies] + np.einsum("kij,kj->ki", rot, local)
    if iterations > 1:
        data.qpos[qpos_adr] = start
        _forward_kinematics(model, data)
    delta = np.zeros(C.NUM_FINGER_JOINTS)
    delta[joints] = angles - start
    return delta


def move_fingers(
    scene: Scene,
    hand_joints: FloatArray,
    qpos: FloatArray,
    contacts: list[Contacts],
    events: TrackerEvents,
    phalanges: tuple[str, ...],
) -> FloatArray:
    """`hand_joints` (T, 20) with push-ins and lifts applied (a lift replaces a push in its
    frames); the displacements are computed on the ground truth's hand, posed by `qpos`."""
    finger_of, segment_of = _geom_segments(scene)
    wanted = np.array([s in phalanges for s in C.SEGMENTS])
    body_of = scene.model.geom_bodyid
    joints = hand_joints.copy()
    lifted = events.lift_height > 0.0
    signed = np.where(lifted, -events.lift_height, events.push_depth)
    for t in np.flatnonzero(np.any(signed != 0.0, axis=1)):
        _pose_frame(scene, qpos[t])
        c = contacts[t]
        for f in np.flatnonzero(signed[t] != 0.0):
            on_finger = finger_of[c.hand_geom] == f
            if not lifted[t, f]:
                on_finger &= wanted[np.maximum(segment_of[c.hand_geom], 0)]
            if not on_finger.any():
                continue
            joints[t] += move_contact_points(
                scene,
                C.FINGERS[f],
                body_of[c.hand_geom[on_finger]],
                c.pos_w[on_finger],
                signed[t, f] * c.normal_w[on_finger],
            )
    return np.clip(joints, JOINT_LOWER, JOINT_UPPER)


# ----------------------------------------------------------------------------------------------
# Sliding


def _smoothstep(x: FloatArray) -> FloatArray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _unit(rng: np.random.Generator) -> FloatArray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def slide_schedule(
    rng: np.random.Generator,
    cfg: SlidingConfig,
    contacts: list[Contacts],
    root_quat: FloatArray,
    fps: float,
) -> tuple[FloatArray, FloatArray]:
    """Object offset (T, 3), m, and rotation vector (T, 3), rad, in the hand-root frame.

    `root_quat` holds the ground-truth root rotations (T, 4); slides start only at frames with
    ground-truth contact.
    """
    num_frames = len(contacts)
    offset, rotation = np.zeros((num_frames, 3)), np.zeros((num_frames, 3))
    held = np.array([c.count > 0 for c in contacts])
    position = 0.0
    rate_per_frame = cfg.rate / fps
    while rate_per_frame > 0.0:
        position += rng.exponential(1.0 / rate_per_frame)
        start = int(np.ceil(position))
        ramp, hold, back = (
            int(rng.integers(r[0], r[1] + 1))
            for r in (cfg.ramp_frames, cfg.hold_frames, cfg.return_frames)
        )
        distance, angle = rng.uniform(*cfg.distance), rng.uniform(*cfg.angle)
        direction, axis = _unit(rng), _unit(rng)
        if start >= num_frames:
            break
        position = start + ramp + hold + back + 1.0
        if not held[start]:
            continue
        # Tangential: perpendicular to the dominant axis of the contact normals (hand frame).
        normals_h = contacts[start].normal_w @ quat_to_matrix(root_quat[start])
        _, vectors = np.linalg.eigh(normals_h.T @ normals_h)
        principal = vectors[:, -1]
        direction = direction - (direction @ principal) * principal
        direction /= max(np.linalg.norm(direction), 1e-12)
        t = np.arange(num_frames) - start
        profile = _smoothstep((t + 1) / ramp) * (1.0 - _smoothstep((t - ramp - hold) / back))
        offset += profile[:, None] * distance * direction
        rotation += profile[:, None] * angle * axis
    return offset, rotation


def apply_slides(pose: dict[str, FloatArray], offset_h: FloatArray, rotation_h: FloatArray) -> None:
    """Moves the object in `pose` by offsets (T, 3), m, and rotation vectors (T, 3), rad, given
    in the frame of the pose's hand root."""
    rot = quat_to_matrix(pose["hand_root_quat"])
    pose["obj_pos"] = pose["obj_pos"] + np.einsum("tij,tj->ti", rot, offset_h)
    rotation_w = np.einsum("tij,tj->ti", rot, rotation_h)
    pose["obj_quat"] = quat_multiply(quat_from_rotvec(rotation_w), pose["obj_quat"])
