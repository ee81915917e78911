"""Lost frames (``valid`` false): bridged in the reference, offline and streamed alike, marked
in the output, and not imitated."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from hoic.data import Sequence, load_sequence
from hoic.data.bundled import bundled_sequences
from hoic.envs.bridge import HELD, INTERPOLATED, MEASURED, bridge_tracks
from hoic.envs.reference import ReferenceBuilder, build_reference
from hoic.errors import SequenceError
from hoic.policy import Policy
from hoic.policy.bundled_policies import bundled_policy_path
from hoic.refine import StreamingRefiner, refine_sequence
from hoic.rotations import quat_angle, quat_from_axis_angle
from hoic.scene import build_scene
from hoic.scene.state import frame_state

FRAMES = 120
LOST = [*range(20, 21), *range(40, 43), *range(60, 76), *range(110, 120)]
"""Gaps of 1, 3 and 16 frames (longer than the default bridge of 10), and a lost end."""
_POSE = ("hand_root_pos", "hand_root_quat", "hand_joints", "obj_pos", "obj_quat")


def _lossy(clip: Sequence) -> Sequence:
    """The clip with the `LOST` frames marked lost and replaced by garbage (hand and object
    20 cm away, fingers flexed)."""
    valid = np.ones(clip.num_frames, dtype=bool)
    valid[LOST] = False
    poses = {name: np.array(getattr(clip, name)) for name in _POSE}
    poses["hand_root_pos"][LOST] += [0.0, 0.2, 0.1]
    poses["obj_pos"][LOST] += [0.2, 0.0, 0.0]
    poses["hand_joints"][LOST] = 0.5 * poses["hand_joints"][LOST]
    return dataclasses.replace(clip, valid=valid, **poses)


@pytest.fixture(scope="module")
def clip() -> Sequence:
    return load_sequence(bundled_sequences("box")[0]).slice_frames(0, FRAMES)


@pytest.fixture(scope="module")
def lossy(clip: Sequence) -> Sequence:
    return _lossy(clip)


@pytest.fixture(scope="module")
def policy(untrained_box_policy: Path) -> Policy:
    return Policy.load(untrained_box_policy)


def test_bridge_holds_then_moves_on_to_the_next_valid_frame() -> None:
    valid = np.array([False, True, False, False, False, False, True, False])
    axis = np.array([0.0, 0.0, 1.0])
    tracks = {
        "obj_pos": np.arange(8.0)[:, None] * [1.0, 0.0, 0.0],
        "obj_quat": quat_from_axis_angle(axis, 0.1 * np.arange(8.0)),
    }
    bridged, marks = bridge_tracks(tracks, valid, horizon=2)
    assert marks.tolist() == [HELD, MEASURED, HELD, HELD, INTERPOLATED, INTERPOLATED, 0, HELD]
    x = bridged["obj_pos"][:, 0]
    # before the first valid frame: its pose; frames 2-3 hold frame 1; 4-5 move from 1 to 6
    np.testing.assert_allclose(x, [1, 1, 1, 1, 1 + 5 / 3, 1 + 10 / 3, 6, 6])
    angles = quat_angle(bridged["obj_quat"], tracks["obj_quat"][0])
    np.testing.assert_allclose(angles, 0.1 * x, atol=1e-12)
    np.testing.assert_array_equal(tracks["obj_pos"][:, 0], np.arange(8.0))  # not modified
    _, held = bridge_tracks(tracks, valid, horizon=0)
    assert (held[~valid] == HELD).all()
    with pytest.raises(SequenceError, match="valid: is false in every frame"):
        bridge_tracks(tracks, np.zeros(8, dtype=bool), 2)


@pytest.mark.parametrize("windows", [(1, None), (9, 21)])
def test_a_streamed_reference_bridges_as_the_whole_input_at_once(
    lossy: Sequence, windows: tuple[int, int | None]
) -> None:
    scene = build_scene("box")
    settings = {"smoothing_window": windows[0], "finger_smoothing_window": windows[1]}
    offline = build_reference(scene, lossy, **settings, bridge_frames=4)
    builder = ReferenceBuilder(scene, lossy.fps, capacity=4, **settings, bridge_frames=4)
    for t in range(lossy.num_frames):
        pose = [getattr(lossy, name)[t] for name in _POSE]
        builder.append(*(pose if lossy.valid[t] else [None] * 5), valid=bool(lossy.valid[t]))
    streamed = builder.reference()
    for name in offline._fields:
        if name != "fps":
            np.testing.assert_array_equal(
                getattr(streamed, name), getattr(offline, name), err_msg=name
            )
    assert streamed.bridged[LOST].all() and not streamed.bridged[lossy.valid].any()
    # the garbage is gone: the lost frames' object lies between its valid neighbours
    as_is = build_reference(scene, lossy, **settings)
    true_poses = {name: lossy.gt[name] for name in _POSE}
    truth = build_reference(scene, dataclasses.replace(lossy, valid=None, **true_poses))
    error = [np.abs(r.obj_pos[LOST] - truth.obj_pos[LOST]).max() for r in (offline, as_is)]
    assert error[0] < 0.05 < error[1]


def test_lost_frames_are_not_imitated_and_are_marked(lossy: Sequence) -> None:
    """With the shipped box policy: the garbage of lost frames neither reaches the output nor
    resets the simulation; used as it is, it does both."""
    policy = Policy.load(bundled_policy_path("box"))
    refined = refine_sequence(policy, lossy)
    out = refined.sequence
    np.testing.assert_array_equal(out.valid, lossy.valid)
    marks = out.extras["bridged"]
    assert (marks[LOST] > 0).all() and (marks[lossy.valid] == 0).all()
    assert set(marks[60:76].tolist()) == {INTERPOLATED, HELD}  # longer than the bridge
    assert out.meta["refinement"]["bridged"] == len(LOST)
    assert not set(refined.reset_frames.tolist()) & set(LOST)  # the simulation ran on
    error = np.linalg.norm(out.obj_pos - lossy.gt["obj_pos"], axis=1)
    assert error[LOST].max() < 0.02
    config = dataclasses.replace(policy.env_config, bridge_frames=None)
    naive = refine_sequence(dataclasses.replace(policy, env_config=config), lossy)
    naive_error = np.linalg.norm(naive.sequence.obj_pos - lossy.gt["obj_pos"], axis=1)
    assert naive_error[LOST].max() > 0.1 and set(naive.reset_frames.tolist()) & set(LOST)
    assert (naive.sequence.extras["bridged"] == 0).all()


def test_a_stream_with_gaps_equals_the_offline_refinement(policy: Policy, lossy: Sequence) -> None:
    """Lost frames reach the stream three ways: pushed with ``valid=False``, pushed as None,
    or skipped by the next frame's index or timestamp; with the timestamps, the refiner also
    computes ahead between pushes (`prepare`), which a gap's end must undo."""
    offline = refine_sequence(policy, lossy).sequence
    for place in ("index", "timestamp"):
        refiner = StreamingRefiner(policy, "box", hand_scale=lossy.hand_scale)
        frames = []
        for t in range(FRAMES):
            at = {"index": 7 + t} if place == "index" else {"timestamp": 100.0 + t / 30.0}
            if t in range(40, 43):
                continue  # skipped: the next frame's place tells
            if t in LOST:
                pushed = frame_state(lossy, t) if t % 2 else None
                frames += refiner.push(pushed, valid=False, **at)
            else:
                frames += refiner.push(frame_state(lossy, t), **at)
            if place == "timestamp":
                refiner.prepare()
        frames += refiner.flush()
        assert [f.index for f in frames] == list(range(FRAMES))
        for name in _POSE:
            streamed = np.array([getattr(f.state, name) for f in frames])
            np.testing.assert_array_equal(streamed, getattr(offline, name), err_msg=name)
        np.testing.assert_array_equal([f.bridged for f in frames], offline.extras["bridged"])


def test_a_stream_refuses_bad_places_and_goes_on(policy: Policy, clip: Sequence) -> None:
    refiner = StreamingRefiner(policy, "box", hand_scale=clip.hand_scale, max_gap=1.0)
    with pytest.raises(SequenceError, match=r"valid \(frame 0\): is false at the stream's first"):
        refiner.push(None, timestamp=5.0, valid=False)
    refiner.push(frame_state(clip, 0), timestamp=5.0)
    refiner.push(frame_state(clip, 1), timestamp=5.0 + 1 / 30)
    cases = [
        ({"timestamp": 5.0 + 1 / 30 + 0.001}, r"timestamp \(frame 2\): .* repeats or goes back"),
        ({"timestamp": 5.0 + 2.5}, r"skips 73 frames \(2.4 s, more than max_gap\)"),
        ({"timestamp": float("nan")}, r"timestamp \(frame 2\): is nan"),
        ({"index": 2}, r"index \(frame 2\): 2: this frame has one and the stream's first"),
        ({}, r"timestamp \(frame 2\): None: this frame lacks one"),
    ]
    for place, needle in cases:
        with pytest.raises(SequenceError, match=needle):
            refiner.push(frame_state(clip, 2), **place)
    assert refiner.num_frames == 2  # every refused frame left it as it was
    refiner.push(frame_state(clip, 4), timestamp=5.0 + 4 / 30)  # frames 2-3 lost
    assert refiner.num_frames == 5
    both = StreamingRefiner(policy, "box", hand_scale=clip.hand_scale)
    both.push(frame_state(clip, 0), index=0, timestamp=0.0)
    with pytest.raises(SequenceError, match="its index 1 says frame 1"):
        both.push(frame_state(clip, 1), index=1, timestamp=0.1)
    short = StreamingRefiner(policy, "box", hand_scale=clip.hand_scale, max_frames=3)
    for t in range(3):
        short.push(frame_state(clip, t))
    with pytest.raises(SequenceError, match="frame 3 is more than the limit of 3 frames"):
        short.push(frame_state(clip, 3))
    assert short.num_frames == 3 and len(short.flush()) == 3
