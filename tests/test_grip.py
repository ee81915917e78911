"""The grip prior and the pushed-out start (`hoic.envs.grip`) on the bundled box sequence: the
directions press each finger into the object, `push_out` lifts every finger that the
tracker sank into it deeper than a held grasp's, leaving the others, and with ``close`` puts
the fingers that the tracker lifted off it back on it."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from hoic.config import HandConfig, SceneConfig
from hoic.data import load_sequence
from hoic.data.bundled import bundled_sequences
from hoic.envs.grip import GRIP_NONE, HELD_DRIFT, PUSH_OUT_DEPTH, GripProbe
from hoic.evaluate.metrics import ground_truth_of
from hoic.scene.build import Scene, build_scene
from hoic.scene.state import frame_state, set_state


def _scene(hand_scale: float) -> Scene:
    return build_scene("box", SceneConfig(hand=HandConfig(scale=hand_scale)))


def _distance(scene: Scene, finger: int) -> float:
    """The signed distance (m) of a finger's nearest segment to the object."""
    index = scene.index
    geoms = index.hand_geoms[4:].reshape(5, 3)[finger]
    return min(
        mujoco.mj_geomDistance(scene.model, scene.data, g, o, GRIP_NONE, None)
        for g in geoms
        for o in index.object_geoms
    )


def test_grip_directions_press_each_finger_into_the_object():
    """Moving a finger's joints a little along its grip direction brings its nearest segment
    closer to (or deeper into) the object."""
    truth = ground_truth_of(load_sequence(bundled_sequences("box")[0]))
    scene = _scene(truth.hand_scale)
    model, data, index = scene.model, scene.data, scene.index
    probe = GripProbe(model, index)

    checked = 0
    directions = np.zeros(20)
    for t in range(0, truth.num_frames, 150):
        set_state(scene, frame_state(truth, t))
        probe.directions(data, directions)
        for finger in range(5):
            direction = directions[4 * finger : 4 * finger + 4]
            if np.linalg.norm(direction) < 0.99:
                continue
            before = _distance(scene, finger)
            data.qpos[index.finger_qpos[4 * finger : 4 * finger + 4]] += 2e-3 * direction
            mujoco.mj_kinematics(model, data)
            assert _distance(scene, finger) < before - 1e-5
            data.qpos[index.finger_qpos[4 * finger : 4 * finger + 4]] -= 2e-3 * direction
            mujoco.mj_kinematics(model, data)
            checked += 1
    assert checked >= 10


def test_push_out_lifts_sunk_fingers_and_leaves_the_others():
    sequence = load_sequence(bundled_sequences("box")[0])
    tracked = dataclasses.replace(sequence, gt={})  # the tracker's poses, with push-ins
    scene = _scene(tracked.hand_scale)
    probe = GripProbe(scene.model, scene.index)
    qpos = scene.index.finger_qpos
    depths = []
    for t in range(0, tracked.num_frames, 20):
        set_state(scene, frame_state(tracked, t))
        before = [_distance(scene, finger) for finger in range(5)]
        joints = scene.data.qpos[qpos].copy().reshape(5, 4)
        probe.push_out(scene.data, qpos)
        after = scene.data.qpos[qpos].reshape(5, 4)
        for finger in range(5):
            if before[finger] < -PUSH_OUT_DEPTH - 2e-4:
                depths.append((before[finger], _distance(scene, finger)))
            elif before[finger] > -PUSH_OUT_DEPTH:
                assert after[finger] == pytest.approx(joints[finger])
    depths = np.array(depths)
    assert len(depths) >= 50
    assert np.all(depths[:, 1] >= depths[:, 0])  # no finger goes deeper
    out = depths[:, 1] > -PUSH_OUT_DEPTH - 5e-5  # out to the depth, within the linearisation
    # most come out, not far (the others' steps would not bring them out)
    assert out.mean() > 0.75
    assert np.all(depths[out, 1] < 2e-3)  # the linearised step can overshoot a little
    assert np.median(depths[out, 1]) < -PUSH_OUT_DEPTH + 1e-4


def test_close_puts_fingers_near_the_object_onto_it_and_leaves_far_ones():
    """With ``close``, a finger the tracker lifted off the object (within `GRIP_NONE`) is closed
    onto it to the pushed-out depth; fingers farther away and fingers already on it stay."""
    sequence = load_sequence(bundled_sequences("box")[0])
    tracked = dataclasses.replace(sequence, gt={})
    scene = _scene(tracked.hand_scale)
    probe = GripProbe(scene.model, scene.index)
    qpos = scene.index.finger_qpos
    closed, kept = [], 0
    for t in range(0, tracked.num_frames, 20):
        set_state(scene, frame_state(tracked, t))
        before = [_distance(scene, finger) for finger in range(5)]
        joints = scene.data.qpos[qpos].copy().reshape(5, 4)
        probe.push_out(scene.data, qpos, close=True)
        after = scene.data.qpos[qpos].reshape(5, 4)
        for finger in range(5):
            if 2e-4 < before[finger] < GRIP_NONE - 1e-3:
                closed.append((before[finger], _distance(scene, finger)))
            elif before[finger] >= GRIP_NONE or -PUSH_OUT_DEPTH < before[finger] <= 0.0:
                assert after[finger] == pytest.approx(joints[finger])
                kept += 1
    closed = np.array(closed)
    assert len(closed) >= 20 and kept >= 50
    assert np.all(closed[:, 1] <= closed[:, 0])  # none moves away (a limit may stop one)
    onto = np.abs(closed[:, 1] + PUSH_OUT_DEPTH) < 3e-4
    assert onto.mean() > 0.75  # most reach the depth within the linearisation


def test_an_env_start_closes_the_lifted_fingers_only_with_close_start():
    """`EnvConfig.close_start` reaches the env's starts: the fingers that the reference lifted
    off the box start on it, and stay lifted without it."""
    from hoic.envs import EnvConfig, HOImitationEnv

    truth = ground_truth_of(load_sequence(bundled_sequences("box")[0]))
    frame = 300
    scene = _scene(truth.hand_scale)
    set_state(scene, frame_state(truth, frame))
    probe = GripProbe(scene.model, scene.index)
    directions = np.zeros(20)
    probe.directions(scene.data, directions)
    touching = [f for f in range(5) if _distance(scene, f) < 1e-3]
    assert len(touching) >= 2
    lifted = truth.hand_joints.copy()
    lifted[frame - 5 : frame + 5] -= 0.04 * directions  # the touching fingers lifted off
    reference = dataclasses.replace(truth, hand_joints=lifted, gt={})
    gaps = {}
    for close in (False, True):
        config = EnvConfig(push_out_start=True, close_start=close, fit_object_start=False)
        env = HOImitationEnv("box", reference, config)
        env.reset(options={"frame": frame})
        gaps[close] = np.array([_distance(env.scene, f) for f in touching])
    off = gaps[False] > 5e-4
    assert off.sum() >= 2, gaps
    assert np.all(np.abs(gaps[True][off] + PUSH_OUT_DEPTH) < 3e-4), gaps
    assert np.all(gaps[True] <= gaps[False]), gaps


def test_a_start_that_drops_the_object_fits_the_object_onto_the_hand():
    """`EnvConfig.fit_object_start`: a box that the reference puts 10 mm beside the true grasp
    falls from the pushed-out pose; the start moves it back onto the hand (within 2 mm of the
    truth) and it stays. A start that holds is left as it was."""
    from hoic.envs import EnvConfig, HOImitationEnv

    truth = ground_truth_of(load_sequence(bundled_sequences("box")[0]))
    frame, steps = 300, 75
    starts = {}
    for offset in ((0.0, 0.0, 0.0), (0.01, 0.0, 0.0), (0.0, 0.01, 0.0)):
        position = truth.obj_pos.copy()
        position[frame - 5 : frame + 5] += offset
        reference = dataclasses.replace(truth, obj_pos=position, gt={})
        for fit in (False, True):
            config = EnvConfig(push_out_start=True, fit_object_start=fit)
            env = HOImitationEnv("box", reference, config)
            env.reset(options={"frame": frame})
            data = env.scene.data
            drift = env._push_out.drift(data, steps)
            position = data.qpos[env.scene.index.object_qpos[:3]].copy()
            starts[offset, fit] = data.qpos.copy(), position, drift
    held = starts[(0.0, 0.0, 0.0), False][0]
    np.testing.assert_array_equal(starts[(0.0, 0.0, 0.0), True][0], held)
    for offset in ((0.01, 0.0, 0.0), (0.0, 0.01, 0.0)):
        assert starts[offset, False][2] >= HELD_DRIFT
        _, position, drift = starts[offset, True]
        assert drift < HELD_DRIFT
        assert np.linalg.norm(position - truth.obj_pos[frame]) < 2e-3
