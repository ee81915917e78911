"""Hand–object contacts read from MuJoCo: orientation, frames, relative velocities, filtering."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from hoic import constants as C
from hoic.physics.contacts import (
    Aggregation,
    Contacts,
    aggregate_contacts,
    concatenate_contacts,
    hand_object_contacts,
)
from hoic.physics.penetration import penetration_depths
from hoic.scene import HandObjectState, build_scene, set_state
from hoic.scene.build import home_state

PALM_PRESS = np.array([-0.05, 0.0, 0.032])
"""Offset of the box from its home position that presses its top face 0.5 mm into the palm."""


@pytest.fixture(scope="module")
def box_scene():
    return build_scene("box")


def _palm_on_box(scene, **velocities) -> HandObjectState:
    home = home_state(scene)
    state = dataclasses.replace(home, obj_pos=home.obj_pos + PALM_PRESS)
    set_state(scene, state, **velocities)
    return state


def _palm_contacts(scene, contacts: Contacts) -> np.ndarray:
    palm = [scene.model.geom(name).id for name in C.PALM_GEOMS]
    return np.isin(contacts.hand_geom, palm)


def test_palm_pressing_down_gives_downward_normals(box_scene):
    _palm_on_box(box_scene)
    contacts = hand_object_contacts(box_scene)
    palm = _palm_contacts(box_scene, contacts)
    assert palm.sum() >= 4
    # The hand is above the box: from the hand into the object is straight down.
    np.testing.assert_allclose(contacts.normal_w[palm], [[0.0, 0.0, -1.0]] * palm.sum(), atol=1e-9)
    assert np.all(contacts.dist < 0.0)
    assert set(contacts.hand_geom) <= set(box_scene.index.hand_geoms.tolist())
    assert set(contacts.object_geom) <= set(box_scene.index.object_geoms.tolist())
    frames = np.stack([contacts.normal_w, contacts.tangent1_w, contacts.tangent2_w], axis=1)
    np.testing.assert_allclose(
        frames @ np.swapaxes(frames, 1, 2), np.broadcast_to(np.eye(3), frames.shape), atol=1e-9
    )
    np.testing.assert_allclose(np.linalg.det(frames), 1.0, atol=1e-9)
    # The box's proxy is its visual mesh, so no hand point lies deeper than the overlap; the
    # corners of the overlap polygon lie on the box's side faces (depth 0 there).
    depths = penetration_depths(box_scene, contacts)
    assert np.all(depths >= 0.0) and np.all(depths <= -contacts.dist + 1e-12)
    assert depths.max() == pytest.approx(5e-4, abs=1e-9)


def test_penetration_depth_is_the_full_overlap(box_scene):
    _palm_on_box(box_scene)
    data, body = box_scene.data, box_scene.index.object_body
    top = data.xpos[body] + np.array([0.0, 0.0, box_scene.object.box_half_size[2]])
    depth = np.array([1e-3, 4e-3, 0.0, -2e-3])  # the last two: touching, separated
    # MuJoCo's contact point is the midpoint of the overlap; the hand point lies |dist| deep.
    pos = top[None] - 0.5 * depth[:, None] * np.array([0.0, 0.0, 1.0])
    n = np.tile([0.0, 0.0, -1.0], (4, 1))
    t1 = np.tile([1.0, 0.0, 0.0], (4, 1))
    ids = np.zeros(4, dtype=np.int64)
    contacts = Contacts(pos, n, t1, np.cross(n, t1), -depth, ids, ids, np.zeros((4, 3)))
    np.testing.assert_allclose(
        penetration_depths(box_scene, contacts), np.maximum(depth, 0.0), atol=1e-12
    )


def test_swapped_geom_order_gives_the_same_contacts(box_scene):
    _palm_on_box(box_scene)
    before = hand_object_contacts(box_scene)
    data = box_scene.data
    for i in range(data.ncon):
        geom = data.contact.geom[i].copy()
        frame = data.contact.frame[i].copy()
        data.contact.geom[i] = geom[::-1]
        # MuJoCo's normal would then point from the object to the hand; the frame stays
        # right-handed with the second tangent flipped.
        data.contact.frame[i] = np.concatenate([-frame[:3], frame[3:6], -frame[6:]])
    after = hand_object_contacts(box_scene)
    for field in ("pos_w", "normal_w", "tangent1_w", "tangent2_w", "dist", "v_rel_w"):
        np.testing.assert_allclose(getattr(after, field), getattr(before, field), atol=1e-12)
    np.testing.assert_array_equal(after.hand_geom, before.hand_geom)
    np.testing.assert_array_equal(after.object_geom, before.object_geom)


def test_relative_velocity_of_a_moving_spinning_object(box_scene):
    v = np.array([0.1, -0.2, 0.05])
    omega_b = np.array([1.0, -2.0, 3.0])
    _palm_on_box(box_scene, object_velocity=np.concatenate([v, omega_b]))
    contacts = hand_object_contacts(box_scene)
    data, body = box_scene.data, box_scene.index.object_body
    rot = data.xmat[body].reshape(3, 3)
    omega_w = rot @ omega_b  # the free joint's angular velocity is body-frame
    # qvel's linear part is the velocity of the body origin (world frame).
    expected = v + np.cross(omega_w, contacts.pos_w - data.xpos[body])
    np.testing.assert_allclose(contacts.v_rel_w, expected, atol=1e-12)
    np.testing.assert_allclose(contacts.omega_rel_w, np.tile(omega_w, (contacts.count, 1)))
    # The same through MuJoCo's own object velocity.
    res = np.zeros(6)
    mujoco.mj_objectVelocity(box_scene.model, data, mujoco.mjtObj.mjOBJ_BODY, body, res, 0)
    at_com = res[3:] + np.cross(res[:3], contacts.pos_w - data.xipos[body])
    np.testing.assert_allclose(contacts.v_rel_w, at_com, atol=1e-12)


def test_relative_velocity_of_a_moving_hand(box_scene):
    hand_velocity = np.zeros(C.NUM_HAND_DOFS)
    hand_velocity[C.HAND_DOFS.index("root_x")] = 0.3
    _palm_on_box(box_scene, hand_velocity=hand_velocity)
    contacts = hand_object_contacts(box_scene)
    palm = _palm_contacts(box_scene, contacts)
    # The palm translates with the root: the object slides backwards relative to it.
    np.testing.assert_allclose(contacts.v_rel_w[palm], [[-0.3, 0.0, 0.0]] * palm.sum(), atol=1e-9)
    without = hand_object_contacts(box_scene, velocity=False)
    np.testing.assert_array_equal(without.v_rel_w, 0.0)
    np.testing.assert_array_equal(without.pos_w, contacts.pos_w)


def test_object_table_contacts_are_left_out(box_scene):
    home = home_state(box_scene)
    half_z = box_scene.object.box_half_size[2]
    table = box_scene.config.table_height
    resting = np.array([home.obj_pos[0], home.obj_pos[1], table + half_z - 5e-4])
    set_state(box_scene, dataclasses.replace(home, obj_pos=resting))
    assert box_scene.data.ncon > 0
    assert hand_object_contacts(box_scene).count == 0


def test_concatenate_contacts(box_scene):
    _palm_on_box(box_scene)
    contacts = hand_object_contacts(box_scene)
    both = concatenate_contacts([contacts, Contacts.empty(), contacts])
    assert both.count == 2 * contacts.count
    np.testing.assert_array_equal(both.pos_w[contacts.count :], contacts.pos_w)
    assert concatenate_contacts([]).count == 0


def test_aggregation_over_substeps(box_scene):
    _palm_on_box(box_scene)
    first = hand_object_contacts(box_scene)
    state = _palm_on_box(box_scene)
    set_state(
        box_scene, dataclasses.replace(state, obj_pos=state.obj_pos + np.array([0.0, 0.0, 2e-4]))
    )
    second = hand_object_contacts(box_scene)
    assert aggregate_contacts([first, second], Aggregation.LAST) is second
    assert aggregate_contacts([first, second], Aggregation.ALL).count == first.count + second.count
    merged = aggregate_contacts([first, second], Aggregation.MEAN_PER_GEOM)
    geoms = np.unique(np.concatenate([first.hand_geom, second.hand_geom]))
    np.testing.assert_array_equal(merged.hand_geom, geoms)
    palm = merged.hand_geom == box_scene.model.geom("palm_1").id
    both = concatenate_contacts([first, second])
    mask = both.hand_geom == box_scene.model.geom("palm_1").id
    np.testing.assert_allclose(merged.pos_w[palm][0], both.pos_w[mask].mean(axis=0))
    np.testing.assert_allclose(merged.dist[palm][0], both.dist[mask].mean())
    np.testing.assert_allclose(merged.normal_w[palm][0], [0.0, 0.0, -1.0], atol=1e-12)
    frames = np.stack([merged.normal_w, merged.tangent1_w, merged.tangent2_w], axis=1)
    np.testing.assert_allclose(np.linalg.det(frames), 1.0, atol=1e-12)
    assert aggregate_contacts([], Aggregation.MEAN_PER_GEOM).count == 0
