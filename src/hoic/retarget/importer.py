"""Tracker output → a validated ``hoic.sequence/1``, and a refined sequence → the user's layout.

`import_tracking`: units → metres, camera → world, resampled to the policy rate (30 Hz), the
hand's side checked, its size estimated from bone lengths once per sequence, jittery keypoints
smoothed, then inverse kinematics per frame (`hoic.retarget.ik.HandFitter`) and, for smoothed
keypoints, the palm's orientation steadied and the fingers refitted (`hoic.retarget.palm`).
Frames that cannot be fitted (too few keypoints, or no object pose) are written as lost
(``valid`` false), for the refinement to bridge. The per-frame fit residual is the
``fit_residual`` extra (m; 0 on lost frames).

`export_tracking`: a sequence's hand as the layout's keypoints and its object poses, in the
same file conventions (world frame, metres unless told otherwise).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from hoic import constants as C
from hoic.data.sequence import HAND_SCALE_KEY, Sequence
from hoic.data.smoothing import smooth_values
from hoic.data.validate import validate_sequence
from hoic.errors import ConfigError, SequenceError
from hoic.retarget.files import Tracking
from hoic.retarget.ik import HandFitter, IKConfig, ik_model
from hoic.retarget.layouts import KeypointLayout
from hoic.retarget.objects import matrices_to_pose, pose_matrices, to_world
from hoic.retarget.palm import steady_palm_fits
from hoic.retarget.points import hand_keypoints
from hoic.retarget.scale import estimate_hand_scale, handedness
from hoic.rotations import quat_slerp

logger = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]

POLICY_RATE = 30.0
"""The rate of hoic's sequences and policies (Hz)."""

UNITS: dict[str, float] = {"m": 1.0, "mm": 1e-3, "cm": 1e-2}
"""Metres per unit of the tracker's lengths."""

MIRROR = np.diag([-1.0, 1.0, 1.0])
"""The reflection that makes a left hand a right one (world x → −x)."""
MIRROR4 = np.diag([-1.0, 1.0, 1.0, 1.0])
"""`MIRROR` on homogeneous transforms; M T M keeps a rotation proper."""


@dataclass(frozen=True)
class ImportConfig:
    """How tracker output is imported.

    Attributes:
        units: The tracker's length unit (``m``, ``mm`` or ``cm``).
        object_units: The object poses' length unit, where it is not `units` (None: the same).
        hand_scale: The hand's size relative to hoic's default hand (None: from bone lengths;
            1.0 where the layout has no bones).
        mirror: Mirror a left hand (and the object's poses) through the world's x = 0 plane
            into a right one; without it a left hand is refused.
        fps: The rate to resample to (Hz).
        smoothing_window: Savitzky–Golay window (frames, odd; 1: none) over each keypoint's
            track before the fit, order 2: it takes out the tracker's frame-to-frame jitter,
            which the fit would otherwise turn into joint-angle noise, and clipped at the joint
            limits, a bias (missing points are bridged for their neighbours, not filled).
        jitter_threshold: Smooth only keypoints this jittery or more (m): the median distance
            of the tracks from their smoothed version (0: always). Clean keypoints (a
            refinement's export: 0.15 mm) are fitted as they are, noisy ones (σ = 1 mm per
            coordinate: 1.3 mm) smoothed.
        palm_window: Where the keypoints are smoothed, the fitted palm orientations are
            smoothed too, by Savitzky–Golay over this many frames (odd; 1: not), order 2,
            and the fingers fitted again with the palm there (`hoic.retarget.palm`): the palm's
            few keypoints leave its orientation jittering, which moves the whole hand.
        ik: The inverse kinematics' settings.
    """

    units: str = "m"
    object_units: str | None = None
    hand_scale: float | None = None
    mirror: bool = False
    fps: float = POLICY_RATE
    smoothing_window: int = 9
    jitter_threshold: float = 5e-4
    palm_window: int = 21
    ik: IKConfig = field(default_factory=IKConfig)

    def __post_init__(self) -> None:
        for name in ("units", "object_units"):
            value = getattr(self, name)
            if value is not None and value not in UNITS:
                raise ConfigError(f"{name} = {value!r}; fix: use one of {', '.join(UNITS)}")
        for name in ("smoothing_window", "palm_window"):
            value = getattr(self, name)
            if value < 1 or value % 2 == 0:
                raise ConfigError(
                    f"{name} = {value}; fix: give an odd number of frames (1: no smoothing)"
                )


@dataclass(frozen=True)
class ImportResult:
    """An import.

    Attributes:
        sequence: The validated sequence.
        report: What was done and how well it fits (JSON-ready): frames in and out, the hand
            scale and how it was found, mirrored, lost frames, fit residual mean / p95 / max
            (mm), IK iterations per frame (both passes), whether the keypoints and the
            palm's orientation were smoothed.
    """

    sequence: Sequence
    report: dict[str, Any]


def resample(tracking: Tracking, fps: float) -> Tracking:
    """`tracking` at `fps` from its first to its last time: positions linear, rotations slerp
    between the two neighbouring samples; a value next to a missing one is missing. Unchanged
    when its times already are that rate."""
    times = tracking.times
    num = int(np.floor((times[-1] - times[0]) * fps + 1e-6)) + 1
    grid = times[0] + np.arange(num) / fps
    if num == tracking.num_frames and np.allclose(grid, times, atol=1e-6 / fps):
        return tracking
    after = np.clip(np.searchsorted(times, grid, side="right"), 1, len(times) - 1)
    before = after - 1
    w = np.clip((grid - times[before]) / (times[after] - times[before]), 0.0, 1.0)

    def linear(values: FloatArray) -> FloatArray:
        shape = (-1,) + (1,) * (values.ndim - 1)
        return (1 - w.reshape(shape)) * values[before] + w.reshape(shape) * values[after]

    pos, quat = matrices_to_pose(tracking.object_matrix)
    good = np.isfinite(quat).all(axis=1)
    q0 = np.where(good[before, None], quat[before], [1.0, 0, 0, 0])
    q1 = np.where(good[after, None], quat[after], [1.0, 0, 0, 0])
    rotations = quat_slerp(q0, q1, w)
    rotations[~(good[before] & good[after])] = np.nan
    matrix = pose_matrices(linear(pos), rotations, "wxyz")
    confidence = None if tracking.confidence is None else linear(tracking.confidence)
    return Tracking(grid, linear(tracking.keypoints), confidence, matrix, None)


def import_tracking(
    tracking: Tracking,
    layout: KeypointLayout,
    object_name: str,
    config: ImportConfig | None = None,
) -> ImportResult:
    """Imports a tracker's keypoints and object poses as a ``hoic.sequence/1``.

    Args:
        tracking: The tracker's output (`hoic.retarget.files.read_tracking`).
        layout: Its keypoints' layout.
        object_name: The object (built in or imported with ``hoic assets import``).
        config: Units, hand size, mirroring, rate and IK settings.

    Raises:
        SequenceError: Keypoints of the wrong count for the layout, lengths that look like
            another unit, a left hand without ``mirror``, an implausible hand size, or no frame
            that can be fitted.
    """
    config = config or ImportConfig()
    if tracking.keypoints.shape[1] != layout.size:
        raise SequenceError(
            "keypoints",
            f"have {tracking.keypoints.shape[1]} points per frame",
            f"layout {layout.name} has {layout.size}; pick the layout of your tracker "
            "(hoic data import --layout)",
        )
    unit = UNITS[config.units]
    keypoints = tracking.keypoints * unit
    matrix = tracking.object_matrix.copy()
    matrix[:, :3, 3] *= UNITS[config.object_units or config.units]
    if tracking.camera_to_world is not None:
        camera = tracking.camera_to_world.copy()
        camera[:3, 3] *= unit
        keypoints = np.einsum("ij,tkj->tki", camera[:3, :3], keypoints) + camera[:3, 3]
        matrix = to_world(matrix, camera)
    tracked = resample(Tracking(tracking.times, keypoints, tracking.confidence, matrix), config.fps)
    keypoints = tracked.keypoints
    side = handedness(keypoints, layout)
    mirrored = False
    if side is not None and side > 0:
        if not config.mirror:
            raise SequenceError(
                "keypoints",
                "are a left hand (the thumb is on the right of the palm)",
                "hoic's hand is a right hand: mirror it (hoic data import --mirror), or check "
                "the layout's point order",
            )
        keypoints = keypoints @ MIRROR
        tracked = Tracking(
            tracked.times, keypoints, tracked.confidence, MIRROR4 @ tracked.object_matrix @ MIRROR4
        )
        mirrored = True
    scale, source = _hand_scale(keypoints, layout, config)  # (which names a unit mistake)
    _check_object_distance(keypoints, tracked.object_matrix, object_name)
    smoothed = smooth_tracks(keypoints, config.smoothing_window)
    jitter = _jitter(keypoints, smoothed)
    if jitter < config.jitter_threshold:
        smoothed = keypoints
    fitter = HandFitter(layout, scale, config.ik)
    fits = [
        fitter.fit(smoothed[t], None if tracked.confidence is None else tracked.confidence[t])
        for t in range(tracked.num_frames)
    ]
    steadied = smoothed is not keypoints and config.palm_window > 1
    if steadied:
        fits = steady_palm_fits(
            smoothed, tracked.confidence, fits, layout, scale, config.palm_window, config.ik
        )
    qpos = np.array([f.qpos for f in fits])
    fitted = np.array([f.residual for f in fits])
    residual = _residuals(keypoints, qpos, layout, scale, fitter.model, fitted)
    obj_pos, obj_quat = matrices_to_pose(tracked.object_matrix)
    valid = np.isfinite(residual) & np.isfinite(obj_quat).all(axis=1)
    if not valid.any():
        raise SequenceError(
            "keypoints", "let no frame be fitted", "give at least 3 keypoints and an object pose"
        )
    joints = np.clip(qpos[:, 7:], C.JOINT_LOWER, C.JOINT_UPPER)
    hold = _last_valid(valid)
    sequence = Sequence(
        object=object_name,
        fps=config.fps,
        hand_root_pos=qpos[hold, :3],
        hand_root_quat=qpos[hold, 3:7],
        hand_joints=joints[hold],
        obj_pos=np.where(valid[:, None], obj_pos, obj_pos[hold]),
        obj_quat=np.where(valid[:, None], obj_quat, obj_quat[hold]),
        valid=valid,
        meta={
            HAND_SCALE_KEY: scale,
            "source": {"layout": layout.name, "mirrored": mirrored, "hand_scale_from": source},
        },
        extras={"fit_residual": np.where(valid, residual, 0.0)},
    )
    sequence = validate_sequence(sequence.to_arrays())
    fit_mm = 1e3 * residual[valid]
    report = {
        "frames_in": tracking.num_frames,
        "frames": tracked.num_frames,
        "fps": config.fps,
        "layout": layout.name,
        "hand_scale": scale,
        "hand_scale_from": source,
        "mirrored": mirrored,
        "lost_frames": int((~valid).sum()),
        "fit_residual_mm": {
            "mean": float(fit_mm.mean()),
            "p95": float(np.percentile(fit_mm, 95)),
            "max": float(fit_mm.max()),
        },
        "ik_iterations": float(np.mean([f.iterations for f in fits])),
        "jitter_mm": 1e3 * jitter,
        "smoothed": smoothed is not keypoints,
        "palm_smoothed": steadied,
    }
    return ImportResult(sequence, report)


def _hand_scale(
    keypoints: FloatArray, layout: KeypointLayout, config: ImportConfig
) -> tuple[float, str]:
    if config.hand_scale is not None:
        return float(config.hand_scale), "given"
    estimated = estimate_hand_scale(keypoints, layout, ik_model(1.0))
    if estimated is None:
        logger.warning(
            "layout %s has no bones to measure the hand by: the default size is used "
            "(give hand_scale for another)",
            layout.name,
        )
        return 1.0, "default"
    return estimated, "bone lengths"


def _residuals(
    keypoints: FloatArray,
    qpos: FloatArray,
    layout: KeypointLayout,
    scale: float,
    model: mujoco.MjModel,
    fitted: FloatArray,
) -> FloatArray:
    """Per frame, the mean distance (m) of the fitted hand's keypoints from the tracker's (the
    given ones, before smoothing); NaN where the fit failed (`fitted` NaN)."""
    points = hand_keypoints(layout, scale, qpos[:, :3], qpos[:, 3:7], qpos[:, 7:], model=model)
    distance = np.linalg.norm(points - keypoints, axis=-1)
    seen = np.isfinite(distance)
    mean = np.where(seen, distance, 0.0).sum(axis=1) / np.maximum(seen.sum(axis=1), 1)
    return np.where(np.isfinite(fitted) & seen.any(axis=1), mean, np.nan)


def smooth_tracks(keypoints: FloatArray, window: int) -> FloatArray:
    """Each keypoint's track (T, K, 3) smoothed by Savitzky–Golay (order 2) over `window`
    frames; missing values are interpolated for their neighbours' sake and stay missing."""
    if window <= 1 or keypoints.shape[0] < window:
        return keypoints
    seen = np.isfinite(keypoints).all(axis=2)
    frames = np.arange(keypoints.shape[0])
    filled = keypoints.copy()
    for k in range(keypoints.shape[1]):
        if seen[:, k].sum() >= 2:
            for axis in range(3):
                filled[:, k, axis] = np.interp(
                    frames, frames[seen[:, k]], keypoints[seen[:, k], k, axis]
                )
    smoothed = smooth_values(np.where(np.isfinite(filled), filled, 0.0), window, 2)
    return np.where(seen[..., None], smoothed, np.nan)


def _jitter(keypoints: FloatArray, smoothed: FloatArray) -> float:
    """The median distance (m) of the keypoints from their smoothed tracks (0: none seen)."""
    distance = np.linalg.norm(keypoints - smoothed, axis=-1)
    distance = distance[np.isfinite(distance)]
    return float(np.median(distance)) if distance.size else 0.0


def _check_object_distance(keypoints: FloatArray, matrices: FloatArray, object_name: str) -> None:
    """Refuses object poses that lie far from the hand for the object's size: poses in
    another unit or frame than the keypoints."""
    from hoic.assets.catalog import load_object

    seen = np.isfinite(keypoints).all(axis=2)
    counts = seen.sum(axis=1)
    centre = np.where(seen[..., None], keypoints, 0.0).sum(axis=1) / np.maximum(counts, 1)[:, None]
    distance = np.linalg.norm(matrices[:, :3, 3] - centre, axis=1)[counts > 0]
    distance = distance[np.isfinite(distance)]
    if not distance.size:
        return
    size = float(np.linalg.norm(load_object(object_name).extents))
    typical = float(np.median(distance))
    if typical > max(MAX_OBJECT_DISTANCE, 20.0 * size):
        raise SequenceError(
            "object poses",
            f"lie {typical:.3g} m from the hand (median), {typical / size:.0f}× the size of "
            f"{object_name!r} ({1e3 * size:.0f} mm)",
            "give them in the keypoints' units and frame (hoic data import --object-units, "
            "camera_T_wc), or check that they are the object's poses, not the camera's",
        )


MAX_OBJECT_DISTANCE = 1.0
"""The farthest (m, median over frames) an object may lie from the hand's keypoints before
its poses are taken for another unit or frame (or 20 × the object's size, if larger)."""


def _last_valid(valid: NDArray[np.bool_]) -> NDArray[np.int64]:
    """Per frame, the latest valid frame at or before it (the first valid one before that)."""
    index = np.where(valid, np.arange(valid.size), -1)
    held = np.maximum.accumulate(index)
    held[held < 0] = int(np.flatnonzero(valid)[0])
    return held


def export_tracking(sequence: Sequence, layout: KeypointLayout, units: str = "m") -> Tracking:
    """A sequence's hand as `layout`'s keypoints and its object poses (world frame, `units`),
    for `hoic.retarget.files.write_tracking`."""
    if units not in UNITS:
        raise ConfigError(f"units = {units!r}; fix: use one of {', '.join(UNITS)}")
    keypoints = hand_keypoints(
        layout,
        sequence.hand_scale,
        sequence.hand_root_pos,
        sequence.hand_root_quat,
        sequence.hand_joints,
    )
    matrix = pose_matrices(sequence.obj_pos, sequence.obj_quat, "wxyz")
    unit = UNITS[units]
    matrix[:, :3, 3] /= unit
    times = np.arange(sequence.num_frames) / sequence.fps
    return Tracking(times, keypoints / unit, None, matrix)
