"""The reward (paper Eq. 4–11 and 16) from the tracking errors and the residual wrench.

Terms, each exp(−k · error) in [0, 1], with the errors of `kernels.ERROR_NAMES` against the
reference frame the step moved to:

- r_pose = exp(−k_pose · mean |q_f − q̃_f|) over the 20 finger angles (Eq. 7);
- r_joint = exp(−k_joint · mean ‖x_b − x̃_b‖) over the 21 hand points (Eq. 8);
- r_orient = exp(−k_orient · mean angle(R_b, R̃_b)) over the 16 hand bodies (Eq. 9);
- r_vel = exp(−k_vel · mean |q̇ − q̃̇|) over the 26 hand DoFs (Eq. 10);
- r_opos = exp(−k_opos ‖p_o − p̃_o‖), r_orot = exp(−k_orot angle(R_o, R̃_o)),
  r_opose = r_opos · r_orot (Eq. 11's pose term);
- r_ovel = exp(−k_ovel · mean |(v_o, ω_o) − (ṽ_o, ω̃_o)|), both world frame (Eq. 11);
- r_phys = exp(−k_phys (‖f_res‖ + w_torque ‖τ_res‖)) (Eq. 16), 0 for a non-finite residual.

r_hand = Σ w r / Σ w over the four hand terms (Eq. 6). `RewardForm.PAPER`: r_object =
(w_opose r_opose + w_ovel r_ovel) / (w_opose + w_ovel) and r = r_hand · r_object · r_phys.
`RewardForm.AUTHORS`: r_object = (w_opos r_opos + w_orot r_orot + w_ovel r_ovel + w_phys r_phys)
/ Σ w and r = r_hand · r_object. Either way r ∈ [0, 1].
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from hoic.envs.config import RewardConfig, RewardForm

REWARD_TERMS = (
    "r_pose",
    "r_joint",
    "r_orient",
    "r_vel",
    "r_hand",
    "r_opos",
    "r_orot",
    "r_opose",
    "r_ovel",
    "r_object",
    "r_phys",
    "reward",
)
"""Keys of `reward_terms`' result (also in the env's `info`)."""


def physics_term(score: float, config: RewardConfig) -> float:
    """r_phys of a residual score ‖f_res‖ + w_torque ‖τ_res‖ (N); 0 when not finite."""
    return math.exp(-config.k_phys * score) if math.isfinite(score) else 0.0


def reward_terms(errors: NDArray[np.float64], r_phys: float, config: RewardConfig) -> dict:
    """Returns every reward term and the total under `config.form` (keys: `REWARD_TERMS`).

    Args:
        errors: The tracking errors (9,), `kernels.ERROR_NAMES` order.
        r_phys: The physics term in [0, 1].
        config: Kernels, weights and form.
    """
    e = errors.tolist()
    c = config
    r_pose = math.exp(-c.k_pose * e[0])
    r_joint = math.exp(-c.k_joint * e[1])
    r_orient = math.exp(-c.k_orient * e[3])
    r_vel = math.exp(-c.k_vel * e[5])
    r_opos = math.exp(-c.k_opos * e[6])
    r_orot = math.exp(-c.k_orot * e[7])
    r_ovel = math.exp(-c.k_ovel * e[8])
    r_opose = r_opos * r_orot
    hand_w = c.w_pose + c.w_joint + c.w_orient + c.w_vel
    r_hand = c.w_pose * r_pose + c.w_joint * r_joint + c.w_orient * r_orient + c.w_vel * r_vel
    r_hand /= hand_w
    if c.form is RewardForm.PAPER:
        r_object = (c.w_opose * r_opose + c.w_ovel * r_ovel) / (c.w_opose + c.w_ovel)
        total = r_hand * r_object * r_phys
    else:
        obj_w = c.w_opos + c.w_orot + c.w_ovel + c.w_phys
        r_object = (
            c.w_opos * r_opos + c.w_orot * r_orot + c.w_ovel * r_ovel + c.w_phys * r_phys
        ) / obj_w
        total = r_hand * r_object
    values = (
        r_pose,
        r_joint,
        r_orient,
        r_vel,
        r_hand,
        r_opos,
        r_orot,
        r_opose,
        r_ovel,
        r_object,
        r_phys,
        total,
    )
    out = dict(zip(REWARD_TERMS, values, strict=True))
    if not math.isfinite(total):  # a NaN error: the least reward
        out = dict.fromkeys(REWARD_TERMS, 0.0)
    return out
