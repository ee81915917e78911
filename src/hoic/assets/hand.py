"""The 26-DoF capsule hand, built in code with MuJoCo's model-editing API (mjSpec).

Kinematics: a `palm` body carries the 6 root joints at its origin — slides along world x, y, z,
then hinges about world z (yaw), the palm's x (pitch) and the palm's y, the finger axis (roll) —
and five 3-segment fingers with one abduction and three flexion hinges each
(`hoic.constants.HAND_DOFS`). Collision: 4 palm boxes and 15 capsules. Position actuators, one per
joint in `HAND_DOFS` order, implement the PD law inside MuJoCo (implicit in the damping term).

Root rotation: R = Rz(yaw) · Rx(pitch) · Ry(roll). A three-hinge chain is singular where its first
and last axes align; this chain puts that singularity where the finger axis is vertical
(pitch = ±π/2). Hand–object manipulation keeps the finger axis away from vertical most of the time;
`root_conditioning` measures how close a pose comes. The authors' X-Y-Z chain is singular where the
palm's z axis lies along world x, a pose a hand holding an object reaches easily (palm facing
sideways).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hoic import constants as C
from hoic.assets.hand_geometry import (
    FINGER_GEOMETRY,
    PALM_BOX_CENTRES,
    PALM_BOX_HALF_SIZE,
    PALM_POINTS_MM,
)
from hoic.config import ContactConfig, HandConfig, PDGains
from hoic.errors import ConfigError
from hoic.rotations import quat_to_matrix, zxy_angles_from_quat

MM = 1e-3
"""Metres per millimetre: the geometry tables are in mm."""

POINT_GROUP = 4
"""The site group of the hand points (hidden in renders, whose default shows groups 0–2)."""

HAND_COLLISION_BIT = 1
OBJECT_COLLISION_BIT = 2
STATIC_COLLISION_BIT = 4
"""contype/conaffinity bits: the hand touches objects and static geometry, never itself (except
through the explicit self-collision pairs)."""

HAND_MATERIAL = "hand"
HAND_RGBA = (0.87, 0.72, 0.62, 1.0)

WELL_CONDITIONED_ELEVATION = math.radians(60.0)
"""Largest finger-axis elevation (rad) of hoic's operating envelope. Within it,
`root_conditioning` ≥ sqrt(1 − sin 60°) ≈ 0.37 (condition number ≤ 3.7); the synthetic benchmark
keeps hand orientations inside it."""

_ROOT_AXES = ((1, 0, 0), (0, 1, 0), (0, 0, 1), (0, 0, 1), (1, 0, 0), (0, 1, 0))


def _capsule_volume(radius: float, length: float) -> float:
    return math.pi * radius**2 * length + 4.0 / 3.0 * math.pi * radius**3


def _segment_masses(finger_mass: float) -> dict[str, float]:
    """Spreads the fingers' total mass over the 15 phalanges by capsule volume (kg)."""
    volumes = {
        f"{finger}_{segment}": _capsule_volume(geom.radii[i], geom.lengths[i])
        for finger, geom in FINGER_GEOMETRY.items()
        for i, segment in enumerate(C.SEGMENTS)
    }
    total = sum(volumes.values())
    return {name: finger_mass * v / total for name, v in volumes.items()}


def set_contact_parameters(geom: mujoco.MjsGeom, contact: ContactConfig) -> None:
    """Applies friction, condim, solref, solimp and margin of `contact` to a geom."""
    geom.friction = contact.friction
    geom.condim = contact.condim
    geom.solref = contact.solref
    geom.solimp = contact.solimp
    geom.margin = contact.margin


def _add_actuator(spec: mujoco.MjSpec, joint: str, gains: PDGains) -> None:
    act = spec.add_actuator(name=joint, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    act.set_to_position(kp=gains.kp, kv=gains.kd)
    act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    act.forcerange = (-gains.force_limit, gains.force_limit)


def _set_options(spec: mujoco.MjSpec, timestep: float, solver_iterations: int) -> None:
    spec.option.timestep = timestep
    # implicitfast integrates the actuators' damping implicitly: stable with light fingers.
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.solver = mujoco.mjtSolver.mjSOL_NEWTON
    spec.option.iterations = solver_iterations
    spec.compiler.degree = False


def _add_palm(spec: mujoco.MjSpec, config: HandConfig) -> mujoco.MjsBody:
    unit = MM * config.scale
    palm = spec.worldbody.add_body(name=C.PALM_BODY)
    palm.gravcomp = 1.0 if config.gravity_compensation else 0.0
    for name, axis in zip(C.ROOT_JOINTS, _ROOT_AXES, strict=True):
        is_slide = name in C.ROOT_SLIDES
        joint = palm.add_joint(
            name=name,
            type=mujoco.mjtJoint.mjJNT_SLIDE if is_slide else mujoco.mjtJoint.mjJNT_HINGE,
            axis=axis,
            damping=config.joint_damping,
        )
        if is_slide:
            joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
            joint.range = C.ROOT_SLIDE_RANGES[name]
        elif name == "root_pitch":
            joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
            joint.range = C.ROOT_PITCH_RANGE
            joint.armature = config.armature
        else:
            joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
            joint.armature = config.armature
    for name, centre in zip(C.PALM_GEOMS, PALM_BOX_CENTRES, strict=True):
        geom = palm.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[h * unit for h in PALM_BOX_HALF_SIZE],
            pos=[c * unit for c in centre],
            mass=config.palm_mass * config.scale**3 / len(C.PALM_GEOMS),
            material=HAND_MATERIAL,
        )
        _set_hand_collision(geom, config.contact)
    return palm


def _set_hand_collision(geom: mujoco.MjsGeom, contact: ContactConfig) -> None:
    geom.contype = HAND_COLLISION_BIT
    geom.conaffinity = OBJECT_COLLISION_BIT | STATIC_COLLISION_BIT
    set_contact_parameters(geom, contact)


def _add_finger(
    palm: mujoco.MjsBody, finger: str, config: HandConfig, masses: dict[str, float]
) -> None:
    geom_data = FINGER_GEOMETRY[finger]
    joints = [j for j in C.HAND_JOINTS if j.startswith(f"{finger}_")]
    unit = MM * config.scale
    parent = palm
    for i, segment in enumerate(C.SEGMENTS):
        name = f"{finger}_{segment}"
        if i == 0:
            pos, quat = [p * unit for p in geom_data.base_pos], geom_data.base_quat
        else:
            pos, quat = [0.0, geom_data.lengths[i - 1] * unit, 0.0], geom_data.twists[i - 1]
        body = parent.add_body(name=name, pos=pos, quat=quat)
        body.gravcomp = 1.0 if config.gravity_compensation else 0.0
        # The proximal segment carries abduction (local z) then flexion (local x).
        segment_joints = joints[:2] if i == 0 else [joints[i + 1]]
        for joint_name in segment_joints:
            body.add_joint(
                name=joint_name,
                type=mujoco.mjtJoint.mjJNT_HINGE,
                axis=(0, 0, 1) if joint_name.endswith("abd") else (1, 0, 0),
                range=C.HAND_JOINT_RANGES[joint_name],
                limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                armature=config.armature,
                damping=config.joint_damping,
                frictionloss=config.frictionloss,
            )
        length = geom_data.lengths[i] * unit
        geom = body.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=[0.0, 0.0, 0.0, 0.0, length, 0.0],
            size=[geom_data.radii[i] * unit, 0.0, 0.0],
            mass=masses[name],
            material=HAND_MATERIAL,
        )
        _set_hand_collision(geom, config.contact)
        parent = body
    tip = [t * unit for t in geom_data.tip]
    parent.add_site(name=f"{finger}_tip", pos=tip, size=[0.003, 0.0, 0.0])


def _add_point_sites(spec: mujoco.MjSpec, config: HandConfig) -> None:
    """Adds the hand points' sites (`constants.HAND_POINT_SITES`, the tips excepted): on the
    palm at `PALM_POINTS_MM`, at the phalanx origins for the joint centres. Group 4, which
    renders do not show."""
    unit = MM * config.scale
    for point, site in C.HAND_POINT_SITES.items():
        if point.endswith("_tip"):
            continue
        if point in PALM_POINTS_MM:
            body, pos = C.PALM_BODY, [p * unit for p in PALM_POINTS_MM[point]]
        else:
            body, pos = C.POINT_BODIES[point], [0.0, 0.0, 0.0]
        spec.body(body).add_site(name=site, pos=pos, size=[0.002, 0.0, 0.0], group=POINT_GROUP)


def self_collision_pairs() -> list[tuple[str, str]]:
    """Returns the hand geom pairs that collide with each other (frictionless).

    Neighbouring fingers collide segment by segment beyond their proximal phalanges (whose bases
    are fixed side by side and already overlap in the authors' geometry); the thumb's middle and
    distal phalanges collide with index, middle and the palm.
    """
    pairs: list[tuple[str, str]] = []
    outer = C.SEGMENTS[1:]
    for left, right in zip(C.FINGERS[:3], C.FINGERS[1:4], strict=True):
        pairs += [(f"{left}_{a}", f"{right}_{b}") for a in outer for b in outer]
    for finger in ("index", "middle"):
        pairs += [(f"thumb_{a}", f"{finger}_{b}") for a in outer for b in C.SEGMENTS]
    pairs += [("thumb_distal", palm) for palm in C.PALM_GEOMS]
    return pairs


def add_hand(spec: mujoco.MjSpec, config: HandConfig) -> None:
    """Adds the hand (bodies, joints, geoms, tip sites, actuators, self-collision) to `spec`."""
    spec.add_material(name=HAND_MATERIAL, rgba=HAND_RGBA, specular=0.1, shininess=0.2)
    palm = _add_palm(spec, config)
    masses = _segment_masses(config.finger_mass * config.scale**3)
    for finger in C.FINGERS:
        _add_finger(palm, finger, config, masses)
    _add_point_sites(spec, config)
    for joint in C.HAND_DOFS:
        if joint in C.ROOT_SLIDES:
            gains = config.slide_gains
        elif joint in C.ROOT_HINGES:
            gains = config.wrist_gains
        else:
            gains = config.finger_gains
        _add_actuator(spec, joint, gains)
    if config.self_collision:
        for geom1, geom2 in self_collision_pairs():
            spec.add_pair(geomname1=geom1, geomname2=geom2, condim=1)


def build_hand_spec(
    config: HandConfig | None = None,
    timestep: float = 1.0 / 450.0,
    solver_iterations: int = 50,
) -> mujoco.MjSpec:
    """Builds a model of the hand alone.

    Args:
        config: Hand configuration; defaults to `HandConfig()`.
        timestep: Simulation step (s).
        solver_iterations: Maximum constraint-solver iterations.

    Returns:
        An uncompiled spec; `spec.compile()` gives a model with nq = nv = nu = 26.
    """
    config = config or HandConfig()
    if not (math.isfinite(config.scale) and 0.5 <= config.scale <= 2.0):
        raise ConfigError(
            f"hand.scale: {config.scale} is outside [0.5, 2]; fix: give the hand's size relative "
            "to the default hand (1.0 = 177 mm from palm to middle fingertip)"
        )
    spec = mujoco.MjSpec()
    spec.modelname = "hoic_hand"
    _set_options(spec, timestep, solver_iterations)
    add_hand(spec, config)
    return spec


def root_jacobian(angles: ArrayLike) -> NDArray[np.float64]:
    """Returns the world angular velocity per root-hinge rate, shape (..., 3, 3).

    Column k is the world axis of hinge k (yaw, pitch, roll) at the given angles (rad, (..., 3)).
    """
    angles = np.asarray(angles, dtype=np.float64)
    yaw, pitch = angles[..., 0], angles[..., 1]
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    zero, one = np.zeros_like(yaw), np.ones_like(yaw)
    z_axis = np.stack([zero, zero, one], -1)
    x_axis = np.stack([cy, sy, zero], -1)
    y_axis = np.stack([-sy * cp, cy * cp, sp], -1)
    return np.stack([z_axis, x_axis, y_axis], axis=-1)


def root_conditioning(quat: ArrayLike) -> NDArray[np.float64]:
    """Returns the smallest singular value of `root_jacobian` at the given root orientations.

    1 means every rotation direction is reachable at unit hinge rate; 0 is gimbal lock. The value
    depends only on the pitch, i.e. on how far the finger axis (palm +y) is from vertical:
    σ_min = sqrt(1 − |sin pitch|).

    Args:
        quat: Root orientations, shape (..., 4), wxyz.

    Returns:
        Shape (...).
    """
    angles = zxy_angles_from_quat(quat)
    return np.linalg.svd(root_jacobian(angles), compute_uv=False)[..., -1]


def finger_axis_elevation(quat: ArrayLike) -> NDArray[np.float64]:
    """Returns the angle (rad) between the finger axis (palm +y) and the horizontal plane."""
    return np.arcsin(np.clip(quat_to_matrix(quat)[..., 2, 1], -1.0, 1.0))


def root_hinge_angles(quats: ArrayLike, reference: ArrayLike | None = None) -> NDArray[np.float64]:
    """Converts a time series of root orientations to continuous hinge angles.

    Yaw and roll are unwrapped over time, so a hand that turns past ±π keeps turning instead of
    jumping by 2π. With `reference`, the whole series is shifted by multiples of 2π so that its
    first frame lies nearest to `reference` (e.g. the simulator's current angles).

    Args:
        quats: Orientations, shape (T, 4), wxyz.
        reference: Angles (3,) in rad, or None.

    Returns:
        Angles (yaw, pitch, roll), shape (T, 3), rad.
    """
    angles = zxy_angles_from_quat(np.atleast_2d(quats))
    for k in (0, 2):
        if angles.shape[0] > 1:
            angles[:, k] = np.unwrap(angles[:, k])
        if reference is not None:
            turns = np.round((np.asarray(reference)[k] - angles[0, k]) / (2 * np.pi))
            angles[:, k] += 2 * np.pi * turns
    return angles
