"""Metric functions of a sequence: accuracy against its ground truth and physical plausibility.

Definitions, units and where they differ from the HOIC paper: docs/evaluate.md. In short:

- 3-D errors (`tip_err_mm`, `mpjpe_mm`, `obj_pos_err_mm`, `obj_rot_err_deg`): the 21 hand points
  (16 body origins, palm first, then the 5 fingertip sites) and the object pose against the
  ground truth, each pose set placed on a hand of its own size.
- `ape_px`: the paper's average pixel error of the 5 fingertips through the sequence's camera,
  over the tips that both projections put in front of the camera and inside the image.
- `obj_iou`: IoU of the object's visible (hand-occluded) silhouettes, rendered through the
  sequence's camera with MuJoCo's segmentation rendering, without the table.
- Physics (`phys_ratio`, `penetration_mm`, `hand_accel`, `object_accel`): the physics audit of
  `hoic.physics.audit` of the sequence's pose fields.

Every frame counts, `valid` or not; `SequenceEvaluation.summary_over` gives the metrics over a
subset of the frames (the valid or the lost ones). `sequence_metrics` always returns every key
of `SEQUENCE_METRICS`, NaN where a metric does not apply (no ground truth, no camera, no rendering).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hoic import constants as C
from hoic.config import HandConfig, SceneConfig
from hoic.data.sequence import (
    CAMERA_FIELDS,
    GT_HAND_SCALE_KEY,
    HAND_SCALE_KEY,
    POSE_FIELDS,
    Sequence,
)
from hoic.errors import SequenceError
from hoic.evaluate.metric_records import SEQUENCE_METRICS
from hoic.physics.audit import AuditConfig, MotionAudit, audit_sequence
from hoic.rotations import quat_angle
from hoic.scene import Scene, build_scene
from hoic.scene.state import motion_qpos, read_hand_points

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

NUM_HAND_POINTS = len(C.HAND_BODIES) + len(C.FINGERTIP_SITES)
"""The 21 hand points: `constants.HAND_BODIES` origins, then `constants.FINGERTIP_SITES`."""
_FIRST_TIP = len(C.HAND_BODIES)


@dataclass(frozen=True)
class MetricsConfig:
    """Settings of `evaluate_sequence`.

    Attributes:
        render_iou: Whether to render the object IoU (needs an offscreen OpenGL context,
            ``MUJOCO_GL=egl``); ``obj_iou`` is NaN when False.
        iou_scale: Size of the IoU masks relative to the camera's image (0 < scale ≤ 1).
        audit: Settings of the physics audit.
    """

    render_iou: bool = True
    iou_scale: float = 1.0
    audit: AuditConfig = field(default_factory=AuditConfig)


@dataclass(frozen=True)
class PinholeCamera:
    """An OpenCV pinhole camera.

    Attributes:
        K: Intrinsics (3, 3), px.
        T_cw: World-to-camera transform (4, 4), m.
        image_size: (width, height), px.
    """

    K: FloatArray
    T_cw: FloatArray
    image_size: IntArray


@dataclass(frozen=True)
class FrameMetrics:
    """Per-frame metrics of T frames, each (T,); NaN where a metric does not apply.

    Attributes:
        tip_err_mm: Mean 3-D distance of the 5 fingertips from the ground truth (mm).
        mpjpe_mm: Mean 3-D distance of the 21 hand points from the ground truth (mm).
        obj_pos_err_mm: Distance of the object body origin from the ground truth (mm).
        obj_rot_err_deg: Angle of the rotation between object and ground-truth orientation (deg).
        ape_px: Mean pixel distance of the frame's compared fingertips (px); NaN where none.
        ape_tips: Fingertips compared in the frame (0 to 5).
        obj_iou: IoU of the object silhouettes (-); NaN where both are empty or not rendered.
        penetration_mm: Mean penetration of the frame's contacts, 0 without contacts (mm).
        residual_force_n: Norm of the audit's residual force (the Phys. ratio's model) (N).
        num_contacts: Hand–object contacts.
        plausible: Physically plausible by the paper's criterion.
    """

    tip_err_mm: FloatArray
    mpjpe_mm: FloatArray
    obj_pos_err_mm: FloatArray
    obj_rot_err_deg: FloatArray
    ape_px: FloatArray
    ape_tips: IntArray
    obj_iou: FloatArray
    penetration_mm: FloatArray
    residual_force_n: FloatArray
    num_contacts: IntArray
    plausible: NDArray[np.bool_]


@dataclass(frozen=True)
class SequenceEvaluation:
    """The metrics of one sequence.

    Attributes:
        frames: Per-frame values, for plots.
        summary: Sequence-level values keyed by `SEQUENCE_METRICS` (NaN where they do not apply).
    """

    frames: FrameMetrics
    summary: dict[str, float]

    @property
    def ape_tips(self) -> int:
        """Number of fingertips the APE compared, over all frames."""
        return int(self.frames.ape_tips.sum())

    def summary_over(self, frames: NDArray[np.bool_]) -> dict[str, float]:
        """The summary over some frames (e.g. ``sequence.valid_mask``), keyed by
        `SEQUENCE_METRICS`: each per-frame metric averaged as `summary` averages it over all
        frames. The accelerations are a sequence's (second differences across the chosen
        frames' neighbours) and are NaN here.

        Args:
            frames: Which frames count (T,) bool.
        """
        return _frame_summary(self.frames, np.asarray(frames, dtype=bool))


def _frame_summary(f: FrameMetrics, mask: NDArray[np.bool_]) -> dict[str, float]:
    """The per-frame metrics averaged over the `mask` frames (`SEQUENCE_METRICS` order; the
    accelerations, a whole sequence's, NaN)."""
    summary = {
        "ape_px": _ape_mean(f.ape_px[mask], f.ape_tips[mask]),
        "obj_iou": _finite_mean(f.obj_iou[mask]),
        "phys_ratio": 100.0 * float(f.plausible[mask].mean()) if mask.any() else math.nan,
        "penetration_mm": _finite_mean(f.penetration_mm[mask]),
        "hand_accel": math.nan,
        "object_accel": math.nan,
        "tip_err_mm": _finite_mean(f.tip_err_mm[mask]),
        "mpjpe_mm": _finite_mean(f.mpjpe_mm[mask]),
        "obj_pos_err_mm": _finite_mean(f.obj_pos_err_mm[mask]),
        "obj_rot_err_deg": _finite_mean(f.obj_rot_err_deg[mask]),
    }
    return {key: summary[key] for key in SEQUENCE_METRICS}


def _poses(sequence: Sequence) -> dict[str, FloatArray]:
    return {name: np.asarray(getattr(sequence, name), dtype=np.float64) for name in POSE_FIELDS}


def _motion_qpos(scene: Scene, poses: dict[str, FloatArray]) -> tuple[FloatArray, FloatArray]:
    """Returns the hand's 26 joint positions (T, 26) and the object's free-joint qpos (T, 7)."""
    return motion_qpos(scene, *(poses[name] for name in POSE_FIELDS))


def hand_points(
    object_name: str, poses: dict[str, FloatArray], hand_scale: float = 1.0
) -> FloatArray:
    """World positions of the 21 hand points by forward kinematics (m), shape (T, 21, 3).

    The 16 body origins in `constants.HAND_BODIES` order (palm first), then the 5 fingertip sites
    in `constants.FINGERTIP_SITES` order: the points of the physics audit's hand smoothness.

    Args:
        object_name: The sequence's object (the scene is built for it).
        poses: The pose fields (`hoic.data.sequence.POSE_FIELDS` keys), each (T, width).
        hand_scale: Size of the hand the poses describe.
    """
    scene = build_scene(object_name, SceneConfig(hand=HandConfig(scale=hand_scale)))
    model, data, index = scene.model, scene.data, scene.index
    hand, _ = _motion_qpos(scene, poses)
    points = np.empty((hand.shape[0], NUM_HAND_POINTS, 3))
    for t, qpos in enumerate(hand):
        data.qpos[index.hand_qpos] = qpos
        mujoco.mj_kinematics(model, data)
        read_hand_points(scene, points[t])
    return points


def fingertip_positions(
    object_name: str, poses: dict[str, FloatArray], hand_scale: float = 1.0
) -> FloatArray:
    """World positions of the 5 fingertips by forward kinematics (m), shape (T, 5, 3).

    Args:
        object_name: The sequence's object (the scene is built for it).
        poses: The pose fields (`hoic.data.sequence.POSE_FIELDS` keys), each (T, width).
        hand_scale: Size of the hand the poses describe.
    """
    return hand_points(object_name, poses, hand_scale)[:, _FIRST_TIP:]


def ground_truth_of(sequence: Sequence) -> Sequence:
    """Returns a sequence whose pose fields are `sequence`'s ``gt_*`` fields, on a hand of
    `Sequence.gt_hand_scale`, with its camera: the ``ground_truth`` to evaluate a refinement of
    `sequence` (refined outputs carry no ground truth).

    Raises:
        SequenceError: The sequence lacks a ``gt_*`` pose field.
    """
    missing = [name for name in POSE_FIELDS if name not in sequence.gt]
    if missing:
        raise SequenceError(
            "gt_" + missing[0], "is missing", "evaluate a file that carries the gt_* fields"
        )
    meta = {**sequence.meta, HAND_SCALE_KEY: sequence.gt_hand_scale}
    meta.pop(GT_HAND_SCALE_KEY, None)
    poses = {name: sequence.gt[name] for name in POSE_FIELDS}
    return dataclasses.replace(sequence, **poses, valid=None, gt={}, meta=meta, extras={})


def resolve_ground_truth(sequence: Sequence, ground_truth: Sequence | None = None) -> Sequence:
    """Returns the truth to compare `sequence` with: `ground_truth` when given, whose pose fields
    are the truth, else `ground_truth_of(sequence)`.

    Raises:
        SequenceError: No ground truth is available, or `ground_truth` does not match
            (object, number of frames), or it carries ``gt_*`` fields itself (its pose fields
            are then a tracker's, not the truth).
    """
    if ground_truth is None:
        return ground_truth_of(sequence)
    if ground_truth.gt:
        raise SequenceError(
            "ground_truth",
            "carries gt_* fields, so its pose fields are not the truth",
            "pass hoic.evaluate.metrics.ground_truth_of(input_sequence)",
        )
    if ground_truth.object != sequence.object:
        raise SequenceError(
            "object",
            f"is {sequence.object!r} but the ground truth's is {ground_truth.object!r}",
            "compare sequences of the same object",
        )
    if ground_truth.num_frames != sequence.num_frames:
        raise SequenceError(
            "num_frames",
            f"is {sequence.num_frames} but the ground truth has {ground_truth.num_frames}",
            "compare sequences of the same frames",
        )
    return ground_truth


def sequence_camera(sequence: Sequence, fallback: Sequence | None = None) -> PinholeCamera:
    """Returns the camera of `sequence`, or of `fallback` when `sequence` has none.

    Raises:
        SequenceError: Naming the first camera field that `sequence` lacks, when neither
            sequence carries a whole camera.
    """
    camera = _find_camera(sequence, fallback)
    if camera is None:
        missing = next(name for name in CAMERA_FIELDS if getattr(sequence, name) is None)
        raise SequenceError(
            missing, "is missing", "evaluate a file that carries camera_K, camera_T_cw, image_size"
        )
    return camera


def _find_camera(sequence: Sequence, fallback: Sequence | None) -> PinholeCamera | None:
    for candidate in (sequence, fallback):
        if candidate is not None and all(getattr(candidate, f) is not None for f in CAMERA_FIELDS):
            return PinholeCamera(candidate.camera_K, candidate.camera_T_cw, candidate.image_size)
    return None


def project_points(
    points_w: ArrayLike, camera: PinholeCamera
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Projects world points into the image.

    Args:
        points_w: World points (..., 3), m.
        camera: The camera.

    Returns:
        Pixel coordinates (..., 2) in OpenCV's continuous convention (pixel centres at
        integer + 0.5), and whether each point is visible (..., ): in front of the camera
        (depth > 0) and inside the image, 0 ≤ u < width and 0 ≤ v < height.
    """
    points_w = np.asarray(points_w, dtype=np.float64)
    points_c = points_w @ camera.T_cw[:3, :3].T + camera.T_cw[:3, 3]
    depth = points_c[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = (points_c[..., :2] / depth[..., None]) @ camera.K[:2, :2].T + camera.K[:2, 2]
    width, height = camera.image_size
    inside = (uv[..., 0] >= 0) & (uv[..., 0] < width) & (uv[..., 1] >= 0) & (uv[..., 1] < height)
    return uv, (depth > 0) & inside


def pixel_errors(points_w: ArrayLike, truth_w: ArrayLike, camera: PinholeCamera) -> FloatArray:
    """Pixel distance between the projections of points and of their true positions, shape
    (...,); NaN where either projection is behind the camera or outside the image.

    Args:
        points_w: World points (..., 3), m.
        truth_w: Their true positions (..., 3), m.
        camera: The camera.
    """
    uv, visible = project_points(points_w, camera)
    uv_truth, visible_truth = project_points(truth_w, camera)
    errors = np.linalg.norm(uv - uv_truth, axis=-1)
    return np.where(visible & visible_truth, errors, np.nan)


def ape_px(sequence: Sequence, ground_truth: Sequence | None = None) -> tuple[float, int]:
    """The average pixel error of the 5 fingertips (px) and the number of tips compared.

    Each tip of each frame is compared where both projections are in front of the camera and
    inside the image; the mean is over those (NaN when there are none). The camera is the
    sequence's, else the ground truth's.

    Args:
        sequence: The evaluated sequence.
        ground_truth: Its truth (see `resolve_ground_truth`); the sequence's ``gt_*`` if None.

    Raises:
        SequenceError: No ground truth or no camera.
    """
    truth = resolve_ground_truth(sequence, ground_truth)
    camera = sequence_camera(sequence, truth)
    per_frame, tips = _ape_per_frame(pixel_errors(_tips(sequence), _tips(truth), camera))
    return _ape_mean(per_frame, tips), int(tips.sum())


def _ape_per_frame(errors: FloatArray) -> tuple[FloatArray, IntArray]:
    """Per frame the mean over the compared tips (NaN where none) and their number, from the
    `pixel_errors` (T, 5) of the tips."""
    tips = np.isfinite(errors).sum(axis=1)
    mean = np.divide(
        np.nansum(errors, axis=1), tips, out=np.full(len(tips), np.nan), where=tips > 0
    )
    return mean, tips


def _ape_mean(per_frame: FloatArray, tips: IntArray) -> float:
    """The mean over all compared tips of all frames (NaN when none)."""
    count = int(tips.sum())
    return float(np.sum(per_frame[tips > 0] * tips[tips > 0])) / count if count else math.nan


def _tips(sequence: Sequence) -> FloatArray:
    return fingertip_positions(sequence.object, _poses(sequence), sequence.hand_scale)


def fingertip_error(sequence: Sequence) -> FloatArray:
    """3-D distance of each fingertip from its ground-truth position (m), shape (T, 5).

    The pose fields are placed on a hand of `Sequence.hand_scale` and the ground truth on one of
    `Sequence.gt_hand_scale`, so a tracker's wrong hand size counts as error.

    Raises:
        SequenceError: The sequence has no ground truth.
    """
    truth = ground_truth_of(sequence)
    return np.linalg.norm(_tips(sequence) - _tips(truth), axis=-1)


def object_errors(sequence: Sequence, truth: Sequence) -> tuple[FloatArray, FloatArray]:
    """Object pose errors per frame: the distance of the body origins (T,), m, and the angle of
    the rotation between the orientations (T,), rad in [0, π]."""
    position = np.linalg.norm(np.asarray(sequence.obj_pos) - np.asarray(truth.obj_pos), axis=-1)
    return position, quat_angle(sequence.obj_quat, truth.obj_quat)


def mask_iou(a: NDArray[np.bool_], b: NDArray[np.bool_]) -> float:
    """Intersection over union of two masks of the same shape; NaN when both are empty."""
    union = int(np.count_nonzero(a | b))
    return int(np.count_nonzero(a & b)) / union if union else math.nan


def object_iou(
    sequence: Sequence, ground_truth: Sequence | None = None, scale: float = 1.0
) -> FloatArray:
    """IoU per frame of the object's visible silhouettes, shape (T,); NaN where both are empty.

    Both motions are rendered through the sequence's camera (else the ground truth's), each on a
    hand of its own size, without the table; a pixel belongs to the silhouette where the
    object's visual mesh is the nearest surface, so the hand occludes it. Needs an offscreen
    OpenGL context (``MUJOCO_GL=egl``).

    Args:
        sequence: The evaluated sequence.
        ground_truth: Its truth (see `resolve_ground_truth`); the sequence's ``gt_*`` if None.
        scale: Mask size relative to the camera's image (0 < scale ≤ 1).

    Raises:
        SequenceError: No ground truth or no camera.
        RenderError: No offscreen OpenGL context.
    """
    truth = resolve_ground_truth(sequence, ground_truth)
    return _object_iou(sequence, truth, sequence_camera(sequence, truth), scale)


def _object_iou(
    sequence: Sequence, truth: Sequence, camera: PinholeCamera, scale: float
) -> FloatArray:
    return _object_ious([sequence], truth, camera, scale)[0]


def _object_ious(
    motions: list[Sequence], truth: Sequence, camera: PinholeCamera, scale: float
) -> list[FloatArray]:
    """`object_iou` of several motions against one truth, rendering each truth frame once."""
    from hoic.render.offscreen import SceneRenderer, scene_with_camera

    scenes: dict[float, Scene] = {}  # one scene per hand size; each motion poses it in turn
    for motion in (truth, *motions):
        if motion.hand_scale not in scenes:
            config = SceneConfig(hand=HandConfig(scale=motion.hand_scale), table_height=None)
            scenes[motion.hand_scale] = scene_with_camera(
                motion.object, camera.K, camera.T_cw, camera.image_size, config
            )
    poses = [_motion_qpos(scenes[m.hand_scale], _poses(m)) for m in (truth, *motions)]
    ious = [np.empty(truth.num_frames) for _ in motions]
    with contextlib.ExitStack() as stack:
        renderers = {
            key: stack.enter_context(SceneRenderer(scene, scale=scale))
            for key, scene in scenes.items()
        }

        def silhouette(motion: Sequence, hand: FloatArray, obj: FloatArray) -> NDArray[np.bool_]:
            scene = scenes[motion.hand_scale]
            scene.data.qpos[scene.index.hand_qpos] = hand
            scene.data.qpos[scene.index.object_qpos] = obj
            mujoco.mj_kinematics(scene.model, scene.data)
            return renderers[motion.hand_scale].geom_mask(scene.index.object_visual_geom)

        for t in range(truth.num_frames):
            truth_mask = silhouette(truth, poses[0][0][t], poses[0][1][t])
            for k, motion in enumerate(motions):
                hand, obj = poses[k + 1]
                ious[k][t] = mask_iou(silhouette(motion, hand[t], obj[t]), truth_mask)
    return ious


def physics_audit(sequence: Sequence, config: AuditConfig | None = None) -> MotionAudit:
    """The physics audit of the sequence's pose fields (`hoic.physics.audit.audit_sequence`
    without its ground-truth audit)."""
    return audit_sequence(dataclasses.replace(sequence, gt={}), config).input


def physics_metrics(sequence: Sequence, config: AuditConfig | None = None) -> dict[str, float]:
    """The physics metrics of any sequence: ``phys_ratio`` (%, the paper's criterion),
    ``penetration_mm`` (mean over frames), ``hand_accel`` and ``object_accel`` (m/s²)."""
    return _physics_summary(physics_audit(sequence, config))


def _physics_summary(audit: MotionAudit) -> dict[str, float]:
    summary = audit.summary
    return {
        "phys_ratio": summary.phys_ratio,
        "penetration_mm": summary.penetration_mm_mean,
        "hand_accel": summary.hand_accel,
        "object_accel": summary.object_accel,
    }


def evaluate_sequence(
    sequence: Sequence, ground_truth: Sequence | None = None, config: MetricsConfig | None = None
) -> SequenceEvaluation:
    """Computes every metric of a sequence, per frame and as a summary (one computation).

    Args:
        sequence: The evaluated sequence (a tracker's input or a refinement).
        ground_truth: Its truth, a sequence whose pose fields are the truth (e.g.
            `ground_truth_of(input_sequence)` for a refinement); the sequence's own ``gt_*``
            fields when None. The metrics against the truth are NaN without either.
        config: Settings; `MetricsConfig()` when None.

    Raises:
        SequenceError: `ground_truth` does not match the sequence (see `resolve_ground_truth`).
        RenderError: `config.render_iou` is set and there is no offscreen OpenGL context.
    """
    config = config or MetricsConfig()
    truth = None
    if ground_truth is not None or all(name in sequence.gt for name in POSE_FIELDS):
        truth = resolve_ground_truth(sequence, ground_truth)
    return _evaluate(sequence, truth, config, None)


def evaluate_sequences(
    sequences: Mapping[str, Sequence],
    ground_truth: Sequence,
    config: MetricsConfig | None = None,
) -> dict[str, SequenceEvaluation]:
    """`evaluate_sequence` of several motions against one truth (a refinement and its
    baselines): the same numbers, with each frame of the truth's silhouette rendered once.

    Args:
        sequences: The evaluated sequences by name.
        ground_truth: Their truth (e.g. `ground_truth_of(input_sequence)`).
        config: Settings; `MetricsConfig()` when None.

    Raises:
        SequenceError: `ground_truth` does not match a sequence (see `resolve_ground_truth`).
        RenderError: `config.render_iou` is set and there is no offscreen OpenGL context.
    """
    config = config or MetricsConfig()
    truths = {name: resolve_ground_truth(s, ground_truth) for name, s in sequences.items()}
    ious: dict[str, FloatArray] = {}
    if config.render_iou:
        groups: dict[bytes, tuple[PinholeCamera, list[str]]] = {}  # by camera
        for name, sequence in sequences.items():
            camera = _find_camera(sequence, ground_truth)
            if camera is not None:
                key = b"".join(
                    np.ascontiguousarray(a).tobytes() for a in dataclasses.astuple(camera)
                )
                groups.setdefault(key, (camera, []))[1].append(name)
        for camera, names in groups.values():
            motions = [sequences[name] for name in names]
            values = _object_ious(motions, ground_truth, camera, config.iou_scale)
            ious.update(zip(names, values, strict=True))
    return {
        name: _evaluate(sequence, truths[name], config, ious.get(name))
        for name, sequence in sequences.items()
    }


def _evaluate(
    sequence: Sequence,
    truth: Sequence | None,
    config: MetricsConfig,
    iou: FloatArray | None,
) -> SequenceEvaluation:
    """`evaluate_sequence` given the resolved truth and, when already rendered, the IoU."""
    num = sequence.num_frames
    rendered = iou
    tip_err, mpjpe, pos_err, rot_err, ape, iou = (np.full(num, np.nan) for _ in range(6))
    ape_tips = np.zeros(num, dtype=np.int64)
    if truth is not None:
        points = hand_points(sequence.object, _poses(sequence), sequence.hand_scale)
        truth_points = hand_points(truth.object, _poses(truth), truth.hand_scale)
        distances = 1000.0 * np.linalg.norm(points - truth_points, axis=-1)
        tip_err = distances[:, _FIRST_TIP:].mean(axis=1)
        mpjpe = distances.mean(axis=1)
        position, angle = object_errors(sequence, truth)
        pos_err, rot_err = 1000.0 * position, np.degrees(angle)
        camera = _find_camera(sequence, truth)
        if camera is not None:
            errors = pixel_errors(points[:, _FIRST_TIP:], truth_points[:, _FIRST_TIP:], camera)
            ape, ape_tips = _ape_per_frame(errors)
            if rendered is not None:
                iou = rendered
            elif config.render_iou:
                iou = _object_iou(sequence, truth, camera, config.iou_scale)
    audit = physics_audit(sequence, config.audit)
    frames = FrameMetrics(
        tip_err_mm=tip_err,
        mpjpe_mm=mpjpe,
        obj_pos_err_mm=pos_err,
        obj_rot_err_deg=rot_err,
        ape_px=ape,
        ape_tips=ape_tips,
        obj_iou=iou,
        penetration_mm=audit.penetration_mm,
        residual_force_n=np.linalg.norm(audit.residual_force_w, axis=1),
        num_contacts=audit.num_contacts,
        plausible=audit.plausible,
    )
    # every frame, the physics (and the accelerations) as the audit summarises them
    summary = {**_frame_summary(frames, np.ones(num, dtype=bool)), **_physics_summary(audit)}
    return SequenceEvaluation(frames, summary)


def sequence_metrics(
    sequence: Sequence, ground_truth: Sequence | None = None, config: MetricsConfig | None = None
) -> dict[str, float]:
    """The summary of `evaluate_sequence`: every key of `SEQUENCE_METRICS`, NaN where a metric does
    not apply (no ground truth; no camera for ``ape_px`` and ``obj_iou``; ``obj_iou`` when
    `MetricsConfig.render_iou` is off). `SequenceEvaluation.ape_tips` holds the number of
    fingertips the APE compared."""
    return evaluate_sequence(sequence, ground_truth, config).summary


def _finite_mean(values: FloatArray) -> float:
    finite = values[np.isfinite(values)]
    return float(finite.mean()) if finite.size else math.nan
