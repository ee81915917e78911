"""The compiled reader of the simulator's contact forces on the object, against
`mj_contactForce` and against statics."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from hoic.physics.contact_forces import (
    OTHER_FORCE,
    TOTAL_FORCE,
    TOTAL_TORQUE,
    TOTALS_SIZE,
    object_contact_forces,
)
from hoic.physics.contacts import geom_roles, hand_object_contacts
from hoic.scene import build_scene, set_state
from hoic.scene.build import home_state


@pytest.fixture(scope="module")
def box_scene():
    return build_scene("box")


def _read(scene) -> tuple[np.ndarray, np.ndarray, int]:
    model, data = scene.model, scene.data
    contact = data.contact
    hand_normal = np.zeros(max(int(data.ncon), 1))
    totals = np.zeros(TOTALS_SIZE)
    com = data.xipos[scene.index.object_body].copy()
    count = object_contact_forces(
        contact.geom,
        contact.frame,
        contact.pos,
        contact.efc_address,
        contact.dim,
        contact.friction,
        data.efc_force,
        geom_roles(scene),
        model.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL,
        com,
        hand_normal,
        totals,
    )
    return hand_normal[:count], totals, count


def _reference_totals(scene) -> np.ndarray:
    """The same sums from `mj_contactForce`, contact by contact."""
    model, data = scene.model, scene.data
    roles = geom_roles(scene)
    com = data.xipos[scene.index.object_body]
    force, torque = np.zeros(3), np.zeros(3)
    local = np.zeros(6)
    for i in range(data.ncon):
        c = data.contact[i]
        if 2 not in (roles[c.geom[0]], roles[c.geom[1]]):
            continue
        mujoco.mj_contactForce(model, data, i, local)
        frame = c.frame.reshape(3, 3)
        sign = 1.0 if roles[c.geom[1]] == 2 else -1.0
        f, t = sign * frame.T @ local[:3], sign * frame.T @ local[3:]
        force += f
        torque += t + np.cross(c.pos - com, f)
    return np.concatenate([force, torque])


def test_box_resting_on_the_table_is_held_up_by_its_weight(box_scene):
    model, data = box_scene.model, box_scene.data
    home = home_state(box_scene)
    away = home.hand_root_pos + np.array([0.0, 0.0, 0.3])  # the hand well above
    table = box_scene.config.table_height
    resting = np.array(
        [home.obj_pos[0], home.obj_pos[1], table + box_scene.object.box_half_size[2]]
    )
    set_state(box_scene, dataclasses.replace(home, hand_root_pos=away, obj_pos=resting))
    data.ctrl[:26] = data.qpos[:26]
    obj = box_scene.index.object_body
    for _ in range(600):
        mujoco.mj_step(model, data)
    assert np.linalg.norm(data.cvel[obj]) < 1e-3  # at rest
    hand_normal, totals, count = _read(box_scene)
    assert count == 0 and hand_normal.shape == (0,)
    weight = -model.body_subtreemass[obj] * model.opt.gravity
    np.testing.assert_allclose(totals[TOTAL_FORCE : TOTAL_FORCE + 3], weight, rtol=1e-3, atol=1e-4)
    # All of it comes from the table, and the moments balance about the centre of mass.
    np.testing.assert_allclose(totals[OTHER_FORCE : OTHER_FORCE + 3], totals[:3])
    np.testing.assert_allclose(totals[TOTAL_TORQUE : TOTAL_TORQUE + 3], 0.0, atol=1e-4)
    np.testing.assert_allclose(totals[:6], _reference_totals(box_scene), atol=1e-10)


def test_hand_contacts_match_mj_contact_force(box_scene):
    model, data = box_scene.model, box_scene.data
    home = home_state(box_scene)
    set_state(
        box_scene, dataclasses.replace(home, obj_pos=home.obj_pos + np.array([-0.05, 0.0, 0.032]))
    )
    mujoco.mj_forward(model, data)  # constraint forces of the palm pressing into the free box
    hand_normal, totals, count = _read(box_scene)
    contacts = hand_object_contacts(box_scene)
    assert count == contacts.count >= 4
    expected = []
    local = np.zeros(6)
    roles = geom_roles(box_scene)
    for i in range(data.ncon):
        c = data.contact[i]
        if {roles[c.geom[0]], roles[c.geom[1]]} == {1, 2}:
            mujoco.mj_contactForce(model, data, i, local)
            expected.append(local[0])
    np.testing.assert_allclose(hand_normal, expected, rtol=1e-12, atol=1e-12)
    assert hand_normal.max() > 0.0
    np.testing.assert_allclose(totals[:6], _reference_totals(box_scene), atol=1e-10)
    # The palm presses down on the box: the contacts push it down.
    assert totals[TOTAL_FORCE + 2] < 0.0
