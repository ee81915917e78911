"""The observation (paper Eq. 2), all in the frame of the simulated hand root (the palm) except
the root orientation itself; rotations in the 6-D representation (`rotations.matrix_to_rot6d`).

With R, p the palm's orientation and position, R_o, p_o the object's, and x_b the 21 hand points
(16 body origins, palm first, then 5 fingertips), the float32 vector is, in this order:

| block | size |
|---|---|
| root orientation R, 6-D (the only absolute quantity) | 6 |
| finger angles q[6:26] (rad) | 20 |
| finger velocities (rad/s) | 20 |
| Rᵀ v_root (m/s), Rᵀ ω_root (rad/s, from the hinge rates) | 6 |
| Rᵀ (x_b − p) for the 20 non-palm points (m) | 60 |
| Rᵀ (p_o − p) (m), 6-D of Rᵀ R_o | 9 |
| Rᵀ v_o (m/s), Rᵀ ω_o (rad/s; ω_o converted from MuJoCo's body frame to world first) | 6 |
| per future frame i = 1..N, frame-major (below) | 98 each |

Future frame block: q̃_{t+i}[6:] − q[6:] (20), Rᵀ(p̃_{t+i} − p) (3), 6-D of Rᵀ R̃_{t+i} (6),
Rᵀ(x̃_{b,t+i} − x_b) for the 20 non-palm points (60), Rᵀ(p̃_{o,t+i} − p_o) (3), and the 6-D of
Rᵀ (R̃_{o,t+i} R_oᵀ) R, the object's rotation still to go, in root axes (6).

Total 127 + 98 N (617 for N = 5, the authors' size). Future frames past the sequence's end repeat
its last frame. Values are clipped to ± `EnvConfig.observation_bound` (NaN becomes 0).
"""

from __future__ import annotations

BASE_SIZE = 127
"""Size of the current-state part."""
FUTURE_SIZE = 98
"""Size of one future frame's block."""


def observation_size(future_frames: int) -> int:
    """Returns the observation length for N future frames: 127 + 98 N."""
    return BASE_SIZE + FUTURE_SIZE * future_frames
