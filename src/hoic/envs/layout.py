"""The named layout of the compiled kernels' tracking-error vector.

The kernels read vectors by slot; every slot is derived here (and in `hoic.envs.reward`,
`hoic.envs.kernels`, `hoic.physics.dual_problem`) from a tuple of names, so that a slot is
written once, by name. Module-level integers are compile-time constants in numba, so naming
costs nothing at run time.
"""

from __future__ import annotations

ERROR_NAMES = (
    "finger_angle",
    "hand_points",
    "palm_position",
    "body_rotation",
    "palm_rotation",
    "hand_velocity",
    "object_position",
    "object_rotation",
    "object_velocity",
    "object_in_hand_position",
    "object_in_hand_rotation",
)
"""The tracking errors. Units: rad (mean abs), m (mean), m, rad (mean), rad, mean abs (m/s,
rad/s), m, rad, mean abs, m, rad. The last two compare the object's pose in the palm frame with
the reference's: how the object sits in the grasp, whatever the palm's own error."""
NUM_ERRORS = len(ERROR_NAMES)

# the slot of each error, by its name
FINGER_ANGLE = ERROR_NAMES.index("finger_angle")
HAND_POINTS = ERROR_NAMES.index("hand_points")
PALM_POSITION = ERROR_NAMES.index("palm_position")
BODY_ROTATION = ERROR_NAMES.index("body_rotation")
PALM_ROTATION = ERROR_NAMES.index("palm_rotation")
HAND_VELOCITY = ERROR_NAMES.index("hand_velocity")
OBJECT_POSITION = ERROR_NAMES.index("object_position")
OBJECT_ROTATION = ERROR_NAMES.index("object_rotation")
OBJECT_VELOCITY = ERROR_NAMES.index("object_velocity")
OBJECT_IN_HAND_POSITION = ERROR_NAMES.index("object_in_hand_position")
OBJECT_IN_HAND_ROTATION = ERROR_NAMES.index("object_in_hand_rotation")
