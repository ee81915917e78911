"""Tests of refinement (`hoic.refine`): the shared control step, offline and streaming."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from hoic.cli import main
from hoic.data import Sequence, load_sequence, save_sequence
from hoic.data.bundled import bundled_sequences
from hoic.envs import EnvConfig, HOImitationEnv
from hoic.envs.reference import ReferenceBuilder, build_reference
from hoic.errors import ConfigError, SequenceError
from hoic.policy import Policy
from hoic.refine import StreamingRefiner, pd_tracking, refine_sequence
from hoic.rotations import world_angular_velocity
from hoic.scene import build_scene
from hoic.scene.state import frame_state

FRAMES = 90
_POSE = ("hand_root_pos", "hand_root_quat", "hand_joints", "obj_pos", "obj_quat")


@pytest.fixture(scope="module")
def clip() -> Sequence:
    """3 s of the first bundled box test sequence (with its ground truth)."""
    return load_sequence(bundled_sequences("box")[0]).slice_frames(0, FRAMES)


@pytest.fixture(scope="module")
def policy(untrained_box_policy: Path) -> Policy:
    return Policy.load(untrained_box_policy)


def _stream(policy: Policy, clip: Sequence, lookahead: int | None) -> tuple[list, list[int]]:
    refiner = StreamingRefiner(policy, "box", lookahead, hand_scale=clip.hand_scale)
    frames, emitted_at = [], []
    for t in range(clip.num_frames):
        out = refiner.push(frame_state(clip, t))
        frames += out
        emitted_at += [t] * len(out)
    return frames + refiner.flush(), emitted_at


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        ({"obj_pos": np.array([0.1, np.nan, 0.8])}, r"obj_pos \(frame 3\): non-finite"),
        ({"hand_joints": np.zeros(19)}, r"hand_joints \(frame 3\): has shape \(19,\)"),
        ({"hand_root_quat": np.zeros(4)}, r"hand_root_quat \(frame 3\): quaternion .* norm 0"),
        ({"hand_root_pos": np.array([100.0, 0.0, 700.0])}, r"looks like millimetres"),
    ],
    ids=["nan", "19 joints", "zero quaternion", "millimetres"],
)
def test_a_bad_streamed_frame_is_refused_and_the_stream_goes_on(
    policy: Policy, clip: Sequence, change: dict, needle: str
) -> None:
    refiner = StreamingRefiner(policy, "box", hand_scale=clip.hand_scale)
    frames = [f for t in range(3) for f in refiner.push(frame_state(clip, t), index=t)]
    with pytest.raises(SequenceError, match=needle):
        refiner.push(dataclasses.replace(frame_state(clip, 3), **change), index=3)
    with pytest.raises(SequenceError, match=r"index \(frame 3\): 2 repeats or goes back"):
        refiner.push(frame_state(clip, 3), index=2)
    frames += [f for t in range(3, FRAMES) for f in refiner.push(frame_state(clip, t), index=t)]
    frames += refiner.flush()
    offline = refine_sequence(policy, clip).sequence
    streamed = np.array([f.state.obj_pos for f in frames])
    np.testing.assert_array_equal(streamed, offline.obj_pos)


@pytest.mark.parametrize("lookahead", [None, 18])
def test_streaming_equals_offline(policy: Policy, clip: Sequence, lookahead: int | None) -> None:
    offline = refine_sequence(policy, clip).sequence
    frames, emitted_at = _stream(policy, clip, lookahead)
    # the policy observes 5 future frames; a lost frame's bridge looks 10 ahead
    n = 5 + 10 if lookahead is None else lookahead
    assert [f.index for f in frames] == list(range(FRAMES))
    # frame t comes out of the push of frame t + N, the last N ones from flush
    assert emitted_at == list(range(n, FRAMES))
    for name in ("hand_root_pos", "hand_root_quat", "hand_joints", "obj_pos", "obj_quat"):
        streamed = np.array([getattr(f.state, name) for f in frames])
        np.testing.assert_array_equal(streamed, getattr(offline, name), err_msg=name)
    np.testing.assert_array_equal(
        np.array([f.residual[:3] for f in frames]), offline.extras["residual_force"]
    )
    np.testing.assert_array_equal(
        np.array([f.num_contacts for f in frames]), offline.extras["num_contacts"]
    )
    # the simulation moved away from the input (it is not a copy)
    assert np.abs(offline.hand_joints[1:] - clip.hand_joints[1:]).max() > 1e-3


def test_streaming_with_input_smoothing_equals_offline(policy: Policy, clip: Sequence) -> None:
    """A smoothing window of 9 frames: the stream waits 4 frames more and still gives the
    offline refinement bit for bit (its reference is the whole input smoothed at once)."""
    config = dataclasses.replace(
        policy.env_config,
        smoothing_window=9,
        action=dataclasses.replace(policy.env_config.action, grip=0.1),
        push_out_start=True,
    )
    smoothed = dataclasses.replace(policy, env_config=config)
    offline = refine_sequence(smoothed, clip).sequence
    frames, emitted_at = _stream(smoothed, clip, None)
    assert emitted_at == list(range(5 + 4 + 10, FRAMES))
    for name in _POSE:
        streamed = np.array([getattr(f.state, name) for f in frames])
        np.testing.assert_array_equal(streamed, getattr(offline, name), err_msg=name)
    plain = refine_sequence(policy, clip).sequence
    assert np.abs(plain.hand_root_pos - offline.hand_root_pos).max() > 1e-4  # it did smooth
    with pytest.raises(ConfigError, match="lookahead >= 19"):
        StreamingRefiner(smoothed, "box", lookahead=18)


@pytest.mark.parametrize("finger_window", [None, 21])
def test_reference_builder_smooths_like_the_whole_input_at_once(
    clip: Sequence, finger_window: int | None
) -> None:
    scene = build_scene("box")
    windows = {"smoothing_window": 9, "finger_smoothing_window": finger_window}
    offline = build_reference(scene, clip, **windows)
    builder = ReferenceBuilder(scene, clip.fps, capacity=4, **windows)
    for t in range(clip.num_frames):
        builder.append(*(getattr(clip, name)[t] for name in _POSE))
        if t in (3, 20):  # a reference read mid-stream changes nothing of the final one
            builder.reference()
        if t >= 30:  # nor do partial ones; their frames are final once the window has passed
            partial = builder.reference(t - 10)
            assert partial.num_frames == t - 10
            np.testing.assert_array_equal(partial.points, offline.points[: t - 10])
            np.testing.assert_array_equal(partial.obj_omega[:-1], offline.obj_omega[: t - 11])
    streamed = builder.reference()
    for name in offline._fields:
        if name != "fps":
            np.testing.assert_array_equal(
                getattr(streamed, name), getattr(offline, name), err_msg=name
            )
    # smoothing takes out the tracker's jitter: the palm's frame-to-frame acceleration falls
    raw = build_reference(scene, clip)
    jerk = [np.abs(np.diff(r.root_pos, 2, axis=0)).mean() for r in (raw, offline)]
    assert jerk[1] < 0.5 * jerk[0]
    # the fingers' own window smooths them more and leaves the palm as the common window does
    common = build_reference(scene, clip, smoothing_window=9)
    np.testing.assert_array_equal(offline.root_pos, common.root_pos)
    fingers = [np.abs(np.diff(r.hand_qpos[:, 6:], 2, axis=0)).mean() for r in (common, offline)]
    assert (fingers[1] < 0.7 * fingers[0]) == (finger_window is not None)


def test_finger_smoothing_window_is_checked_and_sets_the_stream_delay() -> None:
    with pytest.raises(ConfigError, match="finger_smoothing_window"):
        EnvConfig(smoothing_window=9, finger_smoothing_window=8)
    with pytest.raises(ConfigError, match="smoothing_order"):
        EnvConfig(smoothing_window=9, finger_smoothing_window=3, smoothing_order=3)
    assert EnvConfig(smoothing_window=9).smoothing_delay == 4
    assert EnvConfig(smoothing_window=9, finger_smoothing_window=61).smoothing_delay == 30
    assert EnvConfig(smoothing_window=61, finger_smoothing_window=1).smoothing_delay == 30


def test_refined_output_file(policy: Policy, clip: Sequence, tmp_path: Path) -> None:
    refined = refine_sequence(policy, clip)
    out = refined.sequence
    assert out.num_frames == FRAMES and not out.has_ground_truth
    assert out.object == "box" and out.fps == clip.fps
    np.testing.assert_array_equal(out.camera_K, clip.camera_K)
    # frame 0 is the input's pose, the simulation starts there
    np.testing.assert_allclose(out.obj_pos[0], clip.obj_pos[0], atol=1e-12)
    np.testing.assert_allclose(out.hand_root_pos[0], clip.hand_root_pos[0], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(out.hand_root_quat, axis=1), 1.0)
    # the compensation is the policy's (bounded by the action scales) and it was applied
    assert np.abs(out.extras["compensation_force"][1:]).max() > 0.0
    assert out.meta["refinement"]["method"] == "hoic"
    assert out.meta["refinement"]["resets"] == refined.num_resets
    again = load_sequence(save_sequence(out, tmp_path / "refined.npz"))
    for name, value in out.extras.items():
        np.testing.assert_array_equal(again.extras[name], value, err_msg=name)


def test_losing_the_input_resets_to_it(policy: Policy, clip: Sequence) -> None:
    def push_up(observation: np.ndarray) -> np.ndarray:
        action = np.zeros(32, dtype=np.float32)
        action[28] = 1.0  # the largest upward compensation force: the object flies off
        return action

    refined = refine_sequence(policy, clip, actor=push_up)
    out = refined.sequence
    frames = refined.reset_frames
    assert refined.num_resets >= 2
    np.testing.assert_array_equal(np.flatnonzero(out.extras["reset"]), frames)
    # a reset frame is the input's pose; between resets the object rose above the input
    np.testing.assert_allclose(out.obj_pos[frames], clip.obj_pos[frames], atol=1e-9)
    np.testing.assert_allclose(out.hand_joints[frames], clip.hand_joints[frames], atol=1e-9)
    between = np.setdiff1d(np.arange(1, FRAMES), frames)
    assert (out.obj_pos[between, 2] > clip.obj_pos[between, 2]).mean() > 0.9
    assert out.meta["refinement"]["reset_frames"] == frames.tolist()


def test_refinement_runs_at_the_end_of_the_compensation_curriculum(
    policy: Policy, clip: Sequence
) -> None:
    """A policy trained down to no compensation refines without any, and its simulated
    contacts' wrench is recorded."""

    def push_up(observation: np.ndarray) -> np.ndarray:
        action = np.zeros(32, dtype=np.float32)
        action[28] = 1.0
        return action

    config = policy.env_config
    curriculum = dataclasses.replace(
        config.curriculum, compensation_start=0, compensation_end=10, compensation_floor=0.0
    )
    decayed = dataclasses.replace(
        policy,
        env_config=dataclasses.replace(config, curriculum=curriculum),
        meta={**policy.meta, "training": {**policy.meta["training"], "iterations": 20}},
    )
    assert decayed.curriculum_iteration == 19
    out = refine_sequence(decayed, clip, actor=push_up).sequence
    np.testing.assert_array_equal(out.extras["compensation_force"], 0.0)
    assert out.extras["contact_force"].shape == (FRAMES, 3)
    assert np.abs(out.extras["contact_force"]).max() > 0.0  # the table or the hand holds it
    full = refine_sequence(policy, clip, actor=push_up).sequence
    assert np.abs(full.extras["compensation_force"][1:]).max() > 0.0


def test_pd_tracking_uses_no_compensation(clip: Sequence, monkeypatch, tmp_path) -> None:
    monkeypatch.chdir(tmp_path)
    out = pd_tracking(clip).sequence
    assert not out.extras["compensation_force"].any()
    assert not out.extras["compensation_torque"].any()
    assert out.meta["refinement"]["method"] == "pd_only"
    # the servos follow the input's hand
    palm_error = np.linalg.norm(out.hand_root_pos - clip.hand_root_pos, axis=1)
    assert palm_error.mean() < 0.02
    # the hand touches the object, and without compensation nothing holds it up: it falls
    assert out.extras["num_contacts"].max() > 0
    assert out.obj_pos[-1, 2] < clip.obj_pos[-1, 2] - 0.05


def test_bad_input(policy: Policy, clip: Sequence) -> None:
    bottle = dataclasses.replace(clip, object="bottle")
    with pytest.raises(SequenceError, match="trained for 'box'"):
        refine_sequence(policy, bottle)
    with pytest.raises(SequenceError, match="fps"):
        refine_sequence(policy, dataclasses.replace(clip, fps=60.0))
    with pytest.raises(ConfigError, match="trained for 'box'"):
        StreamingRefiner(policy, "bottle")
    with pytest.raises(ConfigError, match="lookahead >= 15"):
        StreamingRefiner(policy, "box", lookahead=3)
    refiner = StreamingRefiner(policy, "box")
    assert refiner.flush() == []
    with pytest.raises(ConfigError, match="after flush"):
        refiner.push(frame_state(clip, 0))


def test_reference_builder_matches_finite_differences(clip: Sequence) -> None:
    scene = build_scene("box")
    whole = build_reference(scene, clip)
    g = np.gradient(whole.hand_qpos, axis=0, edge_order=2) * clip.fps
    np.testing.assert_allclose(whole.hand_qvel, g, atol=1e-12)
    omega = world_angular_velocity(clip.obj_quat, clip.fps)
    np.testing.assert_allclose(whole.obj_omega, omega, atol=1e-10)
    # the body-frame angular velocity of the free joint is Rᵀω
    body = np.einsum("tji,tj->ti", whole.obj_rot, whole.obj_omega)
    np.testing.assert_allclose(whole.obj_qvel[:, 3:], body, atol=1e-12)
    # frame by frame: every frame's value is final once its successor arrived
    builder = ReferenceBuilder(scene, clip.fps, capacity=2)
    for t in range(clip.num_frames):
        builder.append(*(getattr(clip, f)[t] for f in _POSE))
        if t >= 2:
            partial = builder.reference()
            np.testing.assert_array_equal(partial.obj_qvel[: t - 1], whole.obj_qvel[: t - 1])
            np.testing.assert_array_equal(partial.points, whole.points[: t + 1])
    with pytest.raises(SequenceError, match="at least 2 frames"):
        ReferenceBuilder(scene, clip.fps).reference()


def test_refine_command(untrained_box_policy: Path, clip: Sequence, tmp_path: Path, capsys) -> None:
    source = save_sequence(clip.slice_frames(0, 30), tmp_path / "in.npz")
    out = tmp_path / "out.npz"
    command = ["refine", "--policy", str(untrained_box_policy), "--out", str(out), "--input"]
    assert main([*command, str(source)]) == 0
    refined = load_sequence(out)
    assert refined.num_frames == 30 and refined.meta["refinement"]["method"] == "hoic"
    assert "resets to the input" in capsys.readouterr().out
    bottle = save_sequence(dataclasses.replace(clip, object="bottle"), tmp_path / "bottle.npz")
    assert main([*command, str(bottle)]) != 0
    assert "trained for 'box'" in capsys.readouterr().err
    assert load_sequence(out).num_frames == 30  # the earlier output is untouched


def test_env_without_references_only_follows(clip: Sequence) -> None:
    with pytest.raises(SequenceError, match="hand_scale"):
        HOImitationEnv("box", ())
    env = HOImitationEnv("box", (), hand_scale=clip.hand_scale)
    with pytest.raises(ConfigError, match="follow"):
        env.reset()
    reference = build_reference(env.scene, clip)
    with pytest.raises(ConfigError, match="out of range"):
        env.follow(reference, clip.num_frames - 1)
    _, info = env.follow(reference, 10)
    assert info == {"sequence": -1, "frame": 10}
    *_, info = env.step(np.zeros(32))
    assert info["frame"] == 11
    shorter = build_reference(env.scene, clip.slice_frames(0, 5))
    with pytest.raises(ConfigError, match="fewer"):
        env.extend_reference(shorter)


def test_smoothing_is_scipys_savitzky_golay_frame_by_frame() -> None:
    from scipy.signal import savgol_filter

    from hoic.data.smoothing import smooth_values

    values = np.random.default_rng(0).normal(size=(40, 3))
    whole = smooth_values(values, 9, 2)
    expected = savgol_filter(values, 9, 2, axis=0, mode="interp")
    np.testing.assert_allclose(whole, expected, rtol=0, atol=1e-12)
    frames = [39, 0, 3, 20, 36]  # any frames, in any order: the values of the whole track
    np.testing.assert_array_equal(smooth_values(values, 9, 2, frames), whole[frames])


def test_a_shipped_policy_streams_exactly_its_offline_refinement() -> None:
    """The shipped policies smooth the fingers over 61 frames, more than their look-ahead (45):
    the stream waits for the first 61 frames, then gives the offline refinement bit for bit."""
    from hoic.policy.bundled_policies import bundled_policy_path

    policy = Policy.load(bundled_policy_path("box"))
    clip = load_sequence(bundled_sequences("box")[0]).slice_frames(0, 130)
    offline = refine_sequence(policy, clip).sequence
    refiner = StreamingRefiner(policy, "box", hand_scale=clip.hand_scale)
    frames, first = [], None
    for t in range(clip.num_frames):
        out = refiner.push(frame_state(clip, t), valid=bool(clip.valid_mask[t]))
        first = t if out and first is None else first
        frames += out
        if t % 3:
            refiner.prepare()  # computing ahead between pushes changes nothing
    frames += refiner.flush()
    assert first == 60 and refiner.lookahead == 45 and refiner.warmup == 61
    for name in _POSE:
        streamed = np.array([getattr(f.state, name) for f in frames])
        np.testing.assert_array_equal(streamed, getattr(offline, name), err_msg=name)
