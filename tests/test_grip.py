"""The grip prior and the pushed-out start (`hoic.envs.grip`) on the bundled box sequence: the
directions press each finger into the object, and `push_out` lifts every finger that the
tracker sank into it deeper than a held grasp's, leaving the others."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from hoic.config import HandConfig, SceneConfig
from hoic.data import load_sequence
from hoic.data.bundled import bundled_sequences
from hoic.envs.grip import GRIP_NONE, PUSH_OUT_DEPTH, GripProbe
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
