"""The reward (paper Eq. 4–11 and 16) from the tracking errors and the residual wrench.

Terms, each exp(−k · error) in [0, 1], with the errors of `hoic.envs.layout.ERROR_NAMES` against the
reference frame the step moved to:

- r_pose = exp(−k_pose · mean |q_f − q̃_f|) over the 20 finger angles (Eq. 7);
- r_joint = exp(−k_joint · mean ‖x_b − x̃_b‖) over the 21 hand points (Eq. 8);
- r_orient = exp(−k_orient · mean angle(R_b, R̃_b)) over the 16 hand bodies (Eq. 9);
- r_vel = exp(−k_vel · mean |q̇ − q̃̇|) over the 26 hand DoFs (Eq. 10);
- r_opos = exp(−k_opos ‖p_o − p̃_o‖), r_orot = exp(−k_orot angle(R_o, R̃_o)),
  r_opose = r_opos · r_orot (Eq. 11's pose term);
- r_ovel = exp(−k_ovel · mean |(v_o, ω_o) − (ṽ_o, ω̃_o)|), both world frame (Eq. 11);
- r_orel = exp(−k_orel_pos ‖Δp_rel‖ − k_orel_rot angle(R_rel, R̃_rel)), the object's pose in the
  palm frame against the reference's (hoic's: how the object sits in the grasp);
- r_phys = exp(−k_phys (‖f_res‖ + w_torque ‖τ_res‖)) (Eq. 16), 0 for a non-finite residual.

r_hand = Σ w r / Σ w over the four hand terms (Eq. 6). `RewardForm.PAPER`: r_object =
(w_opose r_opose + w_ovel r_ovel + w_orel r_orel) / (w_opose + w_ovel + w_orel) and
r = r_hand · r_object · r_phys. `RewardForm.AUTHORS`: r_object = (w_opos r_opos + w_orot r_orot
+ w_ovel r_ovel + w_phys r_phys + w_orel r_orel) / Σ w and r = r_hand · r_object. Either way
r ∈ [0, 1]; w_orel = 0 (the default) is the paper's and the authors' reward.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

from hoic.envs import layout as L
from hoic.envs.config import RewardConfig, RewardForm

FloatArray = NDArray[np.float64]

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
    "r_orel",
    "r_object",
    "r_phys",
    "reward",
)
"""Keys of `reward_terms`' result (also in the env's `info`), the order of `reward_values`."""

_PACKED = (
    "k_pose",
    "k_joint",
    "k_orient",
    "k_vel",
    "k_opos",
    "k_orot",
    "k_ovel",
    "k_phys",
    "w_torque",
    "w_pose",
    "w_joint",
    "w_orient",
    "w_vel",
    "w_opose",
    "w_ovel",
    "w_opos",
    "w_orot",
    "w_phys",
    "k_orel_pos",
    "k_orel_rot",
    "w_orel",
)
"""The `RewardConfig` fields in `pack_reward`'s order (then the form: 0 paper, 1 authors)."""
# each constant's slot in the packed vector, by its name
K_POSE = _PACKED.index("k_pose")
K_JOINT = _PACKED.index("k_joint")
K_ORIENT = _PACKED.index("k_orient")
K_VEL = _PACKED.index("k_vel")
K_OPOS = _PACKED.index("k_opos")
K_OROT = _PACKED.index("k_orot")
K_OVEL = _PACKED.index("k_ovel")
K_PHYS = _PACKED.index("k_phys")
W_TORQUE = _PACKED.index("w_torque")
W_POSE = _PACKED.index("w_pose")
W_JOINT = _PACKED.index("w_joint")
W_ORIENT = _PACKED.index("w_orient")
W_VEL = _PACKED.index("w_vel")
W_OPOSE = _PACKED.index("w_opose")
W_OVEL = _PACKED.index("w_ovel")
W_OPOS = _PACKED.index("w_opos")
W_OROT = _PACKED.index("w_orot")
W_PHYS = _PACKED.index("w_phys")
K_OREL_POS = _PACKED.index("k_orel_pos")
K_OREL_ROT = _PACKED.index("k_orel_rot")
W_OREL = _PACKED.index("w_orel")
_FORM = len(_PACKED)


def pack_reward(config: RewardConfig) -> FloatArray:
    """Returns the constants of `config` as the vector (22,) that `reward_values` reads."""
    form = 0.0 if config.form is RewardForm.PAPER else 1.0
    return np.array([getattr(config, name) for name in _PACKED] + [form])


@numba.njit(cache=True, nogil=True)
def physics_value(score: float, params: FloatArray) -> float:  # pragma: no cover
    """r_phys of a residual score ‖f_res‖ + w_torque ‖τ_res‖ (N); 0 when not finite."""
    return math.exp(-params[K_PHYS] * score) if math.isfinite(score) else 0.0


@numba.njit(cache=True, nogil=True)
def reward_values(
    errors: FloatArray, r_phys: float, params: FloatArray, out: FloatArray, at: int
) -> None:  # pragma: no cover
    """Writes the terms (`REWARD_TERMS` order) into ``out[at:at + 13]``; all 0 when the total
    is not finite (a NaN error: the least reward).

    Args:
        errors: The tracking errors (11,), `hoic.envs.layout.ERROR_NAMES` order.
        r_phys: The physics term in [0, 1].
        params: `pack_reward`'s vector.
        out: The destination.
        at: Offset of the first term in `out`.
    """
    p, e = params, errors
    r_pose = math.exp(-p[K_POSE] * e[L.FINGER_ANGLE])
    r_joint = math.exp(-p[K_JOINT] * e[L.HAND_POINTS])
    r_orient = math.exp(-p[K_ORIENT] * e[L.BODY_ROTATION])
    r_vel = math.exp(-p[K_VEL] * e[L.HAND_VELOCITY])
    r_opos = math.exp(-p[K_OPOS] * e[L.OBJECT_POSITION])
    r_orot = math.exp(-p[K_OROT] * e[L.OBJECT_ROTATION])
    r_ovel = math.exp(-p[K_OVEL] * e[L.OBJECT_VELOCITY])
    r_orel = math.exp(
        -p[K_OREL_POS] * e[L.OBJECT_IN_HAND_POSITION] - p[K_OREL_ROT] * e[L.OBJECT_IN_HAND_ROTATION]
    )
    r_opose = r_opos * r_orot
    r_hand = (
        p[W_POSE] * r_pose + p[W_JOINT] * r_joint + p[W_ORIENT] * r_orient + p[W_VEL] * r_vel
    ) / (p[W_POSE] + p[W_JOINT] + p[W_ORIENT] + p[W_VEL])
    if p[_FORM] == 0.0:
        r_object = (p[W_OPOSE] * r_opose + p[W_OVEL] * r_ovel + p[W_OREL] * r_orel) / (
            p[W_OPOSE] + p[W_OVEL] + p[W_OREL]
        )
        total = r_hand * r_object * r_phys
    else:
        r_object = (
            p[W_OPOS] * r_opos
            + p[W_OROT] * r_orot
            + p[W_OVEL] * r_ovel
            + p[W_PHYS] * r_phys
            + p[W_OREL] * r_orel
        ) / (p[W_OPOS] + p[W_OROT] + p[W_OVEL] + p[W_PHYS] + p[W_OREL])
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
        r_orel,
        r_object,
        r_phys,
        total,
    )
    finite = math.isfinite(total)
    for i in range(13):
        out[at + i] = values[i] if finite else 0.0


def reward_terms(errors: FloatArray, r_phys: float, config: RewardConfig) -> dict[str, float]:
    """Returns every reward term and the total under `config.form` (keys: `REWARD_TERMS`).

    Args:
        errors: The tracking errors (11,), `hoic.envs.layout.ERROR_NAMES` order.
        r_phys: The physics term in [0, 1].
        config: Kernels, weights and form.
    """
    out = np.empty(len(REWARD_TERMS))
    reward_values(np.asarray(errors, dtype=np.float64), r_phys, pack_reward(config), out, 0)
    return dict(zip(REWARD_TERMS, out.tolist(), strict=True))
