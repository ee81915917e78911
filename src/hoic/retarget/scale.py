"""What the keypoints say about the hand: its size (from bone lengths), their units (metres or
millimetres) and which hand it is (hoic's hand is a right hand)."""

from __future__ import annotations

import itertools

import mujoco
import numpy as np
from numpy.typing import NDArray

from hoic import constants as C
from hoic.errors import SequenceError
from hoic.retarget.ik import point_offsets
from hoic.retarget.layouts import KeypointLayout

FloatArray = NDArray[np.float64]

_CHAINS: tuple[tuple[str, ...], ...] = (
    *(("wrist", f"{f}_mcp", f"{f}_pip", f"{f}_dip", f"{f}_tip") for f in C.FINGERS[:4]),
    *((f"{f}_metacarpal", f"{f}_mcp") for f in C.FINGERS[:4]),
    ("wrist", "thumb_cmc", "thumb_mcp", "thumb_ip", "thumb_tip"),
    ("wrist", "palm_centre"),
)
"""Chains of hand points whose consecutive distances do not change with the pose."""

BONES: tuple[tuple[str, str], ...] = tuple(
    pair for chain in _CHAINS for pair in itertools.pairwise(chain)
)
"""The rigid pairs of hand points (bones) whose lengths give the hand's size."""

SCALE_RANGE = (0.5, 2.0)
"""The hand sizes hoic models (relative to its default hand)."""


def layout_bones(layout: KeypointLayout) -> list[tuple[int, int, str, str]]:
    """The bones a layout measures: (keypoint a, keypoint b, point a, point b)."""
    out = []
    for a, b in BONES:
        i, j = layout.index(a), layout.index(b)
        if i is not None and j is not None:
            out.append((i, j, a, b))
    return out


def bone_length(lengths: FloatArray) -> float:
    """A rigid bone's length from its measured lengths over the frames (m), with the noise's
    lengthening taken out: with isotropic noise of variance s² per coordinate on each end, a
    bone of length L ≫ s measures ℓ = |L + n|, n ~ N(0, 2s²·I): E ℓ² = L² + 6s² and
    Var ℓ ≈ 2s² (the noise along the bone), so (E ℓ)² ≈ L² + 4s². Hence L² ≈ median(ℓ)² −
    2·spread², the spread from the median absolute deviation (robust to outliers); at most
    halved."""
    median = float(np.median(lengths))
    spread = 1.4826 * float(np.median(np.abs(lengths - median)))
    return float(np.sqrt(max(median**2 - 2.0 * spread**2, 0.25 * median**2)))


def estimate_hand_scale(
    keypoints: FloatArray, layout: KeypointLayout, unit_model: mujoco.MjModel
) -> float | None:
    """The hand's size from each bone's length over the frames (`bone_length`), against the
    same bones of the default hand: Σ m_b l_b / Σ l_b² (least squares). None when the layout has no
    bone (e.g. wrist and fingertips only).

    Args:
        keypoints: (T, K, 3), m; NaN where missing.
        layout: Their layout.
        unit_model: The IK hand at size 1 (`hoic.retarget.ik.ik_model(1.0)`).

    Raises:
        SequenceError: The keypoints look like millimetres, or the size is outside what hoic
            models.
    """
    bones = layout_bones(layout)
    if not bones:
        return None
    points = tuple(sorted({p for _, _, a, b in bones for p in (a, b)}))
    offsets = dict(zip(points, point_offsets(unit_model, points), strict=True))
    measured, model = [], []
    for i, j, a, b in bones:
        lengths = np.linalg.norm(keypoints[:, i] - keypoints[:, j], axis=-1)
        lengths = lengths[np.isfinite(lengths)]
        if lengths.size:
            measured.append(bone_length(lengths))
            model.append(float(np.linalg.norm(offsets[a] - offsets[b])))
    if not measured:
        return None
    m, ell = np.array(measured), np.array(model)
    scale = float(m @ ell / (ell @ ell))
    low, high = SCALE_RANGE
    if 1e3 * low <= scale <= 1e3 * high:
        raise SequenceError(
            "keypoints",
            f"give a hand {scale:.0f}× the default hand if read as metres",
            "they look like millimetres: pass units='mm' (hoic data import --units mm)",
        )
    if not low <= scale <= high:
        raise SequenceError(
            "keypoints",
            f"give a hand {scale:.3g}× the default hand (177 mm palm to middle fingertip)",
            f"check the units and the layout; hoic models hands {low}–{high}× that size",
        )
    return scale


def handedness(keypoints: FloatArray, layout: KeypointLayout) -> float | None:
    """Which hand the keypoints are: the median over frames of the sign of
    ((little MCP − index MCP) × (middle MCP − wrist)) · (thumb MCP − wrist): −1 for a right hand
    (hoic's), +1 for a left one; None when the layout lacks those points."""
    names = ("wrist", "index_mcp", "little_mcp", "middle_mcp", "thumb_mcp")
    keys = [layout.index(n) for n in names]
    if any(k is None for k in keys):
        return None
    wrist, index, little, middle, thumb = (keypoints[:, k] for k in keys)
    across = np.cross(little - index, middle - wrist)
    side = np.einsum("ij,ij->i", across, thumb - wrist)
    side = side[np.isfinite(side)]
    return float(np.median(np.sign(side))) if side.size else None
