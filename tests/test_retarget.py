"""Bring your own tracker: layouts, inverse kinematics, object poses, files, import and export."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from hoic import constants as C
from hoic.cli import main
from hoic.data import load_sequence
from hoic.data.bundled import bundled_sequences
from hoic.errors import ConfigError, SequenceError
from hoic.evaluate.metrics import ground_truth_of
from hoic.retarget.files import Tracking, read_tracking, write_tracking
from hoic.retarget.ik import FingerFitter, IKConfig, ik_model
from hoic.retarget.importer import ImportConfig, export_tracking, import_tracking, resample
from hoic.retarget.layouts import (
    BUILTIN_LAYOUTS,
    MEDIAPIPE21,
    OPENXR26,
    TIPS6,
    KeypointLayout,
    load_layout,
)
from hoic.retarget.objects import pose_matrices, poses_from_matrices
from hoic.retarget.palm import fitted_runs, steady_palm
from hoic.retarget.points import hand_keypoints
from hoic.retarget.scale import estimate_hand_scale, handedness

FRAMES = 40


@pytest.fixture(scope="module")
def truth():
    clip = load_sequence(bundled_sequences("box")[0]).slice_frames(200, 200 + FRAMES)
    return ground_truth_of(clip)


def _tips(sequence) -> np.ndarray:
    return hand_keypoints(
        TIPS6,
        sequence.hand_scale,
        sequence.hand_root_pos,
        sequence.hand_root_quat,
        sequence.hand_joints,
    )[:, 1:]


def test_builtin_layouts_name_hand_points_and_user_layouts_load(tmp_path: Path) -> None:
    assert (MEDIAPIPE21.size, OPENXR26.size, TIPS6.size) == (21, 26, 6)
    assert BUILTIN_LAYOUTS["openpose21"] is MEDIAPIPE21 is BUILTIN_LAYOUTS["mano21"]
    assert MEDIAPIPE21.points[:5] == ("wrist", "thumb_cmc", "thumb_mcp", "thumb_ip", "thumb_tip")
    assert OPENXR26.points[:2] == ("palm_centre", "wrist")
    model = ik_model(1.0)
    assert all(model.site(site).id >= 0 for site in OPENXR26.sites)
    path = tmp_path / "glove.json"
    path.write_text(json.dumps({"name": "glove", "points": ["wrist", "index_tip"]}))
    assert load_layout(path) == KeypointLayout("glove", ("wrist", "index_tip"))
    path.write_text(json.dumps({"points": ["wrist", "index_nail"]}))
    with pytest.raises(ConfigError, match=r"\['index_nail'\] are not hand points"):
        load_layout(path)
    with pytest.raises(ConfigError, match="appear more than once"):
        KeypointLayout("twice", ("wrist", "wrist"))
    with pytest.raises(ConfigError, match="neither a built-in layout nor a file"):
        load_layout("mediapipe")


@pytest.mark.parametrize("layout", [MEDIAPIPE21, OPENXR26, TIPS6], ids=lambda x: x.name)
def test_exact_keypoints_give_back_the_hand(truth, layout: KeypointLayout) -> None:
    tracking = export_tracking(truth, layout)
    scale = truth.hand_scale if layout is TIPS6 else None  # the tips have no bones
    result = import_tracking(tracking, layout, "box", ImportConfig(hand_scale=scale))
    refit = result.sequence
    assert refit.hand_scale == pytest.approx(truth.hand_scale, abs=1e-6)
    tips = np.linalg.norm(_tips(refit) - _tips(truth), axis=-1)
    assert tips.mean() < 1e-4 and result.report["fit_residual_mm"]["max"] < 0.1
    np.testing.assert_allclose(refit.obj_pos, truth.obj_pos, atol=1e-9)
    assert refit.valid.all() and refit.meta["source"]["layout"] == layout.name
    assert not result.report["smoothed"] and result.report["jitter_mm"] < 0.5
    if layout is not TIPS6:  # 21 and 26 points pin every joint
        np.testing.assert_allclose(refit.hand_joints, truth.hand_joints, atol=2e-3)


def test_noisy_and_missing_keypoints_are_fitted_and_lost_frames_marked(truth) -> None:
    tracking = export_tracking(truth, MEDIAPIPE21)
    rng = np.random.default_rng(1)
    points = tracking.keypoints + rng.normal(0.0, 0.005, tracking.keypoints.shape)
    points[rng.random(points.shape[:2]) < 0.1] = np.nan  # points dropped here and there
    points[10:13] = np.nan  # a run of lost frames
    confidence = np.ones(points.shape[:2])
    confidence[:, 8] = 0.1  # the index tip is never trusted
    noisy = dataclasses.replace(tracking, keypoints=points, confidence=confidence)
    result = import_tracking(noisy, MEDIAPIPE21, "box")
    assert result.report["smoothed"] and result.report["jitter_mm"] > 3.0
    refit = result.sequence
    assert refit.valid[10:13].tolist() == [False] * 3 and refit.valid.sum() == FRAMES - 3
    assert (refit.extras["fit_residual"][10:13] == 0).all()
    assert 0.002 < refit.extras["fit_residual"][refit.valid].mean() < 0.01
    np.testing.assert_array_equal(refit.hand_joints[10:13], refit.hand_joints[[9, 9, 9]])
    error = np.linalg.norm(_tips(refit) - _tips(truth), axis=-1)[refit.valid]
    assert error[:, 1:].mean() < 0.01  # the four tips seen: within 1 cm of the truth
    assert abs(refit.hand_scale - truth.hand_scale) < 0.05


def _palm_error_deg(sequence, truth) -> np.ndarray:
    """Per frame, the angle (°) between a sequence's palm orientation and the truth's."""
    dots = np.abs(np.einsum("ij,ij->i", sequence.hand_root_quat, truth.hand_root_quat))
    return np.degrees(2.0 * np.arccos(np.clip(dots, 0.0, 1.0)))


def test_the_palm_of_noisy_keypoints_is_steadied_and_the_fingers_refitted() -> None:
    clip = load_sequence(bundled_sequences("box")[0]).slice_frames(200, 320)
    truth = ground_truth_of(clip)
    tracking = export_tracking(truth, MEDIAPIPE21)
    rng = np.random.default_rng(3)
    points = tracking.keypoints + rng.normal(0.0, 0.005, tracking.keypoints.shape)
    noisy = dataclasses.replace(tracking, keypoints=points)
    plain = import_tracking(noisy, MEDIAPIPE21, "box", ImportConfig(palm_window=1))
    steady = import_tracking(noisy, MEDIAPIPE21, "box")
    assert steady.report["palm_smoothed"] and not plain.report["palm_smoothed"]
    a, b = plain.sequence, steady.sequence
    np.testing.assert_array_equal(a.hand_root_pos, b.hand_root_pos)  # the position is kept
    assert _palm_error_deg(b, truth).mean() < 0.8 * _palm_error_deg(a, truth).mean()
    # the fingers follow the steadier palm: the tips stay as close to the truth ...
    tips_a = np.linalg.norm(_tips(a) - _tips(truth), axis=-1).mean()
    tips_b = np.linalg.norm(_tips(b) - _tips(truth), axis=-1).mean()
    assert tips_b < tips_a + 2e-4
    # ... where the palm turned alone, without the refit, would move them away
    turned = dataclasses.replace(a, hand_root_quat=b.hand_root_quat)
    tips_turned = np.linalg.norm(_tips(turned) - _tips(truth), axis=-1).mean()
    assert tips_b < tips_turned - 2e-4


def test_fingers_are_fitted_with_the_palm_given(truth) -> None:
    t = 5
    keypoints = export_tracking(truth, MEDIAPIPE21).keypoints[t]
    keypoints[3] = np.nan  # a missing point
    config = IKConfig(refit_iterations=10)
    fitter = FingerFitter(MEDIAPIPE21, truth.hand_scale, config)
    start = np.clip(truth.hand_joints[t] + 0.05, C.JOINT_LOWER, C.JOINT_UPPER)
    fit = fitter.fit(keypoints, truth.hand_root_pos[t], truth.hand_root_quat[t], start)
    np.testing.assert_allclose(fit.qpos[:3], truth.hand_root_pos[t])
    np.testing.assert_allclose(fit.qpos[7:], truth.hand_joints[t], atol=5e-3)
    assert fit.residual < 1e-4 and 1 < fit.iterations <= 10
    few = np.full_like(keypoints, np.nan)
    few[:2] = keypoints[:2]
    lost = fitter.fit(few, truth.hand_root_pos[t], truth.hand_root_quat[t], start)
    assert np.isnan(lost.residual) and lost.iterations == 0
    np.testing.assert_array_equal(lost.qpos[7:], start)


def test_the_palm_is_smoothed_within_runs_of_fitted_frames() -> None:
    angles = np.linspace(0.0, 1.0, 30)
    quats = np.stack([np.cos(angles / 2), np.sin(angles / 2), 0 * angles, 0 * angles], axis=1)
    jittered = quats.copy()
    jittered[::2, 1] += 0.01  # a turn to and fro about the axis, frame by frame
    jittered[1::2, 1] -= 0.01
    jittered /= np.linalg.norm(jittered, axis=1, keepdims=True)
    fitted = np.ones(30, dtype=bool)
    fitted[12] = False
    assert fitted_runs(fitted) == [(0, 12), (13, 30)]
    out = steady_palm(jittered, fitted, 7)
    np.testing.assert_array_equal(out[12], jittered[12])  # not fitted: kept
    assert np.abs(out - quats).mean() < 0.5 * np.abs(jittered - quats).mean()
    np.testing.assert_allclose(steady_palm(quats, fitted, 7), quats, atol=1e-12)  # steady turn
    short = np.zeros(30, dtype=bool)
    short[3:8] = True  # shorter than the window: as it is
    np.testing.assert_array_equal(steady_palm(jittered, short, 7), jittered)
    with pytest.raises(ConfigError, match="palm_window = 4"):
        ImportConfig(palm_window=4)


def test_hand_scale_from_bone_lengths_and_millimetres_detected(truth) -> None:
    unit = ik_model(1.0)
    points = hand_keypoints(
        MEDIAPIPE21, 1.1, truth.hand_root_pos, truth.hand_root_quat, truth.hand_joints
    )
    assert estimate_hand_scale(points, MEDIAPIPE21, unit) == pytest.approx(1.1, rel=1e-6)
    assert estimate_hand_scale(points[:, :1], KeypointLayout("w", ("wrist",)), unit) is None
    with pytest.raises(SequenceError, match="look like millimetres"):
        estimate_hand_scale(1000 * points, MEDIAPIPE21, unit)
    tracking = export_tracking(truth, MEDIAPIPE21, units="mm")
    with pytest.raises(SequenceError, match="look like millimetres"):
        import_tracking(tracking, MEDIAPIPE21, "box")
    imported = import_tracking(tracking, MEDIAPIPE21, "box", ImportConfig(units="mm"))
    assert imported.sequence.hand_scale == pytest.approx(truth.hand_scale, abs=1e-6)


def test_a_left_hand_is_refused_or_mirrored(truth) -> None:
    tracking = export_tracking(truth, OPENXR26)
    flip = np.diag([-1.0, 1.0, 1.0, 1.0])
    left = Tracking(
        tracking.times,
        tracking.keypoints * np.array([-1.0, 1.0, 1.0]),
        None,
        flip @ tracking.object_matrix @ flip,
    )
    assert handedness(tracking.keypoints, OPENXR26) == -1.0
    assert handedness(left.keypoints, OPENXR26) == 1.0
    with pytest.raises(SequenceError, match="left hand"):
        import_tracking(left, OPENXR26, "box")
    mirrored = import_tracking(left, OPENXR26, "box", ImportConfig(mirror=True)).sequence
    assert mirrored.meta["source"]["mirrored"]
    np.testing.assert_allclose(mirrored.hand_joints, truth.hand_joints, atol=2e-3)
    np.testing.assert_allclose(mirrored.obj_pos, truth.obj_pos, atol=1e-9)


def test_bad_keypoints_and_poses_are_refused_by_name(truth) -> None:
    tracking = export_tracking(truth, MEDIAPIPE21)
    with pytest.raises(SequenceError, match=r"21 points per frame.*openxr26 has 26"):
        import_tracking(tracking, OPENXR26, "box")
    in_mm = tracking.object_matrix.copy()
    in_mm[:, :3, 3] *= 1000.0  # object poses in mm beside keypoints in m
    mixed = dataclasses.replace(tracking, object_matrix=in_mm)
    with pytest.raises(SequenceError, match=r"object poses: lie .* m from the hand"):
        import_tracking(mixed, MEDIAPIPE21, "box")
    fixed = import_tracking(mixed, MEDIAPIPE21, "box", ImportConfig(object_units="mm"))
    np.testing.assert_allclose(fixed.sequence.obj_pos, truth.obj_pos, atol=1e-9)
    matrices = tracking.object_matrix.copy()
    matrices[7, :3, :3] *= 1.01
    with pytest.raises(SequenceError, match=r"object_matrix\[7\]: is not a rigid transform"):
        poses_from_matrices(matrices)
    with pytest.raises(SequenceError, match=r"quat_order.*'zyxw'"):
        pose_matrices(truth.obj_pos, truth.obj_quat, "zyxw")
    quats = np.array(truth.obj_quat)
    quats[2] = 0.0
    with pytest.raises(SequenceError, match=r"object_quat\[2\]: is a zero quaternion"):
        pose_matrices(truth.obj_pos, quats, "wxyz")


@pytest.mark.parametrize("suffix", [".npz", ".json", ".csv"])
def test_files_round_trip_and_timestamps_must_increase(truth, tmp_path: Path, suffix: str):
    tracking = export_tracking(truth, MEDIAPIPE21)
    points = tracking.keypoints.copy()
    points[3, 4] = np.nan
    tracking = dataclasses.replace(tracking, keypoints=points)
    path = write_tracking(tmp_path / f"track{suffix}", tracking, "xyzw")
    back = read_tracking(path, "xyzw")
    np.testing.assert_allclose(back.keypoints, tracking.keypoints, atol=1e-12)
    np.testing.assert_allclose(back.object_matrix, tracking.object_matrix, atol=1e-9)
    np.testing.assert_allclose(back.times, tracking.times)
    # the file names its order (a csv by its columns): reading needs none, a wrong one is refused
    np.testing.assert_allclose(read_tracking(path).object_matrix, back.object_matrix)
    if suffix != ".csv":
        with pytest.raises(SequenceError, match=r"quat_order: is 'xyzw' in the file, but 'wxyz'"):
            read_tracking(path, "wxyz")
        unnamed = tmp_path / f"unnamed{suffix}"
        if suffix == ".npz":
            with np.load(path) as archive:
                np.savez(unnamed, **{k: archive[k] for k in archive.files if k != "quat_order"})
        else:
            payload = json.loads(path.read_text())
            del payload["quat_order"]
            unnamed.write_text(json.dumps(payload))
        with pytest.raises(SequenceError, match="no named order"):
            read_tracking(unnamed)
    broken = dataclasses.replace(tracking, times=tracking.times[[0, 1, 1, *range(3, FRAMES)]])
    path = write_tracking(tmp_path / f"broken{suffix}", broken, "xyzw")
    with pytest.raises(SequenceError, match=r"timestamps\[2\]: is 0.0333.* after 0.0333.*strictly"):
        read_tracking(path, "xyzw")
    times = np.where(np.arange(FRAMES) == 4, np.nan, tracking.times)
    lost = dataclasses.replace(tracking, times=times)
    path = write_tracking(tmp_path / f"lost{suffix}", lost, "xyzw")
    with pytest.raises(SequenceError, match=r"timestamps\[4\]: is nan"):
        read_tracking(path, "xyzw")


def test_resampling_and_camera_coordinates(truth) -> None:
    tracking = export_tracking(truth, MEDIAPIPE21)
    fast = dataclasses.replace(tracking, times=tracking.times / 2)  # 60 Hz
    slow = resample(fast, 30.0)
    assert slow.num_frames == FRAMES // 2
    np.testing.assert_allclose(slow.keypoints, tracking.keypoints[::2], atol=1e-12)
    angle = 0.4
    c, s = np.cos(angle), np.sin(angle)
    camera_to_world = np.array([[c, -s, 0, 0.1], [s, c, 0, -0.2], [0, 0, 1, 0.5], [0, 0, 0, 1]])
    world_to_camera = np.linalg.inv(camera_to_world)
    in_camera = Tracking(
        tracking.times,
        np.einsum("ij,tkj->tki", world_to_camera[:3, :3], tracking.keypoints)
        + world_to_camera[:3, 3],
        None,
        world_to_camera @ tracking.object_matrix,
        camera_to_world,
    )
    a = import_tracking(tracking, MEDIAPIPE21, "box").sequence
    b = import_tracking(in_camera, MEDIAPIPE21, "box").sequence
    np.testing.assert_allclose(b.hand_root_pos, a.hand_root_pos, atol=1e-6)
    np.testing.assert_allclose(b.obj_pos, a.obj_pos, atol=1e-9)


def test_cli_import_and_export_round_trip_within_a_millimetre(
    truth, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from hoic.data import save_sequence

    refined = dataclasses.replace(truth, gt={}, camera_K=None, camera_T_cw=None, image_size=None)
    source = save_sequence(refined, tmp_path / "refined.npz")
    exported = tmp_path / "keypoints.csv"
    export = ["data", "export", str(source), "--layout", "mediapipe21", "--out", str(exported)]
    assert main(export) == 0
    out, report = tmp_path / "imported.npz", tmp_path / "report.json"
    args = ["data", "import", str(exported), "--layout", "mediapipe21", "--object", "box"]
    assert main([*args, "--out", str(out), "--report", str(report)]) == 0
    back = load_sequence(out)
    assert np.linalg.norm(_tips(back) - _tips(truth), axis=-1).max() < 1e-3
    assert json.loads(report.read_text())["frames"] == FRAMES
    assert main([*args, "--out", str(out)]) == 2  # an existing file is kept
    assert "exists and is not an output" in capsys.readouterr().err
    bad = tmp_path / "bad.npz"
    wrong = ["data", "import", str(exported), "--layout", "openxr26", "--object", "box"]
    assert main([*wrong, "--out", str(bad)]) == 2
    assert "layout openxr26 has 26" in capsys.readouterr().err and not bad.exists()


def test_keypoints_experiment_reports_every_layout_and_noise_level(tmp_path: Path) -> None:
    from hoic.experiments.keypoints import KeypointsConfig, _within, run_keypoints

    config = KeypointsConfig(
        objects=("box",), sigmas_mm=(0.0, 5.0), refine=False, frames=30, layouts=("tips6",)
    )
    payload = run_keypoints(config, tmp_path)
    exact, noisy = payload["accuracy"]["tips6 σ=0"]["box"], payload["accuracy"]["tips6 σ=5"]["box"]
    assert exact["tip_err_mm"] < 2.0 < noisy["tip_err_mm"]
    assert payload["native"]["box"]["tip_err_mm"] > 1.0  # the tracker's own noise
    assert "| tips6 σ=5 |" in (tmp_path / "keypoints.md").read_text()
    table = {"native": {"box": {"tip_err_mm": 6.0, "obj_iou": 0.6, "resets": 2.0}}}
    table["imported"] = {"box": {"tip_err_mm": 6.7, "obj_iou": 0.7, "resets": 2.9}}
    checks = _within(table)["box"]
    assert not checks["tip_err_mm"] and checks["obj_iou"] and checks["resets"]
    assert not checks["phys_ratio"]  # missing on both sides: not shown to hold


def test_synthetic_tracker_keeps_the_objects_pose_in_the_hand_and_moves_it_with_the_true_hand(
    truth,
) -> None:
    from hoic.experiments.keypoints import object_on_true_hand
    from hoic.rotations import quat_angle, quat_conjugate, quat_multiply, quat_to_matrix

    tracker = load_sequence(bundled_sequences("box")[0]).slice_frames(200, 200 + FRAMES)

    def in_hand(root_pos, root_quat, obj_pos, obj_quat):
        rotation = quat_to_matrix(root_quat)
        position = np.einsum("tji,tj->ti", rotation, obj_pos - root_pos)
        return position, quat_multiply(quat_conjugate(root_quat), obj_quat)

    pos, quat = object_on_true_hand(tracker, truth)
    want = in_hand(tracker.hand_root_pos, tracker.hand_root_quat, tracker.obj_pos, tracker.obj_quat)
    got = in_hand(truth.hand_root_pos, truth.hand_root_quat, pos, quat)
    np.testing.assert_allclose(got[0], want[0], atol=1e-12)
    assert np.degrees(quat_angle(got[1], want[1])).max() < 1e-6
    # the tracker's root errors move the object with the true hand, not as the tracker put it
    root_error = np.linalg.norm(tracker.hand_root_pos - truth.hand_root_pos, axis=1)
    assert root_error.mean() > 1e-3 and np.abs(pos - tracker.obj_pos).max() > 1e-3
    same = object_on_true_hand(tracker, tracker)
    np.testing.assert_allclose(same[0], tracker.obj_pos, atol=1e-12)


def test_keypoints_experiment_compares_the_mean_of_independent_noise_draws(tmp_path: Path) -> None:
    from hoic.experiments.keypoints import KeypointsConfig, run_keypoints

    config = KeypointsConfig(
        objects=("box",),
        layouts=("tips6",),
        sigmas_mm=(5.0,),
        refine_layout="tips6",
        refine_draws=2,
        frames=30,
        workers=1,
    )
    payload = run_keypoints(config, tmp_path)
    first, second = (
        load_sequence(next((tmp_path / "imported" / "tips6_sigma5mm" / f"draw{d}").glob("*.npz")))
        for d in range(2)
    )
    assert not np.allclose(first.hand_joints, second.hand_joints)  # independent noise
    draws = [draw["box"] for draw in payload["table2_imported_draws"]]
    imported = payload["table2"]["imported"]["box"]
    assert imported["tip_err_mm"] == pytest.approx(np.mean([d["tip_err_mm"] for d in draws]))
    assert set(payload["within_10_percent"]["box"]) == {
        "tip_err_mm",
        "obj_iou",
        "phys_ratio",
        "penetration_mm",
        "resets",
    }
    assert "mean of 2 noise draws" in (tmp_path / "keypoints.md").read_text()
