"""Scenes of every built-in object: structure, state round trip, stable stepping, camera."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from hoic import constants as C
from hoic.config import HandConfig, PDGains, SceneConfig
from hoic.rotations import quat_angle, quat_from_zxy_angles, quat_normalize
from hoic.scene import HandObjectState, build_scene, read_state, set_state


@pytest.fixture(scope="module", params=C.BUILTIN_OBJECTS)
def scene(request):
    return build_scene(request.param)


def test_scene_structure(scene):
    model, index = scene.model, scene.index
    assert model.nq == 26 + 7 and model.nv == 26 + 6 and model.nu == 26
    assert model.opt.timestep == pytest.approx(1 / 450)
    assert model.body_mass[index.object_body] == pytest.approx(scene.object.mass)
    assert len(index.object_geoms) >= 1
    np.testing.assert_array_equal(model.actuator_trnid[index.actuators, 0], index.hand_joints)
    # The principal inertia MuJoCo derived equals the asset's tensor, rotated by body_iquat.
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, model.body_iquat[index.object_body])
    rot = rot.reshape(3, 3)
    inertia = rot @ np.diag(model.body_inertia[index.object_body]) @ rot.T
    np.testing.assert_allclose(inertia, scene.object.inertia, rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(model.body_ipos[index.object_body], scene.object.com, atol=1e-9)


def _random_state(rng: np.random.Generator) -> HandObjectState:
    low, high = np.array(list(C.HAND_JOINT_RANGES.values())).T
    angles = [rng.uniform(-np.pi, np.pi), rng.uniform(-1.0, 1.0), rng.uniform(-np.pi, np.pi)]
    return HandObjectState(
        hand_root_pos=rng.uniform([-0.2, -0.2, 0.6], [0.2, 0.2, 0.9]),
        hand_root_quat=quat_from_zxy_angles(angles),
        hand_joints=rng.uniform(low, high),
        obj_pos=rng.uniform([-0.2, -0.2, 0.6], [0.2, 0.2, 0.9]),
        obj_quat=quat_normalize(rng.normal(size=4)),
    )


def test_set_state_read_state_round_trip(scene):
    rng = np.random.default_rng(3)
    for _ in range(20):
        state = _random_state(rng)
        set_state(scene, state)
        back = read_state(scene)
        np.testing.assert_allclose(back.hand_root_pos, state.hand_root_pos, atol=1e-12)
        assert quat_angle(back.hand_root_quat, state.hand_root_quat) < 1e-7
        np.testing.assert_allclose(back.hand_joints, state.hand_joints, atol=1e-12)
        np.testing.assert_allclose(back.obj_pos, state.obj_pos, atol=1e-12)
        assert quat_angle(back.obj_quat, state.obj_quat) < 1e-7
        np.testing.assert_allclose(
            scene.data.ctrl[scene.index.actuators], scene.data.qpos[scene.index.hand_qpos]
        )


def test_set_state_keeps_the_root_hinges_continuous(scene):
    set_state(scene, _random_state(np.random.default_rng(4)))
    scene.data.qpos[scene.index.root_hinge_qpos[0]] += 2 * np.pi  # one full extra turn of yaw
    mujoco.mj_forward(scene.model, scene.data)
    before = scene.data.qpos[scene.index.root_hinge_qpos].copy()
    set_state(scene, read_state(scene))
    np.testing.assert_allclose(scene.data.qpos[scene.index.root_hinge_qpos], before, atol=1e-9)


def test_two_seconds_of_random_targets_raise_no_warnings(scene):
    rng = np.random.default_rng(5)
    model, data, index = scene.model, scene.data, scene.index
    mujoco.mj_resetData(model, data)
    set_state(scene, _random_state(rng))
    home = data.qpos[index.hand_qpos].copy()
    low, high = np.array(list(C.HAND_JOINT_RANGES.values())).T
    for _ in range(20):  # a new random target every 0.1 s
        target = home.copy()
        target[:3] += rng.uniform(-0.05, 0.05, 3)
        target[3:6] += rng.uniform(-0.3, 0.3, 3)
        target[6:] = rng.uniform(low, high)
        data.ctrl[index.actuators] = target
        mujoco.mj_step(model, data, nstep=45)
    assert [w.number for w in data.warning] == [0] * len(data.warning)
    assert np.isfinite(data.qpos).all()


def _depths_mm(scene, geom_ids) -> list[float]:
    data = scene.data
    return [
        -1000.0 * c.dist
        for c in data.contact[: data.ncon]
        if c.geom1 in geom_ids or c.geom2 in geom_ids
    ]


def test_contacts_are_stiff():
    """A resting object and a finger pressing with its full torque barely penetrate."""
    # A stiff root, so that the pressing finger does not simply push the hand up.
    stiff_root = HandConfig(
        slide_gains=PDGains(5000.0, 200.0, 500.0), wrist_gains=PDGains(500.0, 20.0, 100.0)
    )
    scene = build_scene("box", SceneConfig(hand=stiff_root))
    lying = quat_from_zxy_angles([0.0, 0.0, np.pi / 2])
    table = scene.config.table_height
    thumb_up = [-1.0, 1.0, -0.9, 0.0]
    set_state(
        scene,
        HandObjectState(
            hand_root_pos=np.array([0.0, 0.0, table + 0.06]),
            hand_root_quat=np.array([1.0, 0.0, 0.0, 0.0]),
            hand_joints=np.r_[np.zeros(16), thumb_up],
            obj_pos=np.array([0.25, 0.0, table + 0.0165]),
            obj_quat=lying,
        ),
    )
    index_mcp = scene.index.actuators[C.HAND_DOFS.index("index_mcp")]
    scene.data.ctrl[index_mcp] = C.HAND_JOINT_RANGES["index_mcp"][1]
    mujoco.mj_step(scene.model, scene.data, nstep=450)
    index_geoms = [scene.model.geom(f"index_{s}").id for s in C.SEGMENTS]
    object_depths = _depths_mm(scene, scene.index.object_geoms.tolist())
    finger_depths = _depths_mm(scene, index_geoms)
    assert len(object_depths) >= 3 and len(finger_depths) >= 1
    assert max(object_depths) < 0.1
    assert abs(scene.data.actuator_force[index_mcp]) > 0.7  # N·m, most of its 1 N·m limit
    assert max(finger_depths) < 0.5
    assert [w.number for w in scene.data.warning] == [0] * len(scene.data.warning)


def test_camera_matches_the_tracker_intrinsics(scene):
    np.testing.assert_allclose(
        scene.camera_K, [[613.296, 0, 314.159], [0, 613.296, 234.363], [0, 0, 1]]
    )
    transform = scene.camera_T_cw
    centre = scene.data.cam_xpos[scene.index.camera]
    np.testing.assert_allclose(transform[:3, :3] @ centre + transform[:3, 3], 0.0, atol=1e-12)
    # The workspace lies straight ahead: positive depth, near the principal point.
    point = transform @ np.append(scene.config.workspace, 1.0)
    assert point[2] > 0.3
    u, v, _ = scene.camera_K @ (point[:3] / point[2])
    assert abs(u - 314.159) < 40 and abs(v - 234.363) < 60
