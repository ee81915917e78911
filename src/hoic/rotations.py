"""The only rotation code in hoic. Quaternions are (w, x, y, z), scalar first, unit norm.

Every function is vectorised over leading dimensions: a quaternion array has shape (..., 4) and a
rotation-matrix array (..., 3, 3).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def quat_normalize(quat: ArrayLike) -> FloatArray:
    """Returns unit quaternions with non-negative w (the same rotations).

    Args:
        quat: Quaternions, shape (..., 4), any non-zero norm.
    """
    q = np.asarray(quat, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0.0, -q, q)


def quat_conjugate(quat: ArrayLike) -> FloatArray:
    """Returns the conjugate (the inverse of a unit quaternion), shape (..., 4)."""
    q = np.array(quat, dtype=np.float64)
    q[..., 1:] *= -1.0
    return q


def quat_multiply(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Returns the Hamilton product a ⊗ b (apply b first, then a), shape (..., 4)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_to_matrix(quat: ArrayLike) -> FloatArray:
    """Returns rotation matrices, shape (..., 3, 3), of unit quaternions (..., 4)."""
    w, x, y, z = np.moveaxis(np.asarray(quat, dtype=np.float64), -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def matrix_to_quat(matrix: ArrayLike) -> FloatArray:
    """Returns unit quaternions (..., 4) with w ≥ 0 of rotation matrices (..., 3, 3).

    Uses the numerically stable branch (largest diagonal term) per matrix.
    """
    m = np.asarray(matrix, dtype=np.float64)
    trace = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    candidates = np.stack(
        [
            np.stack(
                [
                    1 + trace,
                    m[..., 2, 1] - m[..., 1, 2],
                    m[..., 0, 2] - m[..., 2, 0],
                    m[..., 1, 0] - m[..., 0, 1],
                ],
                -1,
            ),
            np.stack(
                [
                    m[..., 2, 1] - m[..., 1, 2],
                    1 + m[..., 0, 0] - m[..., 1, 1] - m[..., 2, 2],
                    m[..., 0, 1] + m[..., 1, 0],
                    m[..., 0, 2] + m[..., 2, 0],
                ],
                -1,
            ),
            np.stack(
                [
                    m[..., 0, 2] - m[..., 2, 0],
                    m[..., 0, 1] + m[..., 1, 0],
                    1 - m[..., 0, 0] + m[..., 1, 1] - m[..., 2, 2],
                    m[..., 1, 2] + m[..., 2, 1],
                ],
                -1,
            ),
            np.stack(
                [
                    m[..., 1, 0] - m[..., 0, 1],
                    m[..., 0, 2] + m[..., 2, 0],
                    m[..., 1, 2] + m[..., 2, 1],
                    1 - m[..., 0, 0] - m[..., 1, 1] + m[..., 2, 2],
                ],
                -1,
            ),
        ],
        axis=-2,
    )
    pivots = np.stack([trace, m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]], -1)
    best = np.argmax(pivots, axis=-1)
    q = np.take_along_axis(candidates, best[..., None, None], axis=-2)[..., 0, :]
    return quat_normalize(q)


def quat_from_axis_angle(axis: ArrayLike, angle: ArrayLike) -> FloatArray:
    """Returns the rotation by `angle` (rad, shape (...)) about unit `axis` (..., 3)."""
    axis = np.asarray(axis, dtype=np.float64)
    half = 0.5 * np.asarray(angle, dtype=np.float64)[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * axis], axis=-1)


def quat_to_rotvec(quat: ArrayLike) -> FloatArray:
    """Returns the rotation vectors (axis × angle, rad, angle in [0, π]) of quaternions, (..., 3).

    Args:
        quat: Quaternions (..., 4), any non-zero norm; q and −q give the same vector.
    """
    q = quat_normalize(quat)
    v = q[..., 1:]
    sin_half = np.linalg.norm(v, axis=-1)
    angle = 2.0 * np.arctan2(sin_half, q[..., 0])
    # angle / sin(angle/2) → 2 / cos(angle/2) as the angle → 0.
    small = sin_half < 1e-8
    factor = np.where(
        small, 2.0 / np.maximum(q[..., 0], 1e-300), angle / np.where(small, 1.0, sin_half)
    )
    return v * factor[..., None]


def quat_from_rotvec(rotvec: ArrayLike) -> FloatArray:
    """Returns the unit quaternions (..., 4) of rotation vectors, the inverse of `quat_to_rotvec`.

    Exact for small angles: the axis is the vector over its norm (no 1 − cos cancellation), the
    zero vector gives the identity, and where the norm underflows (below about 1e-154 rad) the
    quaternion is (1, r/2), exact to double precision there.

    Args:
        rotvec: Rotation vectors r = axis × angle (..., 3), rad.

    Returns:
        Quaternions (cos(|r|/2), sin(|r|/2) r/|r|), shape (..., 4); w ≥ 0 for angles up to π.
    """
    rotvec = np.asarray(rotvec, dtype=np.float64)
    angle = np.linalg.norm(rotvec, axis=-1)
    positive = angle > 0.0
    safe = np.where(positive, angle, 1.0)[..., None]
    axis = np.where(positive[..., None], rotvec / safe, np.array([1.0, 0.0, 0.0]))
    quat = quat_from_axis_angle(axis, angle)
    underflow = ~positive & np.any(rotvec != 0.0, axis=-1)
    quat[..., 1:] = np.where(underflow[..., None], 0.5 * rotvec, quat[..., 1:])
    return quat


def quat_slerp(a: ArrayLike, b: ArrayLike, fraction: ArrayLike) -> FloatArray:
    """Returns the rotations a fraction of the way from a to b along the shorter arc.

    Args:
        a: Start quaternions (..., 4).
        b: End quaternions (..., 4); b and −b give the same result.
        fraction: Where on the arc, shape (...) broadcasting with the quaternions' leading
            dimensions (0: a, 1: b).

    Returns:
        Unit quaternions (..., 4), w ≥ 0.
    """
    a = quat_normalize(a)
    step = quat_to_rotvec(quat_multiply(b, quat_conjugate(a)))  # world-frame rotation a → b
    scaled = np.asarray(fraction, dtype=np.float64)[..., None] * step
    return quat_normalize(quat_multiply(quat_from_rotvec(scaled), a))


def world_angular_velocity(
    quats: ArrayLike, fps: float, frames: ArrayLike | None = None
) -> FloatArray:
    """Returns the world-frame angular velocity, rad/s, of orientations sampled at `fps`.

    Central: ω_t = log(q_{t+1} q_{t−1}⁻¹) · fps/2, with log the rotation vector; at the ends the
    second-order one-sided form (4 log(q_1 q_0⁻¹) − log(q_2 q_0⁻¹)) · fps/2 (first-order for two
    frames, zero for one). Exact for rotation about a fixed axis with constant angular
    acceleration. The one definition of hoic (the reference, the physics audit).

    Args:
        quats: Orientations (T, 4), wxyz, any non-zero norm.
        fps: Sampling rate (Hz).
        frames: The frames to compute (default all).

    Returns:
        (len(frames), 3).
    """
    q = np.asarray(quats, dtype=np.float64)
    num = q.shape[0]
    t = np.arange(num) if frames is None else np.asarray(frames, dtype=np.int64).reshape(-1)
    if num < 2:
        return np.zeros((t.size, 3))

    def log(a: FloatArray, b: FloatArray) -> FloatArray:
        """Rotation vector of the world-frame rotation from b to a."""
        return quat_to_rotvec(quat_multiply(a, quat_conjugate(b)))

    if num == 2:
        return np.repeat(log(q[1], q[0])[None] * fps, t.size, axis=0)
    half = 0.5 * fps
    inner = np.clip(t, 1, num - 2)
    omega = log(q[inner + 1], q[inner - 1]) * half
    first, last = t == 0, t == num - 1
    if first.any():
        omega[first] = (4.0 * log(q[1], q[0]) - log(q[2], q[0])) * half
    if last.any():
        omega[last] = (4.0 * log(q[-1], q[-2]) - log(q[-1], q[-3])) * half
    return omega


def quat_angle(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Returns the angle (rad, in [0, π]) of the rotation that takes b to a, shape (...)."""
    dot = np.abs(np.sum(quat_normalize(a) * quat_normalize(b), axis=-1))
    return 2.0 * np.arccos(np.clip(dot, 0.0, 1.0))


def zxy_angles_from_quat(quat: ArrayLike) -> FloatArray:
    """Returns intrinsic z-x-y angles (a, b, c) with R = Rz(a) · Rx(b) · Ry(c), shape (..., 3).

    a and c lie in (−π, π], b in [−π/2, π/2]. The decomposition is singular where cos b = 0,
    i.e. where the rotated y axis is vertical.
    """
    r = quat_to_matrix(quat)
    b = np.arcsin(np.clip(r[..., 2, 1], -1.0, 1.0))
    a = np.arctan2(-r[..., 0, 1], r[..., 1, 1])
    c = np.arctan2(-r[..., 2, 0], r[..., 2, 2])
    return np.stack([a, b, c], axis=-1)


def quat_from_zxy_angles(angles: ArrayLike) -> FloatArray:
    """Returns the quaternion of R = Rz(a) · Rx(b) · Ry(c) for angles (..., 3) in rad."""
    angles = np.asarray(angles, dtype=np.float64)
    z = quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), angles[..., 0])
    x = quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), angles[..., 1])
    y = quat_from_axis_angle(np.array([0.0, 1.0, 0.0]), angles[..., 2])
    return quat_normalize(quat_multiply(quat_multiply(z, x), y))


def matrix_to_rot6d(matrix: ArrayLike) -> FloatArray:
    """Returns the 6-D rotation representation (Zhou et al. 2019): the first two columns.

    Args:
        matrix: Rotation matrices (..., 3, 3).

    Returns:
        (..., 6): column 0 then column 1, i.e. (R00, R10, R20, R01, R11, R21).
    """
    m = np.asarray(matrix, dtype=np.float64)
    return np.concatenate([m[..., :, 0], m[..., :, 1]], axis=-1)


def rot6d_to_matrix(rot6d: ArrayLike) -> FloatArray:
    """Returns the rotation matrices (..., 3, 3) of 6-D representations (..., 6) by Gram–Schmidt.

    The inverse of `matrix_to_rot6d` for exact input; any two non-parallel 3-vectors give the
    nearest rotation whose first column is along the first vector.
    """
    v = np.asarray(rot6d, dtype=np.float64)
    a = v[..., :3] / np.linalg.norm(v[..., :3], axis=-1, keepdims=True)
    b = v[..., 3:] - np.sum(a * v[..., 3:], axis=-1, keepdims=True) * a
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    c = np.cross(a, b)
    return np.stack([a, b, c], axis=-1)
