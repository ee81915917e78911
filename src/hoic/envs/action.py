"""The action: 26 PD targets as residuals around the reference at the current frame (or, with
`ActionConfig.lead_targets`, at the next frame plus the damping lead; with `ActionConfig.grip`,
plus the grip prior's press-in for the fingers the reference puts on the object), and (unless
switched off) a compensation force and torque in the world frame, applied at the object's centre
of mass (MuJoCo's `xfrc_applied`) during every substep.

Layout, each entry in [−1, 1] (clipped):

| entries | meaning | scale |
|---|---|---|
| 0–2 | root position residual | `root_position_scale` m |
| 3–5 | root hinge residual (yaw, pitch, roll) | `root_rotation_scale` rad |
| 6–25 | finger residuals | `finger_range_factor` × half the joint's range (rad) |
| 26–28 | compensation force, world | `force_scale` N |
| 29–31 | compensation torque, world | `torque_scale` N·m |
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from hoic import constants as C
from hoic.config import HandConfig
from hoic.envs.config import ActionConfig

FloatArray = NDArray[np.float64]

NUM_PD = C.NUM_HAND_DOFS
"""PD targets per action (26)."""


def action_size(config: ActionConfig) -> int:
    """Returns 32 with compensation, 26 without."""
    return NUM_PD + (6 if config.compensation else 0)


def pd_scales(config: ActionConfig) -> FloatArray:
    """Returns the residual per action unit of each of the 26 PD targets (m or rad), (26,)."""
    fingers = [
        config.finger_range_factor * (high - low) / 2.0
        for low, high in (C.HAND_JOINT_RANGES[name] for name in C.HAND_JOINTS)
    ]
    return np.array(
        [config.root_position_scale] * 3 + [config.root_rotation_scale] * 3 + fingers,
        dtype=np.float64,
    )


def lead_gains(config: ActionConfig, hand: HandConfig) -> FloatArray:
    """Returns the lead kd/kp (s) of each of the 26 PD targets, (26,); zeros without
    `ActionConfig.lead_targets`. A target q̂ + (kd/kp)·q̇_ref turns the servo law
    kp(q̂' − q) − kd·q̇ into kp(q̂ − q) + kd(q̇_ref − q̇)."""
    if not config.lead_targets:
        return np.zeros(NUM_PD)
    groups = ((hand.slide_gains, 3), (hand.wrist_gains, 3), (hand.finger_gains, NUM_PD - 6))
    return np.concatenate([np.full(n, g.kd / g.kp if g.kp > 0 else 0.0) for g, n in groups])


def wrench_scales(config: ActionConfig, weight: float, length: float) -> FloatArray:
    """Returns the compensation force and torque per action unit (6,), N then N·m.

    Args:
        config: The action settings.
        weight: The object's weight m‖g‖ (N), for `ActionConfig.weight_units`.
        length: Its characteristic length L (m), for `ActionConfig.weight_units`.
    """
    force, torque = config.force_scale, config.torque_scale
    if config.weight_units:
        force, torque = force * weight, torque * weight * length
    return np.array([force] * 3 + [torque] * 3, dtype=np.float64)
