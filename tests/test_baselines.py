"""The smoothing baseline: Savitzky–Golay smoothing of every pose channel (jitter removed, lines
and constant-rate turns kept), and fingertips pushed out of the object by opening their finger."""

from __future__ import annotations

import numpy as np
import pytest

from hoic import constants as C
from hoic.assets.catalog import load_object
from hoic.data import Sequence, load_sequence
from hoic.data.bundled import bundled_sequences
from hoic.errors import ConfigError
from hoic.evaluate.baselines import (
    FLEXION_JOINTS,
    SmoothingConfig,
    push_out_fingertips,
    smooth_and_push_out,
    smooth_poses,
)
from hoic.evaluate.metrics import fingertip_positions
from hoic.physics.penetration import object_sdf
from hoic.rotations import (
    quat_angle,
    quat_from_axis_angle,
    quat_from_rotvec,
    quat_multiply,
)
from hoic.scene import build_scene
from hoic.scene.build import home_state

FPS = 30.0
INDEX, MIDDLE = C.FINGERS.index("index"), C.FINGERS.index("middle")
LOWER, UPPER = np.array([C.HAND_JOINT_RANGES[name] for name in C.HAND_JOINTS]).T


def _joints(fraction: np.ndarray) -> np.ndarray:
    """Finger angles (T, 20) at `fraction` (T,) of the way through each joint's range."""
    return LOWER + fraction[:, None] * (UPPER - LOWER)


def _sequence(poses: dict[str, np.ndarray]) -> Sequence:
    return Sequence(fps=FPS, object="box", **poses)


def _clean_motion(num: int) -> dict[str, np.ndarray]:
    """A smooth motion 0.3 m above the box: circles, swinging fingers, turning orientations."""
    time = np.arange(num) / FPS
    phase = 2 * np.pi * 0.5 * time
    circle = np.stack([np.sin(phase), np.cos(phase), 0.5 * np.sin(2 * phase)], axis=1)
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    return {
        "hand_root_pos": np.array([-0.1, 0.0, 1.0]) + 0.05 * circle,
        "hand_root_quat": quat_from_axis_angle(axis, 0.6 * np.sin(phase)),
        "hand_joints": _joints(0.5 + 0.2 * np.sin(phase)),
        "obj_pos": np.array([0.0, 0.0, 0.7]) + 0.02 * circle,
        "obj_quat": quat_from_axis_angle(axis[::-1], 1.0 + 0.8 * np.cos(phase)),
    }


def _noisy(clean: dict[str, np.ndarray], seed: int) -> dict[str, np.ndarray]:
    """White noise of 2 mm, 0.01 rad (fingers) and 0.02 rad (rotations) per component."""
    rng = np.random.default_rng(seed)
    noisy = {name: value.copy() for name, value in clean.items()}
    for name, std in (("hand_root_pos", 0.002), ("obj_pos", 0.002), ("hand_joints", 0.01)):
        noisy[name] += rng.normal(scale=std, size=noisy[name].shape)
    for name in ("hand_root_quat", "obj_quat"):
        turn = quat_from_rotvec(rng.normal(scale=0.02, size=(len(noisy[name]), 3)))
        noisy[name] = quat_multiply(turn, noisy[name])
    return noisy


def _acceleration(x: np.ndarray) -> float:
    """Mean norm of the second difference times fps² (units/s²)."""
    return float(np.linalg.norm(np.diff(x, n=2, axis=0), axis=1).mean() * FPS**2)


def test_smoothing_brings_a_jittered_motion_closer_to_the_clean_one() -> None:
    clean = _clean_motion(150)
    noisy = _noisy(clean, seed=3)
    smoothed = smooth_poses(_sequence(noisy), SmoothingConfig())
    # A 9-frame parabola fit passes white noise with gain sqrt(59/231) = 0.51 at its centre.
    for name in ("hand_root_pos", "hand_joints", "obj_pos"):
        error_in = np.linalg.norm(noisy[name] - clean[name], axis=1).mean()
        error_out = np.linalg.norm(smoothed[name] - clean[name], axis=1).mean()
        assert error_out < 0.6 * error_in, name
        assert _acceleration(smoothed[name]) < 0.3 * _acceleration(noisy[name]), name
    for name in ("hand_root_quat", "obj_quat"):
        error_in = quat_angle(noisy[name], clean[name]).mean()
        error_out = quat_angle(smoothed[name], clean[name]).mean()
        assert error_out < 0.6 * error_in, name


def test_smoothing_keeps_constant_and_linear_motion() -> None:
    num = 40
    ramp = np.arange(num)[:, None] / FPS
    axis = np.array([0.0, 0.6, 0.8])
    poses = {
        "hand_root_pos": np.array([0.1, -0.2, 0.9]) + ramp * np.array([0.3, -0.1, 0.05]),
        # A constant-rate turn about a fixed axis: linear in each frame's tangent space.
        "hand_root_quat": quat_from_axis_angle(axis, 0.05 * np.arange(num)),
        "hand_joints": _joints(0.2 + 0.6 * ramp[:, 0] / ramp[-1, 0]),
        "obj_pos": np.tile([0.0, 0.0, 0.7], (num, 1)),
        "obj_quat": np.tile(quat_from_axis_angle(axis, 2.5), (num, 1)),
    }
    smoothed = smooth_poses(_sequence(poses), SmoothingConfig(window=9, order=2))
    for name, value in poses.items():
        np.testing.assert_allclose(smoothed[name], value, rtol=0, atol=1e-9, err_msg=name)


@pytest.mark.parametrize("num", [2, 3, 5])
def test_short_sequences_shrink_the_window(num: int) -> None:
    poses = _noisy(_clean_motion(num), seed=1)
    smoothed = smooth_poses(_sequence(poses), SmoothingConfig(window=9, order=2))
    for name, value in poses.items():
        if num == 2:  # no odd window longer than the order fits: unchanged
            np.testing.assert_array_equal(smoothed[name], value)
        elif num == 3:  # a parabola through 3 points is the identity
            np.testing.assert_allclose(smoothed[name], value, rtol=0, atol=1e-12)
    if num == 5:  # a parabola fitted to 5 noisy points is not
        assert not np.allclose(smoothed["hand_root_pos"], poses["hand_root_pos"])


def test_smoothed_quaternions_are_unit_continuous_and_keep_their_sign() -> None:
    clean = _clean_motion(120)
    noisy = _noisy(clean, seed=5)
    flips = np.random.default_rng(0).random(120) < 0.3  # the same rotations, random signs
    noisy["obj_quat"][flips] *= -1.0
    smoothed = smooth_poses(_sequence(noisy), SmoothingConfig())["obj_quat"]
    np.testing.assert_allclose(np.linalg.norm(smoothed, axis=1), 1.0, atol=1e-12)
    assert np.all(np.sum(smoothed * noisy["obj_quat"], axis=1) > 0.0)
    steps = quat_angle(smoothed[1:], smoothed[:-1])
    clean_steps = quat_angle(clean["obj_quat"][1:], clean["obj_quat"][:-1])
    assert steps.max() < clean_steps.max() + 0.02  # no jump (a flip would be a jump of ~π)
    error_in = quat_angle(noisy["obj_quat"], clean["obj_quat"]).mean()
    assert quat_angle(smoothed, clean["obj_quat"]).mean() < 0.6 * error_in


def _pose_with_index_in_box(depth: float) -> dict[str, np.ndarray]:
    """One frame: the home pose with the index curled and the middle slightly flexed, and the
    upright box placed so that the index tip lies `depth` below the middle of its top face."""
    scene = build_scene("box")
    home = home_state(scene)
    joints = np.zeros(C.NUM_FINGER_JOINTS)
    joints[FLEXION_JOINTS[INDEX]] = 0.6
    joints[FLEXION_JOINTS[MIDDLE]] = 0.15
    joints[C.HAND_JOINTS.index("index_abd")] = 0.1
    poses = {
        "hand_root_pos": home.hand_root_pos[None],
        "hand_root_quat": home.hand_root_quat[None],
        "hand_joints": joints[None],
        "obj_pos": np.zeros((1, 3)),
        "obj_quat": np.array([[1.0, 0.0, 0.0, 0.0]]),
    }
    tip = fingertip_positions("box", poses)[0, INDEX]
    half_height = load_object("box").box_half_size[2]
    poses["obj_pos"] = (tip - np.array([0.0, 0.0, half_height - depth]))[None]
    return poses


def _tip_distances(poses: dict[str, np.ndarray]) -> np.ndarray:
    """Signed distances (T, 5) of the fingertips to the upright box, m."""
    tips = fingertip_positions("box", poses)
    sdf = object_sdf(load_object("box"))
    return sdf((tips - poses["obj_pos"][:, None]).reshape(-1, 3)).reshape(-1, len(C.FINGERS))


def test_push_out_opens_only_the_penetrating_finger_just_enough() -> None:
    poses = _pose_with_index_in_box(depth=0.004)
    before = _tip_distances(poses)[0]
    assert before[INDEX] == pytest.approx(-0.004, abs=1e-9)  # the top face is nearest
    assert np.all(np.delete(before, INDEX) > 0.0)
    config = SmoothingConfig(bisection_steps=12)

    joints, counts = push_out_fingertips(build_scene("box"), poses, config)

    assert (counts.pushed, counts.unresolved) == (1, 0)
    original = poses["hand_joints"][0]
    moved = np.zeros(C.NUM_FINGER_JOINTS, dtype=bool)
    moved[FLEXION_JOINTS[INDEX]] = True
    np.testing.assert_array_equal(joints[0, ~moved], original[~moved])
    # Every flexion joint moved by the same blend factor s towards the open pose (zeros).
    blend = 1.0 - joints[0, moved] / original[moved]
    np.testing.assert_allclose(blend, blend[0], atol=1e-12)
    assert 0.0 < blend[0] < 1.0
    after = _tip_distances({**poses, "hand_joints": joints})[0]
    assert 0.0 <= after[INDEX] < 0.001
    np.testing.assert_array_equal(np.delete(after, INDEX), np.delete(before, INDEX))
    # The smallest factor: one bisection step less open leaves the tip inside.
    less = original.copy()
    less[moved] = original[moved] * (1.0 - (blend[0] - 2.0**-config.bisection_steps))
    assert _tip_distances({**poses, "hand_joints": less[None]})[0, INDEX] < 0.0


def test_baseline_output_is_a_sequence_without_ground_truth() -> None:
    source = load_sequence(bundled_sequences("box")[0]).slice_frames(0, 60)
    penetrating = _pose_with_index_in_box(depth=0.003)
    still = Sequence(
        fps=FPS,
        object="box",
        **{name: np.repeat(value, 6, axis=0) for name, value in penetrating.items()},
        meta={"source": "test"},
    )

    output = smooth_and_push_out(still, SmoothingConfig())
    assert np.all(_tip_distances({n: getattr(output, n) for n in penetrating})[:, INDEX] >= 0.0)
    assert output.meta["baseline"]["pushed"] == 6
    assert output.meta["source"] == "test"

    output = smooth_and_push_out(source)
    assert output.num_frames == source.num_frames
    assert output.gt == {} and not output.has_ground_truth
    np.testing.assert_array_equal(output.camera_K, source.camera_K)
    np.testing.assert_array_equal(output.camera_T_cw, source.camera_T_cw)
    np.testing.assert_array_equal(output.valid_mask, source.valid_mask)
    assert output.hand_scale == source.hand_scale
    baseline = output.meta["baseline"]
    assert baseline["name"] == "smoothing"
    assert baseline["settings"]["window"] == 9
    assert baseline["settings"]["order"] == 2
    assert not np.allclose(output.hand_root_pos, source.hand_root_pos)


@pytest.mark.parametrize(
    "changes",
    [
        {"window": 8},
        {"window": 3, "order": 3},
        {"order": -1},
        {"open_pose": (0.0,) * 19},
        {"open_pose": (3.0,) * 20},
        {"bisection_steps": 0},
    ],
)
def test_bad_settings_are_refused(changes: dict[str, object]) -> None:
    with pytest.raises(ConfigError, match="SmoothingConfig"):
        SmoothingConfig(**changes)
