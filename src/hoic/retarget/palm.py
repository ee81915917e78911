"""The palm's orientation steadied over time, and the fingers refitted to it.

A per-frame fit takes the palm's orientation from the few keypoints fixed in the palm (the wrist
and the knuckles, 5–9 cm apart), so noise on them turns the whole hand from frame to frame: with
σ = 5 mm per coordinate on 21 keypoints, smoothed over 9 frames before the fit, the palm still
jitters by 1.6° (four times the benchmark tracker's 0.4°), which is 4 mm at fingertips 15 cm
away, into the object and out of it. Here the fitted orientations are smoothed over a longer
window (Savitzky–Golay of order 2 in each frame's tangent space, `smooth_rotations`), each run
of fitted frames on its own, and the fingers are fitted again with the palm at the smoothed pose
(`FingerFitter`), so that they still reach their keypoints. The palm's position is kept: its
noise is averaged over all the palm's keypoints and moves the fingertips no more than itself.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from hoic.data.smoothing import smooth_rotations
from hoic.retarget.ik import FingerFitter, FrameFit, IKConfig
from hoic.retarget.layouts import KeypointLayout

FloatArray = NDArray[np.float64]


def fitted_runs(fitted: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """The runs of consecutive fitted frames, as (first, end) frame pairs (end exclusive)."""
    edges = np.diff(np.concatenate([[0], fitted.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist()
    return list(zip(starts, ends, strict=True))


def steady_palm(quats: FloatArray, fitted: NDArray[np.bool_], window: int) -> FloatArray:
    """The palm's orientations (T, 4), wxyz, smoothed over `window` frames (odd), order 2,
    within each run of fitted frames (a run shorter than the window is kept as it is); the
    frames not fitted are kept."""
    out = quats.copy()
    for first, end in fitted_runs(fitted):
        out[first:end] = smooth_rotations(quats[first:end], window, 2)
    return out


def steady_palm_fits(
    keypoints: FloatArray,
    confidence: FloatArray | None,
    fits: list[FrameFit],
    layout: KeypointLayout,
    hand_scale: float,
    window: int,
    config: IKConfig,
) -> list[FrameFit]:
    """The per-frame fits with the palm's orientation smoothed (`steady_palm`) and the fingers
    refitted to it, each frame warm-started from its own first fit.

    Args:
        keypoints: The keypoints the fits were made to (T, K, 3), m; NaN where missing.
        confidence: (T, K) in [0, 1], or None.
        fits: `HandFitter.fit` of each frame (T).
        layout: The keypoints' layout.
        hand_scale: The hand's size.
        window: The smoothing window (frames, odd, > 2).
        config: The IK settings.

    Returns:
        The new fits (T); frames that were not fitted are kept as they were.
    """
    qpos = np.array([fit.qpos for fit in fits])
    fitted = np.isfinite([fit.residual for fit in fits])
    quats = steady_palm(qpos[:, 3:7], fitted, window)
    fitter = FingerFitter(layout, hand_scale, config)
    out = list(fits)
    for t in np.flatnonzero(fitted):
        again = fitter.fit(
            keypoints[t],
            qpos[t, :3],
            quats[t],
            qpos[t, 7:],
            None if confidence is None else confidence[t],
        )
        out[t] = FrameFit(again.qpos, again.residual, fits[t].iterations + again.iterations)
    return out
