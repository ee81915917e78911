"""The tracker model: presets, seeding, each artefact alone, and the files it produces."""

from __future__ import annotations

import dataclasses
import json
import warnings
from pathlib import Path

import mujoco
import numpy as np
import pytest

from hoic import constants as C
from hoic.benchmark.tracker import (
    ARTEFACTS,
    PRESETS,
    ChannelStd,
    LiftConfig,
    TrackerConfig,
    corrupt,
    corrupt_with_events,
    move_contact_points,
    strip_ground_truth,
)
from hoic.data import Sequence, load_sequence, save_sequence, validate_sequence
from hoic.data.sequence import POSE_FIELDS
from hoic.errors import ConfigError, SequenceError, SequenceWarning
from hoic.physics.contacts import geom_roles, hand_object_contacts
from hoic.rotations import (
    quat_conjugate,
    quat_from_zxy_angles,
    quat_multiply,
    quat_to_matrix,
    quat_to_rotvec,
)
from hoic.scene import Scene, build_scene, read_state
from scripted_grasp import scripted_grasp

FPS = 30.0
MOVING_SECONDS = 5.0
RELEASE_SECONDS = 0.8
LOWER = np.array([C.HAND_JOINT_RANGES[j][0] for j in C.HAND_JOINTS])
UPPER = np.array([C.HAND_JOINT_RANGES[j][1] for j in C.HAND_JOINTS])
CHANNEL_FIELDS = {
    "root_position": "hand_root_pos",
    "root_rotation": "hand_root_quat",
    "fingers": "hand_joints",
    "object_position": "obj_pos",
    "object_rotation": "obj_quat",
}
CHANGED_FIELDS = {
    "push_in": {"hand_joints"},
    "lift": {"hand_joints"},
    "sliding": {"obj_pos", "obj_quat"},
    "drift": set(POSE_FIELDS),
    "jitter": set(POSE_FIELDS),
    "lag": {"hand_root_pos", "hand_root_quat", "obj_pos", "obj_quat"},
    "dropout": set(POSE_FIELDS),
    "hand_size": set(),
}


def _validated(arrays: dict) -> Sequence:
    with warnings.catch_warnings():
        # Simulated joints overshoot their limits by a hair; validation clips them.
        warnings.simplefilter("ignore", SequenceWarning)
        return validate_sequence(arrays, known_objects=[str(arrays["object"])])


def record_held_banana(scene: Scene) -> Sequence:
    """Records a simulated grasp at 30 Hz: the scripted banana grasp, then 5 s of hand motion
    that speeds up from 0.2 to 1.2 Hz while holding, then 0.8 s of opening the hand."""
    scripted_grasp(scene)
    model, data, index = scene.model, scene.data, scene.index
    substeps = round(1.0 / (FPS * model.opt.timestep))
    hold = data.ctrl[index.actuators].copy()
    opened = hold.copy()
    opened[len(C.ROOT_JOINTS) :] = 0.0
    frames = [read_state(scene)]
    for k in range(round((MOVING_SECONDS + RELEASE_SECONDS) * FPS)):
        for s in range(substeps):
            t = (k * substeps + s + 1) * model.opt.timestep
            target = hold.copy()
            if t <= MOVING_SECONDS:
                phase = 2 * np.pi * (0.2 * t + 1.0 * t * t / (2 * MOVING_SECONDS))
                envelope = min(1.0, t / 0.5)
                target[:6] += envelope * np.array(
                    [
                        0.04 * np.sin(phase),
                        0.03 * np.sin(0.7 * phase),
                        0.03 * np.sin(1.3 * phase),
                        0.3 * np.sin(0.5 * phase),
                        0.0,
                        0.2 * np.sin(0.9 * phase),
                    ]
                )
            else:
                target = hold + min(1.0, (t - MOVING_SECONDS) / 0.3) * (opened - hold)
            data.ctrl[index.actuators] = target
            mujoco.mj_step(model, data)
        frames.append(read_state(scene))
    arrays = {name: np.array([getattr(f, name) for f in frames]) for name in POSE_FIELDS}
    arrays.update(
        fps=np.float64(FPS),
        object=np.str_("banana"),
        camera_K=scene.camera_K,
        camera_T_cw=scene.camera_T_cw,
        image_size=scene.image_size,
        meta=np.str_(json.dumps({"source": "test", "hand_scale": 1.0})),
    )
    return _validated(arrays)


@pytest.fixture(scope="module")
def scene(hoic_cache_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Scene:
    # Module fixtures are set up before the per-test folders: use the run's cache explicitly.
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("HOIC_CACHE_DIR", str(hoic_cache_dir))
        patch.setenv("HOIC_DATA_DIR", str(tmp_path_factory.mktemp("hoic-data")))
        return build_scene("banana")


@pytest.fixture(scope="module")
def grasp(scene: Scene) -> Sequence:
    return record_held_banana(scene)


@pytest.fixture(scope="module")
def long_motion() -> Sequence:
    """3,000 frames of smooth motion without contact, for the statistics of the noise."""
    t = np.arange(3000) / FPS
    rng = np.random.default_rng(11)
    root = np.stack([0.1 * np.sin(0.5 * t), 0.05 * np.cos(0.3 * t), 0.8 + 0.02 * t / t[-1]], -1)
    angles = np.stack([0.5 * np.sin(0.2 * t), 0.3 * np.sin(0.4 * t), 0.4 * np.cos(0.3 * t)], -1)
    middle, half = 0.5 * (LOWER + UPPER), 0.5 * (UPPER - LOWER)
    joints = middle + 0.3 * half * np.sin(0.5 * t[:, None] + rng.uniform(0, 6, 20))
    arrays = {
        "fps": np.float64(FPS),
        "object": np.str_("box"),
        "hand_root_pos": root,
        "hand_root_quat": quat_from_zxy_angles(angles),
        "hand_joints": joints,
        "obj_pos": root + np.array([0.3, 0.0, 0.0]),
        "obj_quat": quat_from_zxy_angles(angles[:, ::-1]),
    }
    return _validated(arrays)


def _rotvec_error(quat: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """World rotation vectors r with quat = exp(r) ⊗ reference, (T, 3)."""
    return quat_to_rotvec(quat_multiply(quat, quat_conjugate(reference)))


def _errors(out: Sequence) -> dict[str, np.ndarray]:
    """Per channel, output minus ground truth (rotations as world rotation vectors)."""
    errors = {}
    for channel, name in CHANNEL_FIELDS.items():
        value, truth = getattr(out, name), out.gt[name]
        errors[channel] = _rotvec_error(value, truth) if name.endswith("quat") else value - truth
    return errors


def _changed(out: Sequence) -> set[str]:
    return {name for name in POSE_FIELDS if not np.array_equal(getattr(out, name), out.gt[name])}


def _finger_geoms(scene: Scene, f: int) -> np.ndarray:
    start = len(C.PALM_GEOMS) + f * len(C.SEGMENTS)
    return scene.index.hand_geoms[start : start + len(C.SEGMENTS)]


def _pose(scene: Scene, seq: Sequence, t: int, truth: bool = False) -> None:
    """Puts frame t of the sequence (or of its ground truth) into the scene: kinematics and
    collisions, as the tracker model reads them."""
    from hoic.scene import HandObjectState, set_state

    source = seq.gt if truth else {name: getattr(seq, name) for name in POSE_FIELDS}
    set_state(scene, HandObjectState(**{name: source[name][t] for name in POSE_FIELDS}))


def _finger_depths(scene: Scene, seq: Sequence, truth: bool = False) -> np.ndarray:
    """Deepest penetration (m, ≥ 0) of each finger into the object per frame, (T, 5)."""
    roles = geom_roles(scene)
    finger_of = np.full(scene.model.ngeom, -1)
    for f in range(len(C.FINGERS)):
        finger_of[_finger_geoms(scene, f)] = f
    depths = np.zeros((seq.num_frames, len(C.FINGERS)))
    for t in range(seq.num_frames):
        _pose(scene, seq, t, truth)
        contacts = hand_object_contacts(scene, velocity=False, roles=roles)
        for geom, dist in zip(contacts.hand_geom, contacts.dist, strict=True):
            if finger_of[geom] >= 0:
                depths[t, finger_of[geom]] = max(depths[t, finger_of[geom]], -dist)
    return depths


def _finger_distance(scene: Scene, f: int) -> float:
    """Signed distance (m) between a finger's capsules and the object, at the current pose."""
    fromto = np.zeros(6)
    return min(
        mujoco.mj_geomDistance(scene.model, scene.data, int(a), int(b), 0.05, fromto)
        for a in _finger_geoms(scene, f)
        for b in scene.index.object_geoms
    )


# ----------------------------------------------------------------------------------------------
# Configuration


def test_presets_and_their_errors():
    assert PRESETS == ("light", "default", "heavy")
    assert TrackerConfig.preset("default") == TrackerConfig()
    light, heavy = TrackerConfig.preset("light"), TrackerConfig.preset("heavy")
    assert light.jitter.std.fingers < TrackerConfig().jitter.std.fingers < heavy.jitter.std.fingers
    assert light.push_in.depth[1] < heavy.push_in.depth[1]
    with pytest.raises(ConfigError, match=r"'medium'.*light, default, heavy"):
        TrackerConfig.preset("medium")
    with pytest.raises(ConfigError, match=r"'noise'.*push_in, lift"):
        TrackerConfig().without("noise")
    with pytest.raises(ConfigError, match="height"):
        LiftConfig(height=(0.008, 0.002))
    with pytest.raises(ConfigError, match="fingers"):
        ChannelStd(fingers=-1.0)
    with pytest.raises(ConfigError, match="'sigma' is not a field of JitterConfig"):
        TrackerConfig().with_values({"jitter.sigma": 0.1})


def test_without_only_and_with_values():
    config = TrackerConfig().without("lag", "dropout")
    assert config.enabled == ("push_in", "lift", "sliding", "drift", "jitter", "hand_size")
    assert TrackerConfig().only("jitter").enabled == ("jitter",)
    changed = TrackerConfig().with_values({"jitter.std.fingers": 0.5, "lag.time_constant": 0.1})
    assert changed.jitter.std.fingers == 0.5 and changed.lag.time_constant == 0.1
    assert changed.jitter.std.root_position == TrackerConfig().jitter.std.root_position
    assert tuple(f.name for f in dataclasses.fields(TrackerConfig)) == ARTEFACTS


# ----------------------------------------------------------------------------------------------
# Seeding and output


def test_same_seed_same_output_and_different_seeds_differ(grasp, scene):
    config = TrackerConfig.preset("heavy")
    a, b = corrupt(grasp, config, 7, scene), corrupt(grasp, config, 7, scene)
    c = corrupt(grasp, config, 8, scene)
    for name in (*POSE_FIELDS, "valid"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert not np.array_equal(a.hand_joints, c.hand_joints)
    assert a.meta == b.meta


def test_switching_an_artefact_off_keeps_the_draws_of_the_others(grasp, scene):
    config = TrackerConfig.preset("heavy").with_values({"lift.rate": 2.0, "sliding.rate": 1.0})
    _, full = corrupt_with_events(grasp, config, 3, scene)
    for name, field in [
        ("lift", "lift_height"),
        ("sliding", "slide_offset"),
        ("dropout", "dropout"),
    ]:
        _, alone = corrupt_with_events(grasp, config.only(name), 3, scene)
        np.testing.assert_array_equal(getattr(alone, field), getattr(full, field))
        assert np.any(getattr(full, field))
    # Position errors add up, so the errors of drift and jitter together are the sum of each's.
    both = corrupt(grasp, config.only("push_in", "drift", "jitter"), 3, scene)
    drift = corrupt(grasp, config.only("drift"), 3, scene)
    jitter = corrupt(grasp, config.only("jitter"), 3, scene)
    np.testing.assert_allclose(
        both.hand_root_pos - grasp.hand_root_pos,
        (drift.hand_root_pos - grasp.hand_root_pos) + (jitter.hand_root_pos - grasp.hand_root_pos),
        atol=1e-12,
    )


def test_output_is_a_valid_sequence_with_ground_truth_and_meta(grasp, scene, tmp_path: Path):
    for name in PRESETS:
        out = corrupt(grasp, TrackerConfig.preset(name), 1, scene)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            again = validate_sequence(out.to_arrays(), known_objects=["banana"])
        assert set(again.gt) == set(POSE_FIELDS)
        for field in POSE_FIELDS:
            np.testing.assert_array_equal(out.gt[field], getattr(grasp, field))
        assert np.all(out.hand_joints >= LOWER) and np.all(out.hand_joints <= UPPER)
        tracker = again.meta["tracker"]
        assert tracker["preset"] == name and tracker["seed"] == 1
        assert tracker["settings"]["lag"]["time_constant"] == pytest.approx(
            TrackerConfig.preset(name).lag.time_constant
        )
        assert again.meta["source"] == "test"
        np.testing.assert_array_equal(out.camera_K, grasp.camera_K)
    assert (
        corrupt(grasp, TrackerConfig().without("lag"), 1, scene).meta["tracker"]["preset"] is None
    )
    path = save_sequence(out, tmp_path / "test.npz")
    assert load_sequence(path, known_objects=["banana"]).has_ground_truth


def test_strip_ground_truth_for_training_files(grasp, scene, tmp_path: Path):
    out = corrupt(grasp, TrackerConfig(), 2, scene)
    training = strip_ground_truth(out)
    assert not training.gt and not training.has_ground_truth
    assert not any(key.startswith("gt_") for key in training.to_arrays())
    assert training.meta["ground_truth_stripped"] is True
    assert training.meta["tracker"] == out.meta["tracker"]
    np.testing.assert_array_equal(training.valid, out.valid)
    loaded = load_sequence(save_sequence(training, tmp_path / "train.npz"), ["banana"])
    assert not loaded.has_ground_truth


def test_bad_inputs_are_refused(grasp, scene):
    tracked = corrupt(grasp, TrackerConfig.preset("light"), 0, scene)
    with pytest.raises(SequenceError, match="gt"):
        corrupt(tracked, TrackerConfig(), 0, scene)
    with pytest.raises(ConfigError, match="seed"):
        corrupt(grasp, TrackerConfig(), -1, scene)
    with pytest.raises(ConfigError, match="TrackerConfig"):
        corrupt(grasp, "default", 0, scene)
    bottle_meta = dataclasses.replace(grasp, object="bottle")
    with pytest.raises(ConfigError, match="banana"):
        corrupt(bottle_meta, TrackerConfig(), 0, scene)
    larger = dataclasses.replace(grasp, meta={"hand_scale": 1.05})
    with pytest.raises(ConfigError, match="scale"):
        corrupt(larger, TrackerConfig(), 0, scene)


@pytest.mark.parametrize("artefact", ARTEFACTS)
def test_each_artefact_alone_changes_only_its_fields(grasp, scene, artefact):
    config = TrackerConfig.preset("heavy").with_values(
        {"lift.rate": 2.0, "sliding.rate": 1.0, "dropout.rate": 1.0}
    )
    out, events = corrupt_with_events(grasp, config.only(artefact), 4, scene)
    assert _changed(out) == CHANGED_FIELDS[artefact]
    assert out.valid.all() == (artefact != "dropout")
    if artefact not in ("push_in", "lift", "sliding"):
        assert not events.contact.any()  # the contact pass runs only when needed


def test_hand_size_alone_reports_a_nearby_size_and_keeps_the_truth(long_motion):
    truth = dataclasses.replace(long_motion, meta={"hand_scale": 1.03})
    std = 0.02
    reported = []
    for seed in range(200):
        out = corrupt(
            truth, TrackerConfig().only("hand_size").with_values({"hand_size.std": std}), seed
        )
        assert out.gt_hand_scale == 1.03
        reported.append(out.hand_scale)
    errors = np.array(reported) / 1.03 - 1.0
    assert np.abs(errors).max() <= 3 * std + 1e-12
    assert np.std(errors) == pytest.approx(std, rel=0.2)
    off = corrupt(truth, TrackerConfig().only("jitter"), 0)
    assert off.hand_scale == off.gt_hand_scale == 1.03


# ----------------------------------------------------------------------------------------------
# Noise statistics


def test_jitter_alone_has_the_configured_std(long_motion):
    std = ChannelStd(0.002, 0.01, 0.02, 0.003, 0.015)
    config = (
        TrackerConfig()
        .only("jitter")
        .with_values({"jitter.std": std, "jitter.object_follows_hand": 0.0})
    )
    out = corrupt(long_motion, config, 5)
    for channel, error in _errors(out).items():
        assert np.std(error) == pytest.approx(getattr(std, channel), rel=0.1), channel
        assert abs(np.mean(error)) < 0.1 * getattr(std, channel)
        lag1 = np.mean([np.corrcoef(e[1:], e[:-1])[0, 1] for e in error.T])
        assert abs(lag1) < 0.05, channel


def test_drift_alone_is_ar1_with_the_configured_coefficient_and_std(long_motion):
    config = TrackerConfig().only("drift").with_values({"drift.object_follows_hand": 0.0})
    out = corrupt(long_motion, config, 6)
    drift = config.drift
    errors = _errors(out)
    fingers = errors["fingers"]
    lag1 = np.mean([np.corrcoef(e[1:], e[:-1])[0, 1] for e in fingers.T])
    assert lag1 == pytest.approx(drift.coefficient, abs=0.02)
    assert np.std(fingers) == pytest.approx(drift.std.fingers, rel=0.15)
    innovations = fingers[1:] - drift.coefficient * fingers[:-1]
    expected = np.sqrt(1 - drift.coefficient**2) * drift.std.fingers
    assert np.std(innovations) == pytest.approx(expected, rel=0.05)
    for channel in ("root_position", "object_rotation"):
        assert np.std(errors[channel]) == pytest.approx(getattr(drift.std, channel), rel=0.3)


def test_coupled_object_error_keeps_the_hand_object_relation(long_motion):
    config = (
        TrackerConfig()
        .only("jitter")
        .with_values(
            {
                "jitter.std": ChannelStd(root_position=0.005, root_rotation=0.02),
                "jitter.object_follows_hand": 1.0,
            }
        )
    )
    out = corrupt(long_motion, config, 7)

    def relative(pos, root_pos, root_quat):
        return np.einsum("tji,tj->ti", quat_to_matrix(root_quat), pos - root_pos)

    tracked = relative(out.obj_pos, out.hand_root_pos, out.hand_root_quat)
    truth = relative(out.gt["obj_pos"], out.gt["hand_root_pos"], out.gt["hand_root_quat"])
    np.testing.assert_allclose(tracked, truth, atol=1e-9)
    assert np.std(out.obj_pos - out.gt["obj_pos"]) > 0.005


def test_lag_alone_grows_with_speed(grasp):
    tau = 0.05
    out = corrupt(grasp, TrackerConfig().only("lag").with_values({"lag.time_constant": tau}), 0)
    held = slice(15, round(MOVING_SECONDS * FPS))
    error = np.linalg.norm(out.hand_root_pos - out.gt["hand_root_pos"], axis=1)[held]
    speed = np.linalg.norm(np.gradient(out.gt["hand_root_pos"], axis=0) * FPS, axis=1)[held]
    slow, fast = speed < np.quantile(speed, 0.25), speed > np.quantile(speed, 0.75)
    assert error[fast].mean() > 2.5 * error[slow].mean()
    assert np.corrcoef(error, speed)[0, 1] > 0.8
    # At a steady speed v the error of a first-order lag is v·τ; with the discrete filter and a
    # changing speed it stays within a factor of about 1.5 of that.
    ratio = error[fast].mean() / (tau * speed[fast].mean())
    assert 0.6 < ratio < 1.5
    assert _changed(out) == CHANGED_FIELDS["lag"]


def test_dropouts_alone_mark_drawn_runs_invalid_and_freeze_or_perturb(long_motion):
    config = TrackerConfig().only("dropout").with_values({"dropout.rate": 1.0})
    out, events = corrupt_with_events(long_motion, config, 8)
    invalid = ~out.valid
    np.testing.assert_array_equal(invalid, events.dropout)
    assert not invalid[0]
    padded = np.concatenate([[False], invalid, [False]])
    edges = np.flatnonzero(np.diff(padded.astype(int)))
    lengths = edges[1::2] - edges[::2]
    low, high = config.dropout.length
    assert len(lengths) > 50
    assert lengths.min() >= low and lengths.max() <= high
    assert events.frozen.any() and (invalid & ~events.frozen).any()
    for name in POSE_FIELDS:
        value, truth = getattr(out, name), out.gt[name]
        np.testing.assert_array_equal(value[out.valid], truth[out.valid])
        for start, stop in zip(edges[::2], edges[1::2], strict=True):
            if events.frozen[start]:
                np.testing.assert_array_equal(
                    value[start:stop], np.repeat(value[start - 1 : start], stop - start, 0)
                )
            else:
                assert not np.any(np.all(value[start:stop] == truth[start:stop], axis=1))
    frozen_share = np.mean([events.frozen[s] for s in edges[::2]])
    assert frozen_share == pytest.approx(config.dropout.freeze_probability, abs=0.15)


# ----------------------------------------------------------------------------------------------
# Contact-dependent artefacts


def test_push_in_alone_penetrates_only_in_contact_frames(grasp, scene):
    config = TrackerConfig().only("push_in")
    out, events = corrupt_with_events(grasp, config, 9, scene)
    assert _changed(out) == {"hand_joints"}
    pushed = events.push_depth > 0
    assert pushed.sum() > 100
    assert not np.any(pushed & ~events.contact)
    # A finger's angles change only in the frames where that finger touches the object.
    moved = np.zeros_like(pushed)
    for f in range(len(C.FINGERS)):
        joints = slice(4 * f, 4 * f + 4)
        moved[:, f] = np.any(out.hand_joints[:, joints] != out.gt["hand_joints"][:, joints], 1)
    assert not np.any(moved & ~pushed)
    depth, depth_gt = _finger_depths(scene, out), _finger_depths(scene, out, truth=True)
    no_contact = ~events.contact.any(axis=1)
    assert no_contact.sum() >= 10  # the released hand at the end
    assert np.all(depth[no_contact] == 0.0)
    gained = (depth - depth_gt)[pushed]
    assert np.mean(gained) > 0.5 * np.mean(events.push_depth[pushed])
    assert np.mean(gained > 0.0) > 0.8


def test_lift_alone_moves_fingers_off_the_object(grasp, scene):
    config = TrackerConfig().only("lift").with_values({"lift.rate": 2.0})
    out, events = corrupt_with_events(grasp, config, 10, scene)
    assert _changed(out) == {"hand_joints"}
    lifted = events.lift_height > 0
    assert not np.any(lifted & ~events.contact)
    assert _count_true_runs(lifted) >= 5
    gains, heights = [], []
    for t, f in zip(*np.nonzero(lifted), strict=True):
        _pose(scene, out, t, truth=True)
        before = _finger_distance(scene, f)
        _pose(scene, out, t)
        gains.append(_finger_distance(scene, f) - before)
        heights.append(events.lift_height[t, f])
    gains, heights = np.array(gains), np.array(heights)
    assert np.all(gains > 0.0)
    assert np.mean(gains) > 0.5 * np.mean(heights)
    assert np.mean(gains) < 1.5 * np.mean(heights)
    untouched = ~lifted.any(axis=1)
    np.testing.assert_array_equal(out.hand_joints[untouched], out.gt["hand_joints"][untouched])


def _count_true_runs(mask: np.ndarray) -> int:
    mask = np.vstack([np.zeros((1, mask.shape[1]), dtype=bool), mask])
    return int(np.count_nonzero(mask[1:] & ~mask[:-1]))


def test_sliding_alone_moves_only_the_object_relative_to_the_hand(grasp, scene):
    config = TrackerConfig().only("sliding").with_values({"sliding.rate": 1.0})
    out, events = corrupt_with_events(grasp, config, 11, scene)
    assert _changed(out) == {"obj_pos", "obj_quat"}
    rot = quat_to_matrix(out.gt["hand_root_quat"])
    offset_h = np.einsum("tji,tj->ti", rot, out.obj_pos - out.gt["obj_pos"])
    np.testing.assert_allclose(offset_h, events.slide_offset, atol=1e-12)
    sliding = np.linalg.norm(events.slide_offset, axis=1) > 0
    assert sliding.sum() > 20
    distance = np.linalg.norm(events.slide_offset, axis=1)
    assert distance.max() > config.sliding.distance[0]
    assert distance.max() <= 2 * config.sliding.distance[1]  # two slides may overlap
    still = ~sliding
    np.testing.assert_array_equal(out.obj_pos[still], out.gt["obj_pos"][still])
    # The slide starts where the ground truth holds the object.
    starts = np.flatnonzero(sliding & ~np.concatenate([[False], sliding[:-1]]))
    assert all(events.contact[s].any() for s in starts)


def test_move_contact_points_moves_a_fingertip_and_restores_the_scene(grasp, scene):
    _pose(scene, grasp, 60)
    qpos = scene.data.qpos.copy()
    body = scene.model.body("index_distal").id
    point = scene.data.site_xpos[scene.index.fingertip_sites[0]].copy()
    # A direction the flexion hinges can reach: along the tip's velocity for index_pip.
    jacp = np.zeros((3, scene.model.nv))
    mujoco.mj_jac(scene.model, scene.data, jacp, None, point, body)
    direction = jacp[:, scene.index.hand_dofs[C.HAND_DOFS.index("index_pip")]]
    displacement = 0.004 * direction / np.linalg.norm(direction)
    for normal_only in (False, True):
        delta = move_contact_points(
            scene, "index", [body], [point], [displacement], normal_only=normal_only
        )
        np.testing.assert_array_equal(scene.data.qpos, qpos)
        assert np.all(delta[4:] == 0.0) and delta[0] == 0.0
        scene.data.qpos[scene.index.finger_qpos] += delta
        mujoco.mj_kinematics(scene.model, scene.data)
        moved = scene.data.site_xpos[scene.index.fingertip_sites[0]] - point
        scene.data.qpos[:] = qpos
        mujoco.mj_kinematics(scene.model, scene.data)
        if normal_only:  # the wanted depth along the direction, whatever the sideways motion
            assert moved @ displacement / np.linalg.norm(displacement) == pytest.approx(
                0.004, abs=1e-4
            )
        else:
            np.testing.assert_allclose(moved, displacement, atol=2e-4)
    with pytest.raises(ConfigError, match="pinky"):
        move_contact_points(scene, "pinky", [body], [point], [displacement])


def test_default_scene_is_built_when_none_is_given(grasp, scene):
    config = TrackerConfig().only("push_in")
    np.testing.assert_allclose(
        corrupt(grasp, config, 12).hand_joints,
        corrupt(grasp, config, 12, scene).hand_joints,
        atol=1e-9,
    )


def test_servo_targets_of_the_truth_become_evaluation_only(grasp, scene, tmp_path: Path):
    targets = np.random.default_rng(0).normal(size=(grasp.num_frames, C.NUM_HAND_DOFS))
    truth = dataclasses.replace(grasp, extras={"servo_targets": targets})
    out = corrupt(truth, TrackerConfig(), 3, scene)
    assert "servo_targets" not in out.extras
    np.testing.assert_array_equal(out.gt["servo_targets"], targets)
    loaded = load_sequence(save_sequence(out, tmp_path / "test.npz"), ["banana"])
    np.testing.assert_array_equal(loaded.gt["servo_targets"], targets)
    assert "gt_servo_targets" in np.load(tmp_path / "test.npz")
    training = strip_ground_truth(loaded)
    assert not training.has_ground_truth and "servo_targets" not in training.extras
    # a wrong width is named with its key
    arrays = out.to_arrays()
    arrays["gt_servo_targets"] = targets[:, :20]
    with pytest.raises(SequenceError, match="gt_servo_targets"):
        validate_sequence(arrays, known_objects=["banana"])
