"""Object poses as trackers give them: 4 × 4 matrices or position + quaternion (wxyz or xyzw,
named explicitly), in world or camera coordinates → positions (m) and wxyz quaternions in the
world frame."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hoic.errors import SequenceError
from hoic.rotations import matrix_to_quat, quat_normalize, quat_to_matrix

FloatArray = NDArray[np.float64]

QUAT_ORDERS = ("wxyz", "xyzw")
ORTHONORMAL_TOLERANCE = 1e-3
"""Largest accepted |RᵀR − I| entry of a rotation given as a matrix."""


def poses_from_matrices(matrices: ArrayLike, field: str = "object_matrix") -> FloatArray:
    """Checks homogeneous transforms (T, 4, 4) and returns them as float64.

    Raises:
        SequenceError: Wrong shape, a last row other than (0, 0, 0, 1), or a rotation block
            that is not orthonormal with determinant +1 (the first bad frame is named).
    """
    m = np.asarray(matrices, dtype=np.float64)
    if m.ndim != 3 or m.shape[1:] != (4, 4):
        raise SequenceError(field, f"has shape {m.shape}", "give (T, 4, 4) matrices")
    finite = np.isfinite(m).all(axis=(1, 2))
    bottom = np.abs(m[:, 3] - (0.0, 0.0, 0.0, 1.0)).max(axis=1) > 1e-6
    rot = m[:, :3, :3]
    gram = np.abs(np.einsum("tji,tjk->tik", rot, rot) - np.eye(3)).max(axis=(1, 2))
    bad = finite & (bottom | (gram > ORTHONORMAL_TOLERANCE) | (np.linalg.det(rot) < 0))
    if bad.any():
        t = int(np.flatnonzero(bad)[0])
        raise SequenceError(
            f"{field}[{t}]",
            f"is not a rigid transform (|RᵀR − I| = {gram[t]:.3g}, det R = "
            f"{np.linalg.det(rot[t]):.3g}, last row {m[t, 3].tolist()})",
            "give rotation blocks that are orthonormal with determinant +1 and a last row "
            "0 0 0 1 (orthonormalise the tracker's output, e.g. by SVD)",
        )
    return m


def pose_matrices(
    positions: ArrayLike, quaternions: ArrayLike, quat_order: str, field: str = "object_quat"
) -> FloatArray:
    """Homogeneous transforms (T, 4, 4) of positions (T, 3) and quaternions (T, 4) given in
    `quat_order` (``wxyz`` or ``xyzw``)."""
    if quat_order not in QUAT_ORDERS:
        raise SequenceError(
            "quat_order", f"is {quat_order!r}", f"name the order: one of {', '.join(QUAT_ORDERS)}"
        )
    p = np.asarray(positions, dtype=np.float64)
    q = np.asarray(quaternions, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3 or q.shape != (p.shape[0], 4):
        raise SequenceError(
            field, f"has shape {q.shape} beside positions {p.shape}", "give (T, 3) and (T, 4)"
        )
    if quat_order == "xyzw":
        q = q[:, [3, 0, 1, 2]]
    norms = np.linalg.norm(q, axis=1)
    if (np.isfinite(norms) & (norms < 1e-6)).any():
        t = int(np.flatnonzero(np.isfinite(norms) & (norms < 1e-6))[0])
        raise SequenceError(f"{field}[{t}]", "is a zero quaternion", "give unit quaternions")
    out = np.tile(np.eye(4), (p.shape[0], 1, 1))
    out[:, :3, :3] = quat_to_matrix(quat_normalize(np.where(np.isfinite(q), q, [1.0, 0, 0, 0])))
    out[:, :3, 3] = p
    out[~np.isfinite(q).all(axis=1) | ~np.isfinite(p).all(axis=1)] = np.nan
    return out


def to_world(matrices: FloatArray, camera_to_world: ArrayLike | None) -> FloatArray:
    """Transforms (T, 4, 4) in the camera frame → the world frame (unchanged without a camera
    pose)."""
    if camera_to_world is None:
        return matrices
    return np.asarray(camera_to_world, dtype=np.float64) @ matrices


def matrices_to_pose(matrices: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Positions (T, 3) and wxyz quaternions (T, 4) of transforms (T, 4, 4); NaN stays NaN."""
    finite = np.isfinite(matrices).all(axis=(1, 2))
    quat = np.full((matrices.shape[0], 4), np.nan)
    if finite.any():
        quat[finite] = quat_normalize(matrix_to_quat(matrices[finite, :3, :3]))
    return matrices[:, :3, 3].copy(), quat
