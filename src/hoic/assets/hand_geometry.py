"""Geometry of the capsule hand, as numbers (mm and unit quaternions, palm frame).

The bone lengths, radii, finger bases and segment twists are the authors' sphere-mesh hand
(reference §1.4). Palm frame: fingers point along +y, the palm's grasping side faces −z (the
thumb points towards −z), x runs from the index side (−x) to the little finger (+x).

Deliberate difference: the authors' thumb tip marker sits inside the distal capsule (y = 16.0 of
24.8 mm). hoic puts the thumb tip at the end of the capsule axis, where the other fingertips are,
so that fingertip positions mean the same thing for every finger.
"""

from __future__ import annotations

from dataclasses import dataclass

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


@dataclass(frozen=True)
class FingerGeometry:
    """One finger's kinematic chain.

    Attributes:
        base_pos: Proximal joint centre in the palm frame (mm).
        base_quat: Orientation of the proximal segment in the palm frame (wxyz).
        lengths: Proximal, middle, distal segment lengths along local +y (mm).
        radii: Capsule radii of the three segments (mm).
        twists: Orientation of the middle and distal segment in their parent's frame (wxyz).
        tip: Fingertip site in the distal segment's frame (mm).
    """

    base_pos: Vec3
    base_quat: Quat
    lengths: Vec3
    radii: Vec3
    twists: tuple[Quat, Quat]
    tip: Vec3


FINGER_GEOMETRY: dict[str, FingerGeometry] = {
    "index": FingerGeometry(
        base_pos=(-39.49, 67.38, 1.12),
        base_quat=(0.1241, -0.0724, 0.9891, 0.0321),
        lengths=(45.66, 27.27, 18.64),
        radii=(10.0, 9.0, 8.5),
        twists=((-0.999945, 0.0, 0.0, -0.010486), (-0.9992, 0.0, 0.0, -0.039989)),
        tip=(1.20, 18.60, 0.19),
    ),
    "middle": FingerGeometry(
        base_pos=(-17.02, 70.37, 6.36),
        base_quat=(0.0601, 0.0090, 0.9980, 0.0168),
        lengths=(56.20, 32.11, 18.35),
        radii=(10.0, 9.0, 8.5),
        twists=((-0.999229, 0.0, 0.0, -0.039260), (-0.999973, 0.0, 0.0, 0.007384)),
        tip=(-0.54, 18.30, 1.21),
    ),
    "ring": FingerGeometry(
        base_pos=(0.35, 69.38, 6.01),
        base_quat=(-0.0035, 0.0795, 0.9959, -0.0436),
        lengths=(51.78, 29.59, 16.91),
        radii=(10.0, 9.0, 8.5),
        twists=((-0.999981, 0.0, 0.0, 0.006246), (-0.999229, 0.0, 0.0, 0.039260)),
        tip=(0.59, 16.78, 1.93),
    ),
    "little": FingerGeometry(
        base_pos=(21.33, 66.52, 0.94),
        base_quat=(-0.1029, 0.1982, 0.9737, -0.0448),
        lengths=(37.86, 22.35, 15.41),
        radii=(8.0, 7.0, 6.0),
        twists=((-0.99963, 0.0, 0.0, 0.027192), (-0.999229, 0.0, 0.0, 0.039260)),
        tip=(0.23, 15.31, 1.61),
    ),
    "thumb": FingerGeometry(
        base_pos=(-19.45, 3.53, -7.76),
        base_quat=(-0.5635, 0.1724, 0.6485, -0.4819),
        lengths=(48.83, 34.98, 24.83),
        radii=(13.0, 11.0, 9.0),
        twists=(
            (-0.994276, 0.099760, -0.003818, 0.038056),
            (-0.994683, 0.099801, 0.002536, -0.025277),
        ),
        tip=(0.0, 24.83, 1.39),
    ),
}

PALM_BOX_HALF_SIZE: Vec3 = (20.0, 20.0, 13.5)
"""Half-size of each of the 4 palm boxes (mm)."""

PALM_BOX_CENTRES: tuple[Vec3, ...] = (
    (-30.0, 10.0, 5.0),
    (-30.0, 50.0, 5.0),
    (10.0, 10.0, 5.0),
    (10.0, 50.0, 5.0),
)
"""Centres of the palm boxes (mm). Four boxes instead of one, so that a flat object touching the
palm registers several contacts, not one."""

WRIST_MM: Vec3 = (-10.0, -15.0, 5.0)
"""The wrist (the radiocarpal joint's centre), palm frame (mm): midway across the finger bases
(x), about 85 mm proximal of the middle finger's MCP, a typical adult wrist-to-knuckle
length for this hand's 107 mm middle finger (y), mid-thickness of the palm (z)."""

METACARPAL_FRACTION = 0.25
"""Where a finger's metacarpal base (its carpometacarpal joint) sits on the line from the
wrist to its MCP joint."""


def _lerp(a: Vec3, b: Vec3, t: float) -> Vec3:
    return (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), a[2] + t * (b[2] - a[2]))


PALM_POINTS_MM: dict[str, Vec3] = {
    "wrist": WRIST_MM,
    "palm_centre": _lerp(WRIST_MM, FINGER_GEOMETRY["middle"].base_pos, 0.5),
    **{
        f"{finger}_metacarpal": _lerp(
            WRIST_MM, FINGER_GEOMETRY[finger].base_pos, METACARPAL_FRACTION
        )
        for finger in ("index", "middle", "ring", "little")
    },
}
"""The hand points on the palm (`hoic.constants.HAND_POINTS`), palm frame (mm). Keypoint
layouts name them: MediaPipe's and OpenPose's wrist, OpenXR's palm and metacarpal joints. The
palm centre is midway from the wrist to the middle finger's MCP, as OpenXR defines its palm
joint."""

AUTHORS_ZERO_POSE_TIPS_MM: dict[str, Vec3] = {
    "index": (-52.1, 158.0, 5.4),
    "middle": (-11.0, 176.7, 9.3),
    "ring": (13.4, 166.0, -4.5),
    "little": (46.2, 136.9, -9.6),
    "thumb": (-41.1, 57.7, -87.8),
}
"""Fingertips of the authors' hand at the zero pose, palm frame (mm), for validation."""
