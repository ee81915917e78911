"""The scripted grasp that other tests use as a physically real motion."""

from __future__ import annotations

import mujoco
import numpy as np

from hoic.scene import build_scene
from scripted_grasp import scripted_grasp


def test_scripted_grasp_lifts_the_banana_with_its_fingers():
    scene = build_scene("banana")
    result = scripted_grasp(scene)
    assert result.warnings == 0
    assert result.hand_contacts >= 4
    assert result.lift > 0.12  # the hand's root rose 0.15 m
    palm, obj = scene.index.palm_body, scene.index.object_body
    before = scene.data.xpos[obj] - scene.data.xpos[palm]
    # One more second of holding: the banana stays in the hand.
    mujoco.mj_step(scene.model, scene.data, nstep=450)
    after = scene.data.xpos[obj] - scene.data.xpos[palm]
    assert np.linalg.norm(after - before) < 0.005
