"""Evaluation metrics on tiny analytic cases: 3-D errors, the pinhole APE, the rendered object
IoU, the physics metrics and the summary of a sequence."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from hoic import constants as C
from hoic.assets.catalog import load_object
from hoic.data import Sequence, load_sequence
from hoic.data.bundled import bundled_sequences
from hoic.data.sequence import POSE_FIELDS
from hoic.errors import SequenceError
from hoic.evaluate.metric_records import SEQUENCE_METRICS
from hoic.evaluate.metrics import (
    MetricsConfig,
    PinholeCamera,
    ape_px,
    evaluate_sequence,
    fingertip_error,
    fingertip_positions,
    ground_truth_of,
    hand_points,
    mask_iou,
    object_iou,
    physics_metrics,
    pixel_errors,
    project_points,
    sequence_metrics,
)
from hoic.physics.audit import audit_sequence
from hoic.render.offscreen import SceneRenderer, scene_with_camera
from hoic.rotations import quat_from_axis_angle, quat_multiply, quat_to_matrix
from hoic.scene import build_scene

NO_IOU = MetricsConfig(render_iou=False)
GT_KEYS = ("tip_err_mm", "mpjpe_mm", "obj_pos_err_mm", "obj_rot_err_deg")
PHYSICS_KEYS = ("phys_ratio", "penetration_mm", "hand_accel", "object_accel")

# The default tracker camera: at (0, −0.55, 0.72) m looking along world +y, image up = world +z.
FX = 613.296
CAMERA_Y, CAMERA_Z = -0.55, 0.72
BOX_HALF = load_object("box").box_half_size  # (0.0165, 0.0265, 0.049) m


@pytest.fixture(scope="module")
def box_input() -> Sequence:
    """Three frames of a bundled box sequence (tracker input, ground truth and camera)."""
    return load_sequence(bundled_sequences("box")[0]).slice_frames(0, 3)


def _exact(sequence: Sequence) -> Sequence:
    """The sequence with its pose fields replaced by its ground truth (on the truth's hand)."""
    poses = {name: sequence.gt[name] for name in POSE_FIELDS}
    return dataclasses.replace(sequence, **poses, meta={"hand_scale": sequence.gt_hand_scale})


def _with_gt_poses(sequence: Sequence, **changes: np.ndarray) -> Sequence:
    """The exact sequence with some pose fields changed (its ground truth unchanged)."""
    return dataclasses.replace(_exact(sequence), **changes)


def _box_scene_sequence(
    obj_pos: np.ndarray, gt_obj_pos: np.ndarray, gt_hand_root_pos: np.ndarray | None = None
) -> Sequence:
    """A box sequence with the default camera and the objects upright at `obj_pos` and
    `gt_obj_pos` (T, 3); the hand is out of view, the true one unless `gt_hand_root_pos` is
    given."""
    scene = build_scene("box")
    num = len(obj_pos)
    far = np.tile([1.5, 1.5, 1.5], (num, 1))
    identity = np.tile([1.0, 0.0, 0.0, 0.0], (num, 1))
    poses = {
        "hand_root_pos": far,
        "hand_root_quat": identity,
        "hand_joints": np.zeros((num, C.NUM_FINGER_JOINTS)),
        "obj_quat": identity,
    }
    gt_root = far if gt_hand_root_pos is None else gt_hand_root_pos
    gt = {**poses, "hand_root_pos": gt_root, "obj_pos": gt_obj_pos}
    return Sequence(
        fps=30.0,
        object="box",
        **poses,
        obj_pos=obj_pos,
        gt=gt,
        camera_K=scene.camera_K,
        camera_T_cw=scene.camera_T_cw,
        image_size=scene.image_size,
    )


# --- 3-D errors ---------------------------------------------------------------------------------


def test_hand_points_start_at_the_root_and_end_with_the_fingertips(box_input):
    poses = {name: getattr(box_input, name) for name in POSE_FIELDS}
    points = hand_points("box", poses, 1.0)
    assert points.shape == (3, 21, 3)
    np.testing.assert_allclose(points[:, 0], box_input.hand_root_pos, atol=1e-12)  # the palm
    np.testing.assert_array_equal(points[:, 16:], fingertip_positions("box", poses, 1.0))


def test_hand_points_scale_about_the_root(box_input):
    poses = {name: getattr(box_input, name) for name in POSE_FIELDS}
    root = box_input.hand_root_pos[:, None]
    small, large = hand_points("box", poses, 1.0), hand_points("box", poses, 1.1)
    np.testing.assert_allclose(large - root, 1.1 * (small - root), atol=1e-12)


def test_poses_equal_to_the_ground_truth_have_no_error(box_input):
    summary = sequence_metrics(_exact(box_input), config=NO_IOU)
    assert list(summary) == list(SEQUENCE_METRICS)
    for key in (*GT_KEYS, "ape_px"):
        assert summary[key] == pytest.approx(0.0, abs=1e-9), key
    assert math.isnan(summary["obj_iou"])  # not rendered
    assert all(math.isfinite(summary[key]) for key in PHYSICS_KEYS)


def test_a_hand_translation_moves_every_point_by_its_length(box_input):
    shifted = box_input.gt["hand_root_pos"] + [0.003, 0.004, 0.0]  # 5 mm
    evaluation = evaluate_sequence(_with_gt_poses(box_input, hand_root_pos=shifted), config=NO_IOU)
    np.testing.assert_allclose(evaluation.frames.tip_err_mm, 5.0, atol=1e-9)
    assert evaluation.summary["tip_err_mm"] == pytest.approx(5.0)
    assert evaluation.summary["mpjpe_mm"] == pytest.approx(5.0)
    assert evaluation.summary["obj_pos_err_mm"] == pytest.approx(0.0, abs=1e-12)


def test_a_larger_hand_counts_as_fingertip_error(box_input):
    """Same poses on a hand 10 % larger: each tip is off by 10 % of its distance from the root."""
    exact = _exact(box_input)
    larger = dataclasses.replace(exact, meta={"hand_scale": 1.1, "gt_hand_scale": 1.0})
    poses = {name: getattr(exact, name) for name in POSE_FIELDS}
    tips = fingertip_positions("box", poses, 1.0)
    expected = 0.1 * np.linalg.norm(tips - exact.hand_root_pos[:, None], axis=-1)
    np.testing.assert_allclose(fingertip_error(larger), expected, atol=1e-12)


def test_an_object_translation_of_10_mm(box_input):
    shifted = box_input.gt["obj_pos"] + [0.006, 0.0, -0.008]
    summary = sequence_metrics(_with_gt_poses(box_input, obj_pos=shifted), config=NO_IOU)
    assert summary["obj_pos_err_mm"] == pytest.approx(10.0)
    assert summary["obj_rot_err_deg"] == pytest.approx(0.0, abs=1e-6)
    assert summary["tip_err_mm"] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize(("angle_deg", "expected_deg"), [(30.0, 30.0), (200.0, 160.0)])
def test_an_object_rotation_gives_its_geodesic_angle(box_input, angle_deg, expected_deg):
    turn = quat_from_axis_angle(np.array([1.0, 2.0, 2.0]) / 3.0, math.radians(angle_deg))
    turned = quat_multiply(box_input.gt["obj_quat"], turn)
    summary = sequence_metrics(_with_gt_poses(box_input, obj_quat=turned), config=NO_IOU)
    assert summary["obj_rot_err_deg"] == pytest.approx(expected_deg, abs=1e-6)
    assert summary["obj_pos_err_mm"] == 0.0


# --- APE ----------------------------------------------------------------------------------------

# Camera frame = world frame; fx = 500, fy = 400, principal point (320, 240), 640 × 480 image.
PINHOLE = PinholeCamera(
    K=np.array([[500.0, 0.0, 320.0], [0.0, 400.0, 240.0], [0.0, 0.0, 1.0]]),
    T_cw=np.eye(4),
    image_size=np.array([640, 480]),
)


def test_pinhole_projection_by_hand():
    uv, visible = project_points([[0.1, 0.05, 2.0]], PINHOLE)
    np.testing.assert_allclose(uv, [[500 * 0.05 + 320, 400 * 0.025 + 240]])  # (345, 250)
    assert visible.all()


def test_pixel_error_of_a_known_offset_at_a_known_depth():
    # 20 mm along x and 10 mm along y at 2 m depth: 500·0.01 = 5 px and 400·0.005 = 2 px.
    errors = pixel_errors([[0.1, 0.05, 2.0]], [[0.12, 0.06, 2.0]], PINHOLE)
    np.testing.assert_allclose(errors, [math.hypot(5.0, 2.0)])


def test_points_behind_the_camera_or_outside_the_image_are_not_compared():
    points = [[0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [0.0, 0.0, 1.0], [0.7, 0.0, 1.0]]
    truth = [[0.01, 0.0, 1.0], [0.01, 0.0, -1.0], [0.0, 0.0, -1.0], [0.0, 0.0, 1.0]]
    errors = pixel_errors(points, truth, PINHOLE)  # the 4th is at u = 670 > 640
    assert errors[0] == pytest.approx(5.0) and np.isnan(errors[1:]).all()


def test_ape_counts_only_the_tips_seen_in_both_projections(box_input):
    """Frame 1 puts both hands behind the camera, frame 2 the evaluated hand out of the image:
    only frame 0's five tips are compared, and the APE is frame 0's alone."""
    truth_root = box_input.gt["hand_root_pos"].copy()
    truth_root[1, 1] = -1.0  # behind the camera at y = −0.55
    root = truth_root + np.array([0.004, 0.0, 0.0])
    root[2, 0] = 1.0  # u ≈ 314 + 613 · 1 / 0.55 ≫ 640
    sequence = dataclasses.replace(
        box_input,
        hand_root_pos=root,
        gt={**box_input.gt, "hand_root_pos": truth_root},
    )
    value, count = ape_px(sequence)
    assert count == 5
    assert value == pytest.approx(ape_px(sequence.slice_frames(0, 2))[0])
    assert value > 0.0
    evaluation = evaluate_sequence(sequence, config=NO_IOU)
    assert evaluation.frames.ape_tips.tolist() == [5, 0, 0] and evaluation.ape_tips == 5
    assert evaluation.summary["ape_px"] == pytest.approx(value)
    assert np.isnan(evaluation.frames.ape_px[1:]).all()


# --- Ground truth and bad input -----------------------------------------------------------------


def test_missing_ground_truth_raises_naming_the_field(box_input):
    bare = dataclasses.replace(box_input, gt={})
    with pytest.raises(SequenceError, match="gt_hand_root_pos"):
        ape_px(bare)
    with pytest.raises(SequenceError, match="gt_hand_root_pos"):
        fingertip_error(bare)
    with pytest.raises(SequenceError, match="gt_hand_root_pos"):
        object_iou(bare)


def test_missing_camera_raises_naming_the_field(box_input):
    blind = dataclasses.replace(box_input, camera_K=None)
    with pytest.raises(SequenceError, match="camera_K"):
        ape_px(blind)
    summary = sequence_metrics(blind)  # no camera, so no rendering either
    assert math.isnan(summary["ape_px"]) and math.isnan(summary["obj_iou"])
    assert math.isfinite(summary["tip_err_mm"])


def test_without_ground_truth_only_the_physics_metrics_apply(box_input):
    summary = sequence_metrics(dataclasses.replace(box_input, gt={}))
    assert list(summary) == list(SEQUENCE_METRICS)
    assert all(math.isnan(summary[key]) for key in (*GT_KEYS, "ape_px", "obj_iou"))
    assert all(math.isfinite(summary[key]) for key in PHYSICS_KEYS)


def test_a_ground_truth_sequence_stands_in_for_missing_gt_fields(box_input):
    """A refined output carries no gt: the truth comes from the input file."""
    shifted = box_input.gt["obj_pos"] + [0.0, 0.01, 0.0]
    refined = dataclasses.replace(_exact(box_input), obj_pos=shifted, gt={}, camera_K=None)
    summary = sequence_metrics(refined, ground_truth_of(box_input), NO_IOU)
    assert summary["obj_pos_err_mm"] == pytest.approx(10.0)
    assert summary["tip_err_mm"] == pytest.approx(0.0, abs=1e-12)
    assert summary["ape_px"] == pytest.approx(0.0, abs=1e-9)  # the truth's camera


def test_a_mismatched_ground_truth_is_refused(box_input):
    truth = ground_truth_of(box_input)
    with pytest.raises(SequenceError, match="num_frames"):
        sequence_metrics(box_input.slice_frames(0, 2), truth, NO_IOU)
    with pytest.raises(SequenceError, match="ground_truth"):
        sequence_metrics(box_input, box_input, NO_IOU)  # its pose fields are the tracker's


def test_physics_metrics_are_the_audit_of_the_pose_fields(box_input):
    audit = audit_sequence(box_input).input.summary
    assert physics_metrics(box_input) == {
        "phys_ratio": audit.phys_ratio,
        "penetration_mm": audit.penetration_mm_mean,
        "hand_accel": audit.hand_accel,
        "object_accel": audit.object_accel,
    }
    frames = evaluate_sequence(box_input, config=NO_IOU).frames
    np.testing.assert_array_equal(
        frames.penetration_mm, audit_sequence(box_input).input.penetration_mm
    )


def test_a_camera_mujoco_cannot_render_is_refused(box_input):
    skewed = box_input.camera_K.copy()
    skewed[0, 1] = 2.0
    with pytest.raises(SequenceError, match="camera_K"):
        scene_with_camera("box", skewed, box_input.camera_T_cw, box_input.image_size)
    mirrored = box_input.camera_T_cw @ np.diag([-1.0, 1.0, 1.0, 1.0])
    with pytest.raises(SequenceError, match="camera_T_cw"):
        scene_with_camera("box", box_input.camera_K, mirrored, box_input.image_size)


# --- Object IoU (rendered) ----------------------------------------------------------------------


def test_mask_iou_by_hand():
    a = np.zeros((20, 20), dtype=bool)
    b = np.zeros((20, 20), dtype=bool)
    a[0:10, 0:10] = True
    b[0:10, 2:12] = True  # intersection 80, union 120
    assert mask_iou(a, b) == pytest.approx(2 / 3)
    assert mask_iou(a, a) == 1.0
    assert math.isnan(mask_iou(np.zeros_like(a), np.zeros_like(b)))


@pytest.mark.render
def test_identical_poses_give_an_iou_of_exactly_one(box_input):
    evaluation = evaluate_sequence(_exact(box_input))
    assert evaluation.frames.obj_iou.tolist() == [1.0, 1.0, 1.0]
    assert evaluation.summary["obj_iou"] == 1.0


@pytest.mark.render
@pytest.mark.parametrize("scale", [1.0, 0.5])
def test_a_10_mm_vertical_shift_gives_the_iou_of_two_shifted_rectangles(scale):
    """The box upright at the camera's height and in line with it shows only its front face: a
    rectangle 2·fx·h/d px high at depth d. Shifted up by 10 mm it moves fx·0.01/d px, so the IoU
    is (H − Δ)/(H + Δ)."""
    obj_pos = np.array([[0.0, 0.0, CAMERA_Z]] * 2)
    sequence = _box_scene_sequence(obj_pos + np.array([0.0, 0.0, 0.01]), obj_pos)
    depth = BOX_HALF[1] - CAMERA_Y
    height, shift = 2 * FX * BOX_HALF[2] / depth, FX * 0.01 / depth  # 114.8 and 11.7 px
    iou = object_iou(sequence, scale=scale)
    np.testing.assert_allclose(iou, (height - shift) / (height + shift), atol=0.015)
    summary = sequence_metrics(sequence, config=MetricsConfig(iou_scale=scale))
    assert summary["obj_pos_err_mm"] == pytest.approx(10.0)
    assert summary["obj_iou"] == pytest.approx(iou.mean())


@pytest.mark.render
def test_the_hand_occludes_the_object_and_the_table_does_not():
    """Frame 0: the true hand hides part of the box, the evaluated one is out of view. Frame 1:
    both boxes sit inside the table block, in view but under its top at 0.5 m (the table would
    hide them completely)."""
    obj_pos = np.array([[0.0, 0.0, CAMERA_Z], [0.0, 0.3, 0.45]])
    gt_root = np.array([[0.0, -0.1, CAMERA_Z], [1.5, 1.5, 1.5]])
    sequence = _box_scene_sequence(obj_pos, obj_pos, gt_hand_root_pos=gt_root)
    iou = object_iou(sequence)
    assert 0.0 < iou[0] < 0.95
    assert iou[1] == 1.0


@pytest.mark.render
def test_the_iou_is_rendered_through_the_sequence_camera(box_input):
    """A sequence camera turned to look away from the scene sees no object: no frame counts."""
    turned = box_input.camera_T_cw.copy()
    turned[:3, :3] = (
        quat_to_matrix(quat_from_axis_angle(np.array([0.0, 1.0, 0.0]), np.pi)) @ turned[:3, :3]
    )
    turned[:3, 3] = -turned[:3, :3] @ np.array([0.0, CAMERA_Y, CAMERA_Z])
    sequence = dataclasses.replace(_exact(box_input), camera_T_cw=turned)
    assert np.isnan(object_iou(sequence)).all()
    assert object_iou(_exact(box_input)).tolist() == [1.0, 1.0, 1.0]


@pytest.mark.render
def test_a_tilted_sequence_camera_renders_the_pinhole_projection():
    """A camera looking down 25° and turned 10° with other intrinsics: the rendered silhouette's
    bounding box matches the pinhole projection of the object's mesh."""
    tilt = quat_to_matrix(quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), math.radians(25.0)))
    turn = quat_to_matrix(quat_from_axis_angle(np.array([0.0, 1.0, 0.0]), math.radians(10.0)))
    rotation_cw = turn @ tilt @ np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
    centre = np.array([0.02, -0.45, 0.9])
    transform = np.eye(4)
    transform[:3, :3], transform[:3, 3] = rotation_cw, -rotation_cw @ centre
    camera = PinholeCamera(
        K=np.array([[520.0, 0.0, 300.0], [0.0, 540.0, 250.0], [0.0, 0.0, 1.0]]),
        T_cw=transform,
        image_size=np.array([600, 440]),
    )
    scene = scene_with_camera("banana", camera.K, camera.T_cw, camera.image_size)
    np.testing.assert_allclose(scene.camera_T_cw, transform, atol=1e-12)
    data, index = scene.data, scene.index
    data.qpos[index.hand_qpos[:3]] = [1.5, 1.5, 1.5]  # out of view
    mujoco.mj_kinematics(scene.model, data)
    with SceneRenderer(scene) as renderer:
        ids = renderer.segment()
    assert ids.shape == (440, 600)
    rows, cols = np.nonzero(ids == index.object_visual_geom)
    rotation = data.xmat[index.object_body].reshape(3, 3)
    vertices_w = scene.object.visual_vertices @ rotation.T + data.xpos[index.object_body]
    uv, visible = project_points(vertices_w, camera)
    assert visible.all()
    # Pixel centres sit at integer + 0.5 in OpenCV's continuous image coordinates.
    assert (
        abs(cols.min() + 0.5 - uv[:, 0].min()) < 1.5
        and abs(cols.max() + 0.5 - uv[:, 0].max()) < 1.5
    )
    assert (
        abs(rows.min() + 0.5 - uv[:, 1].min()) < 1.5
        and abs(rows.max() + 0.5 - uv[:, 1].max()) < 1.5
    )
