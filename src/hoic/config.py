"""Frozen configuration dataclasses. Units are given in each field's docstring."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field


@dataclass(frozen=True)
class PDGains:
    """Gains of one group of position actuators.

    Attributes:
        kp: Stiffness (N/m for slides, N·m/rad for hinges).
        kd: Damping (N·s/m or N·m·s/rad).
        force_limit: Symmetric force or torque limit (N or N·m).
    """

    kp: float
    kd: float
    force_limit: float


@dataclass(frozen=True)
class ContactConfig:
    """Contact parameters of hand and object geoms (identical on both, so MuJoCo's mixing is moot).

    Attributes:
        friction: Sliding, torsional and rolling friction coefficients (-, m, m).
        condim: Contact dimensionality; 3 is a pyramidal friction cone with 4 edges, the same
            model the surface-contact QP uses.
        solref: (time constant s, damping ratio). 10 ms is stiff, yet above the 2·timestep floor.
        solimp: (dmin, dmax, width m, midpoint, power) of the constraint impedance.
        margin: Contact detection margin (m).
    """

    friction: tuple[float, float, float] = (1.0, 0.005, 0.0001)
    condim: int = 3
    solref: tuple[float, float] = (0.01, 1.0)
    solimp: tuple[float, float, float, float, float] = (0.95, 0.99, 0.001, 0.5, 2.0)
    margin: float = 0.0


@dataclass(frozen=True)
class HandConfig:
    """The physical hand: masses, joint properties, actuator gains, contacts.

    Attributes:
        scale: Size of the hand relative to the authors' hand (-); lengths scale with it, masses
            with its cube. 1.0 is 177 mm from the palm origin to the middle fingertip.
        palm_mass: Mass of the palm at scale 1 (kg), spread evenly over its 4 boxes.
        finger_mass: Mass of all 15 phalanges together at scale 1 (kg), spread by capsule volume.
        armature: Rotor inertia added to every hinge (kg·m²); keeps the light fingers stable at
            450 Hz.
        joint_damping: Passive damping of every hand joint (N·m·s/rad).
        frictionloss: Dry friction of every hand joint (N·m).
        slide_gains: Root translation actuators (authors: 50 N/m, 5 N·s/m, 50 N).
        wrist_gains: Root rotation actuators (authors: 5, 0.5, 5).
        finger_gains: Finger actuators (authors: 1, 0.1, 1).
        gravity_compensation: Cancel the hand's weight through MuJoCo's `gravcomp`.
        self_collision: Collide neighbouring fingers and the thumb with index, middle and palm.
        contact: Contact parameters of the hand geoms.
    """

    scale: float = 1.0
    palm_mass: float = 0.38
    finger_mass: float = 0.22
    armature: float = 0.005
    joint_damping: float = 0.01
    frictionloss: float = 0.001
    slide_gains: PDGains = field(default_factory=lambda: PDGains(50.0, 5.0, 50.0))
    wrist_gains: PDGains = field(default_factory=lambda: PDGains(5.0, 0.5, 5.0))
    finger_gains: PDGains = field(default_factory=lambda: PDGains(1.0, 0.1, 1.0))
    gravity_compensation: bool = True
    self_collision: bool = True
    contact: ContactConfig = field(default_factory=ContactConfig)


@dataclass(frozen=True)
class CameraConfig:
    """A pinhole camera in OpenCV convention, placed in the world.

    The defaults are the authors' tracker intrinsics on a 640 × 480 image; the camera looks along
    world +y with image x along world +x and image y along world −z.

    Attributes:
        width: Image width (px).
        height: Image height (px).
        fx: Focal length along x (px).
        fy: Focal length along y (px).
        cx: Principal point x (px).
        cy: Principal point y (px).
        position: Camera centre in the world (m).
    """

    width: int = 640
    height: int = 480
    fx: float = 613.296
    fy: float = 613.296
    cx: float = 314.159
    cy: float = 234.363
    position: tuple[float, float, float] = (0.0, -0.55, 0.72)


class FrictionCone(enum.Enum):
    """MuJoCo's friction cone (`opt.cone`).

    Attributes:
        PYRAMIDAL: Each contact's cone is approximated by 2·(condim − 1) edges (the authors').
        ELLIPTIC: The exact cone; its constraint forces are the contact-frame components, and
            with a high `SceneConfig.impratio` static friction holds without creeping.
    """

    PYRAMIDAL = "pyramidal"
    ELLIPTIC = "elliptic"


@dataclass(frozen=True)
class SceneConfig:
    """A hand, one object, a table and the tracker camera.

    Attributes:
        timestep: Simulation step (s); 1/450 as in the paper.
        hand: The hand's configuration.
        object_contact: Contact parameters of the object's collision geoms.
        table_height: Height of the table top (m), or None for no table.
        workspace: Centre of the workspace, where the object starts (m).
        camera: The tracker camera.
        solver_iterations: Maximum constraint-solver iterations per step.
        cone: MuJoCo's friction cone.
        impratio: MuJoCo's ratio of frictional to normal constraint impedance
            (`opt.impratio`, -); values above 1 make friction stiffer than the normal
            direction, which elliptic cones need to hold static friction.
    """

    timestep: float = 1.0 / 450.0
    hand: HandConfig = field(default_factory=HandConfig)
    object_contact: ContactConfig = field(default_factory=ContactConfig)
    table_height: float | None = 0.5
    workspace: tuple[float, float, float] = (0.0, 0.0, 0.7)
    camera: CameraConfig = field(default_factory=CameraConfig)
    solver_iterations: int = 50
    cone: FrictionCone = FrictionCone.PYRAMIDAL
    impratio: float = 1.0


@dataclass(frozen=True)
class DecompositionConfig:
    """Parameters of the CoACD convex decomposition (part of the cache key).

    Attributes:
        threshold: Concavity threshold (-); smaller gives more, tighter parts.
        max_convex_hull: Upper bound on the number of parts, or -1 for none.
        preprocess_resolution: Voxel resolution of CoACD's manifold pre-processing.
        resolution: Sampling resolution of the concavity metric.
        mcts_iterations: Monte-Carlo tree-search iterations.
        seed: Random seed, so that decompositions are reproducible.
    """

    threshold: float = 0.05
    max_convex_hull: int = 16
    preprocess_resolution: int = 50
    resolution: int = 2000
    mcts_iterations: int = 100
    seed: int = 0
