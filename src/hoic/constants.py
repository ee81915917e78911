"""Names and order of the hand's joints, bodies, geoms and sites, in one place.

The hand has 26 degrees of freedom: 6 for the root (3 slides along the world axes, then 3 hinges)
and 4 per finger (abduction, then three flexion hinges). Sequence files store the 20 finger angles
in `HAND_JOINTS` order; the root is stored as a position and a quaternion.
"""

from __future__ import annotations

import math

import numpy as np

FORMAT = "hoic.sequence/1"

FINGERS: tuple[str, ...] = ("index", "middle", "ring", "little", "thumb")
"""Finger order used everywhere (joints, bodies, tips)."""

SEGMENTS: tuple[str, ...] = ("proximal", "middle", "distal")
"""Phalanx order along a finger, from the palm outwards."""

_FINGER_JOINT_SUFFIXES: dict[str, tuple[str, ...]] = {
    "index": ("abd", "mcp", "pip", "dip"),
    "middle": ("abd", "mcp", "pip", "dip"),
    "ring": ("abd", "mcp", "pip", "dip"),
    "little": ("abd", "mcp", "pip", "dip"),
    # The thumb's first two hinges sit at the carpometacarpal joint; then MCP and IP.
    "thumb": ("cmc_abd", "cmc", "mcp", "ip"),
}

HAND_JOINTS: tuple[str, ...] = tuple(
    f"{finger}_{suffix}" for finger in FINGERS for suffix in _FINGER_JOINT_SUFFIXES[finger]
)
"""The 20 finger hinges, in file and `qpos` order (after the 6 root joints)."""

ROOT_SLIDES: tuple[str, ...] = ("root_x", "root_y", "root_z")
"""Root translation: slides along world x, y, z (m)."""

ROOT_HINGES: tuple[str, ...] = ("root_yaw", "root_pitch", "root_roll")
"""Root rotation R = Rz(yaw) · Rx(pitch) · Ry(roll): world z, then palm x, then palm y (fingers).

The chain is singular only where the finger axis (palm +y) is vertical (pitch = ±π/2); see
`hoic.assets.hand.root_conditioning`.
"""

ROOT_JOINTS: tuple[str, ...] = ROOT_SLIDES + ROOT_HINGES
HAND_DOFS: tuple[str, ...] = ROOT_JOINTS + HAND_JOINTS
"""All 26 hand degrees of freedom in `qpos` order; the actuators follow the same order."""

NUM_HAND_DOFS = len(HAND_DOFS)
NUM_FINGER_JOINTS = len(HAND_JOINTS)

# Finger joint ranges (rad) from the authors' hand (reference §1.3), keyed by hoic's names.
# Abduction is the hinge about the finger base's local z, flexion about its local x.
_FLEX_PROXIMAL = (-1.3, 1.6)
_FLEX_DISTAL = (-0.1, 2.0)
HAND_JOINT_RANGES: dict[str, tuple[float, float]] = {
    "index_abd": (-0.35, 0.3),
    "index_mcp": _FLEX_PROXIMAL,
    "index_pip": _FLEX_DISTAL,
    "index_dip": _FLEX_DISTAL,
    "middle_abd": (-0.4, 0.3),
    "middle_mcp": _FLEX_PROXIMAL,
    "middle_pip": _FLEX_DISTAL,
    "middle_dip": _FLEX_DISTAL,
    "ring_abd": (-0.3, 0.1),
    "ring_mcp": _FLEX_PROXIMAL,
    "ring_pip": _FLEX_DISTAL,
    "ring_dip": _FLEX_DISTAL,
    "little_abd": (-0.65, 0.2),
    "little_mcp": _FLEX_PROXIMAL,
    "little_pip": _FLEX_DISTAL,
    "little_dip": _FLEX_DISTAL,
    "thumb_cmc_abd": (-1.0, 0.1),
    "thumb_cmc": (-0.5, 1.0),
    "thumb_mcp": (-0.9, 0.2),
    "thumb_ip": (-0.9, 0.1),
}


def _limits(side: int) -> np.ndarray:
    limits = np.array([HAND_JOINT_RANGES[name][side] for name in HAND_JOINTS])
    limits.setflags(write=False)
    return limits


JOINT_LOWER = _limits(0)
"""Lower limits of the 20 finger angles (20,), rad, `HAND_JOINTS` order (read-only)."""
JOINT_UPPER = _limits(1)
"""Upper limits of the 20 finger angles (20,), rad, `HAND_JOINTS` order (read-only)."""

ROOT_SLIDE_RANGES: dict[str, tuple[float, float]] = {
    "root_x": (-2.0, 2.0),
    "root_y": (-2.0, 2.0),
    "root_z": (0.0, 2.0),
}
ROOT_PITCH_RANGE: tuple[float, float] = (-math.pi / 2, math.pi / 2)
"""Only the middle root hinge is limited; yaw and roll turn freely (no wrap-around limit)."""

PALM_BODY = "palm"
PALM_GEOMS: tuple[str, ...] = ("palm_0", "palm_1", "palm_2", "palm_3")
FINGER_BODIES: tuple[str, ...] = tuple(f"{f}_{s}" for f in FINGERS for s in SEGMENTS)
"""The 15 phalanx bodies; each carries one capsule geom of the same name."""

HAND_BODIES: tuple[str, ...] = (PALM_BODY, *FINGER_BODIES)
HAND_GEOMS: tuple[str, ...] = PALM_GEOMS + FINGER_BODIES
FINGERTIP_SITES: tuple[str, ...] = tuple(f"{f}_tip" for f in FINGERS)

_JOINT_POINTS: dict[str, tuple[str, ...]] = {
    **{finger: ("mcp", "pip", "dip") for finger in FINGERS[:4]},
    "thumb": ("cmc", "mcp", "ip"),
}
HAND_POINTS: tuple[str, ...] = (
    "wrist",
    "palm_centre",
    *(f"{finger}_metacarpal" for finger in FINGERS[:4]),
    *(f"{f}_{p}" for f in FINGERS for p in (*_JOINT_POINTS[f], "tip")),
)
"""The 26 named points of the hand that keypoint layouts map onto (`hoic.retarget.layouts`):
the wrist and the palm's centre, the four fingers' metacarpal bases (their carpometacarpal
joints), then per finger its three joint centres (MCP, PIP, DIP; the thumb's CMC, MCP, IP) and
its tip. Each is a site of the hand (`HAND_POINT_SITES`); the joint centres are the origins of
the phalanx bodies, the palm points are placed in `hoic.assets.hand_geometry.PALM_POINTS_MM`."""

HAND_POINT_SITES: dict[str, str] = {
    point: point if point.endswith("_tip") else f"point_{point}" for point in HAND_POINTS
}
"""The site of each hand point: the fingertip sites, ``point_<name>`` for the others."""

POINT_BODIES: dict[str, str] = {
    f"{finger}_{point}": f"{finger}_{segment}"
    for finger in FINGERS
    for point, segment in zip(_JOINT_POINTS[finger], SEGMENTS, strict=True)
}
"""The phalanx body whose origin is each joint-centre point."""

OBJECT_BODY = "object"
OBJECT_JOINT = "object_free"
OBJECT_VISUAL_GEOM = "object_visual"
OBJECT_COLLISION_PREFIX = "object_collision_"
TABLE_GEOM = "table"
CAMERA = "tracker"

BUILTIN_OBJECTS: tuple[str, ...] = ("box", "bottle", "banana")
