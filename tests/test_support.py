"""Who carries the object: the compensation share and the contact support of a refinement."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hoic.data import load_sequence
from hoic.data.bundled import bundled_sequences
from hoic.evaluate.support import (
    contact_support,
    contact_support_curve,
    force_bookkeeping,
    support_per_frame,
    usable_frames,
)
from hoic.scene import build_scene

FRAMES = 30


@pytest.fixture(scope="module")
def box_scene():
    return build_scene("box")


def _still(num_frames: int = FRAMES):
    """The box held still at its first tracked pose for a second."""
    seq = load_sequence(bundled_sequences("box")[0]).slice_frames(0, num_frames)
    return dataclasses.replace(
        seq,
        obj_pos=np.repeat(seq.obj_pos[:1], num_frames, axis=0),
        obj_quat=np.repeat(seq.obj_quat[:1], num_frames, axis=0),
        gt={},
    )


def test_support_per_frame_by_hand() -> None:
    required = np.array([[0.0, 0.0, 2.0], [0.0, 0.0, 2.0], [0.0, 0.0, 2.0], [1.0, 0.0, 0.0]])
    contact = np.array([[0.0, 0.0, 1.0], [0.0, 5.0, 3.0], [0.0, 0.0, -1.0], [0.25, 9.0, 0.0]])
    # half along f*, the sideways part does not count, clipped at 1 and at 0
    np.testing.assert_allclose(support_per_frame(required, contact), [0.5, 1.0, 0.0, 0.25])
    assert support_per_frame(np.zeros((1, 3)), np.ones((1, 3)))[0] == 1.0


@pytest.mark.parametrize("fraction", [0.0, 0.3, 1.0])
def test_a_still_object_is_carried_by_what_the_contacts_give(box_scene, fraction) -> None:
    seq = _still()
    model, body = box_scene.model, box_scene.index.object_body
    weight = -float(model.body_mass[body]) * model.opt.gravity
    contact = np.tile(fraction * weight, (FRAMES, 1))
    compensation = np.tile((1.0 - fraction) * weight, (FRAMES, 1))
    seq = dataclasses.replace(
        seq, extras={"contact_force": contact, "compensation_force": compensation}
    )
    numbers = force_bookkeeping(seq, box_scene)
    assert numbers["contact_support"] == pytest.approx(fraction, abs=1e-9)
    assert numbers["comp_share"] == pytest.approx(1.0 - fraction, abs=1e-9)


def test_frames_around_resets_are_left_out(box_scene) -> None:
    seq = _still()
    reset = np.zeros(FRAMES, dtype=np.int64)
    reset[10] = 1
    weight = -float(box_scene.model.body_mass[box_scene.index.object_body]) * (
        box_scene.model.opt.gravity
    )
    contact = np.tile(weight, (FRAMES, 1))
    contact[8:13] = 0.0  # dropped around the reset: not counted
    seq = dataclasses.replace(seq, extras={"contact_force": contact, "reset": reset})
    usable = usable_frames(seq)
    assert not usable[8:13].any() and usable[:8].all() and usable[13:].all()
    curve = contact_support_curve(seq, box_scene)
    assert np.isnan(curve[8:13]).all()
    assert contact_support(seq, box_scene) == pytest.approx(1.0)


def test_kinematic_sequences_have_no_support(box_scene) -> None:
    seq = _still()
    assert contact_support_curve(seq, box_scene) is None
    numbers = force_bookkeeping(seq, box_scene)
    assert np.isnan(numbers["contact_support"]) and np.isnan(numbers["comp_share"])
