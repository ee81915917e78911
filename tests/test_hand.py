"""The 26-DoF hand: structure, geometry against the authors' figures, root parametrisation."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from hoic import constants as C
from hoic.assets.hand import (
    WELL_CONDITIONED_ELEVATION,
    build_hand_spec,
    finger_axis_elevation,
    root_conditioning,
    root_hinge_angles,
    self_collision_pairs,
)
from hoic.assets.hand_geometry import AUTHORS_ZERO_POSE_TIPS_MM, FINGER_GEOMETRY
from hoic.config import HandConfig
from hoic.errors import ConfigError
from hoic.rotations import quat_from_zxy_angles, quat_normalize


@pytest.fixture(scope="module")
def hand() -> tuple[mujoco.MjModel, mujoco.MjData]:
    model = build_hand_spec().compile()
    return model, mujoco.MjData(model)


def test_dofs_joint_order_and_ranges(hand):
    model, _ = hand
    assert model.nq == model.nv == model.nu == C.NUM_HAND_DOFS == 26
    assert [model.joint(i).name for i in range(model.njnt)] == list(C.HAND_DOFS)
    assert [model.actuator(i).name for i in range(model.nu)] == list(C.HAND_DOFS)
    for name, (low, high) in C.HAND_JOINT_RANGES.items():
        joint = model.joint(name)
        assert joint.limited[0] == 1
        np.testing.assert_allclose(joint.range, [low, high])
    assert len(C.HAND_JOINTS) == 20 and len(set(C.HAND_JOINTS)) == 20
    assert model.joint("root_pitch").limited[0] == 1
    assert model.joint("root_yaw").limited[0] == model.joint("root_roll").limited[0] == 0
    assert model.opt.timestep == pytest.approx(1 / 450)


def test_zero_pose_fingertips_match_the_authors(hand):
    model, data = hand
    data.qpos[:] = 0.0
    mujoco.mj_forward(model, data)
    for finger in C.FINGERS:
        tip_mm = data.site_xpos[model.site(f"{finger}_tip").id] * 1000.0
        error = np.linalg.norm(tip_mm - AUTHORS_ZERO_POSE_TIPS_MM[finger])
        if finger == "thumb":
            # Deliberate: hoic's thumb tip is at the end of the distal capsule's axis, not inside.
            distal = data.xpos[model.body("thumb_distal").id] * 1000.0
            length = FINGER_GEOMETRY["thumb"].lengths[2]
            assert np.linalg.norm(tip_mm - distal) == pytest.approx(
                math.hypot(length, 1.39), abs=1e-6
            )
            assert error < 10.0
        else:
            assert error < 2.0, f"{finger} tip {tip_mm} mm is {error:.2f} mm off"


def test_masses_gains_and_gravity_compensation(hand):
    model, _ = hand
    assert model.body_subtreemass[model.body(C.PALM_BODY).id] == pytest.approx(0.6)
    little = model.body("little_proximal").id
    index = model.body("index_proximal").id
    assert model.body_mass[little] < model.body_mass[index]  # no 5× little-finger mass
    hand_bodies = [model.body(name).id for name in C.HAND_BODIES]
    np.testing.assert_array_equal(model.body_gravcomp[hand_bodies], 1.0)
    assert model.actuator("root_x").gainprm[0] == 50.0
    assert model.actuator("root_yaw").gainprm[0] == 5.0
    assert model.actuator("index_mcp").gainprm[0] == 1.0
    np.testing.assert_allclose(model.actuator("index_mcp").forcerange, [-1.0, 1.0])


@pytest.mark.parametrize("gravity_compensation", [True, False])
def test_gravity_compensation_keeps_the_hand_up(gravity_compensation):
    model = build_hand_spec(HandConfig(gravity_compensation=gravity_compensation)).compile()
    data = mujoco.MjData(model)
    data.qpos[2] = data.ctrl[2] = 1.0
    mujoco.mj_step(model, data, nstep=900)
    sag = 1.0 - data.qpos[2]
    if gravity_compensation:
        assert abs(sag) < 1e-3
    else:  # about m g / kp = 0.6 · 9.81 / 50 ≈ 0.12 m
        assert sag > 0.05


def test_no_self_contact_at_zero_pose_and_neighbours_collide_when_pressed(hand):
    model, data = hand
    assert model.npair == len(self_collision_pairs())
    data.qpos[:] = 0.0
    mujoco.mj_forward(model, data)
    assert data.ncon == 0
    data.qpos[model.joint("index_abd").qposadr[0]] = C.HAND_JOINT_RANGES["index_abd"][1]
    data.qpos[model.joint("middle_abd").qposadr[0]] = C.HAND_JOINT_RANGES["middle_abd"][0]
    for finger in ("index", "middle"):
        for joint in ("mcp", "pip", "dip"):
            data.qpos[model.joint(f"{finger}_{joint}").qposadr[0]] = 0.8
    mujoco.mj_forward(model, data)
    pairs = {(model.geom(c.geom1).name, model.geom(c.geom2).name) for c in data.contact}
    assert ("index_distal", "middle_distal") in pairs


def _sweep_orientations(max_elevation: float, n: int = 2000) -> np.ndarray:
    rng = np.random.default_rng(0)
    yaw = rng.uniform(-np.pi, np.pi, n)
    pitch = rng.uniform(-max_elevation, max_elevation, n)
    roll = rng.uniform(-np.pi, np.pi, n)
    return quat_from_zxy_angles(np.stack([yaw, pitch, roll], -1))


def test_root_is_well_conditioned_across_the_operating_envelope(hand):
    model, data = hand
    quats = _sweep_orientations(WELL_CONDITIONED_ELEVATION)
    np.testing.assert_array_less(
        np.abs(finger_axis_elevation(quats)), WELL_CONDITIONED_ELEVATION + 1e-9
    )
    assert root_conditioning(quats).min() > 0.36
    # Setting the hinge angles in MuJoCo reproduces every orientation of the sweep.
    for quat in quats[:200]:
        data.qpos[:] = 0.0
        data.qpos[3:6] = root_hinge_angles(quat[None])[0]
        mujoco.mj_kinematics(model, data)
        palm = quat_normalize(data.xquat[model.body(C.PALM_BODY).id])
        assert abs(abs(np.dot(palm, quat)) - 1.0) < 1e-9


def test_root_conditioning_detects_gimbal_lock():
    vertical_fingers = quat_from_zxy_angles([0.3, np.pi / 2, -0.7])
    assert root_conditioning(vertical_fingers) < 1e-6
    # The authors' X-Y-Z chain locks where the palm normal lies along world x, a pose inside
    # hoic's envelope: palm facing sideways, fingers horizontal.
    sideways = quat_from_zxy_angles([0.0, 0.0, np.pi / 2])
    assert root_conditioning(sideways) == pytest.approx(1.0)


def test_root_hinge_angles_are_continuous_through_a_full_turn():
    turn = np.linspace(0.0, 4 * np.pi, 200)
    quats = quat_from_zxy_angles(np.stack([turn, 0.2 * np.ones_like(turn), -turn], -1))
    angles = root_hinge_angles(quats)
    np.testing.assert_allclose(angles[:, 0], turn, atol=1e-9)
    np.testing.assert_allclose(angles[:, 2], -turn, atol=1e-9)
    shifted = root_hinge_angles(quats, reference=[2 * np.pi, 0.0, 0.0])
    np.testing.assert_allclose(shifted[:, 0], turn + 2 * np.pi, atol=1e-9)
    same_rotation = np.abs(np.sum(quat_from_zxy_angles(angles) * quats, axis=-1))
    np.testing.assert_allclose(same_rotation, 1.0, atol=1e-9)


def test_hand_scale_scales_lengths_and_masses(hand):
    model, data = hand
    big = build_hand_spec(HandConfig(scale=1.05)).compile()
    big_data = mujoco.MjData(big)
    data.qpos[:] = 0.0
    mujoco.mj_forward(model, data)
    mujoco.mj_forward(big, big_data)
    for finger in C.FINGERS:
        tip = f"{finger}_tip"
        np.testing.assert_allclose(
            big_data.site_xpos[big.site(tip).id], 1.05 * data.site_xpos[model.site(tip).id]
        )
    palm = model.body(C.PALM_BODY).id
    assert big.body_subtreemass[palm] == pytest.approx(1.05**3 * model.body_subtreemass[palm])
    with pytest.raises(ConfigError, match=r"hand\.scale"):
        build_hand_spec(HandConfig(scale=0.0))
