"""The surface-contact model on cases with known answers, and the frames of its target wrench."""

from __future__ import annotations

import math
from types import SimpleNamespace

import mujoco
import numpy as np
import pytest

from hoic.errors import ConfigError
from hoic.physics.audit import object_dynamics
from hoic.physics.contacts import Contacts
from hoic.physics.qp import SolverStatus, solve_residual
from hoic.physics.surface_contact import (
    ContactModel,
    RelativeVelocity,
    SurfaceContactConfig,
    TargetWrench,
    extended_points,
    object_target_wrench,
    object_velocity_w,
    physics_reward,
    pyramid_edges,
    target_wrench,
    world_inertia,
)
from hoic.rotations import quat_from_axis_angle, quat_to_matrix

MASS = 0.1
GRAVITY = np.array([0.0, 0.0, -9.81])
WEIGHT = MASS * 9.81
BELOW = np.array([0.0, 0.0, -0.02])
"""A support point 2 cm below the centre of mass (the origin)."""

SURFACE = SurfaceContactConfig()
POINT = SurfaceContactConfig(model=ContactModel.POINT)


def contacts_at(
    pos,
    normal=(0.0, 0.0, 1.0),
    tangent1=(1.0, 0.0, 0.0),
    v_rel=(0.0, 0.0, 0.0),
    omega_rel=None,
) -> Contacts:
    """One or more contacts with the given frames (rows, or one row broadcast)."""
    pos = np.atleast_2d(np.asarray(pos, dtype=np.float64))
    k = pos.shape[0]

    def rows(x):
        return np.ascontiguousarray(np.broadcast_to(np.asarray(x, dtype=np.float64), (k, 3)))

    n, t1 = rows(normal), rows(tangent1)
    omega = None if omega_rel is None else rows(omega_rel)
    ids = np.zeros(k, dtype=np.int64)
    return Contacts(pos, n, t1, np.cross(n, t1), np.zeros(k), ids, ids, rows(v_rel), omega)


def wrench(force, torque=(0.0, 0.0, 0.0), com=(0.0, 0.0, 0.0)) -> TargetWrench:
    return TargetWrench(
        np.asarray(force, dtype=np.float64),
        np.asarray(torque, dtype=np.float64),
        np.asarray(com, dtype=np.float64),
        MASS,
    )


def resting() -> TargetWrench:
    """The wrench of an object at rest: its weight, carried upwards."""
    return target_wrench(
        MASS, np.eye(3) * 1e-5, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), GRAVITY
    )


@pytest.mark.parametrize("config", [SURFACE, POINT], ids=["surface", "point"])
def test_resting_on_one_contact_is_explained(config):
    result = solve_residual(contacts_at(BELOW), resting(), config)
    assert result.status is SolverStatus.OPTIMAL
    assert result.residual_force_norm < 1e-9 and result.residual_torque_norm < 1e-9
    np.testing.assert_allclose(result.forces_w.sum(axis=0), [0.0, 0.0, WEIGHT], atol=1e-9)
    assert result.forces_w.shape == (config.points_per_contact, 3)


@pytest.mark.parametrize("config", [SURFACE, POINT], ids=["surface", "point"])
def test_pull_away_from_the_surface_is_all_residual(config):
    # The object accelerates downwards faster than gravity: only pulling could explain it.
    acc = np.array([0.0, 0.0, -15.0])
    target = target_wrench(
        MASS, np.eye(3) * 1e-5, np.zeros(3), acc, np.zeros(3), np.zeros(3), GRAVITY
    )
    result = solve_residual(contacts_at(BELOW), target, config)
    np.testing.assert_allclose(result.residual_force_w, target.force_w, atol=1e-9)
    np.testing.assert_allclose(result.residual_torque_w, 0.0, atol=1e-9)
    np.testing.assert_allclose(result.forces_w, 0.0, atol=1e-9)


def test_torque_about_the_normal_needs_the_extended_points():
    # The patch can twist up to μ·offset·weight (all load on the four outer points).
    capacity = SURFACE.friction * SURFACE.offset * WEIGHT
    target = wrench([0.0, 0.0, WEIGHT], [0.0, 0.0, 0.4 * capacity])
    surface = solve_residual(contacts_at(BELOW), target, SURFACE)
    assert surface.residual_force_norm < 1e-9 and surface.residual_torque_norm < 1e-9
    # A single point on the axis cannot produce any torque about it.
    point = solve_residual(contacts_at(BELOW), target, POINT)
    np.testing.assert_allclose(point.residual_torque_w, [0.0, 0.0, 0.4 * capacity], atol=1e-9)
    assert point.residual_force_norm < 1e-9
    # Beyond the capacity the surface model leaves a residual too.
    beyond = solve_residual(contacts_at(BELOW), wrench([0, 0, WEIGHT], [0, 0, 2 * capacity]))
    assert beyond.residual_torque_norm > 1e-2 * capacity


@pytest.mark.parametrize("config", [SURFACE, POINT], ids=["surface", "point"])
@pytest.mark.parametrize("delta", [-0.05, 0.05, 0.3])
def test_friction_cone_boundary(config, delta):
    mu = 0.5
    config = SurfaceContactConfig(model=config.model, friction=mu)
    theta = math.atan(mu) + delta  # angle of the required force from the normal
    force = np.array([math.sin(theta), 0.0, math.cos(theta)])  # tangent1 = x
    # The contact at the centre of mass: no torque arm at the contact point itself.
    result = solve_residual(contacts_at([0.0, 0.0, 0.0]), wrench(force), config)
    expected = max(0.0, math.sin(delta))  # distance from the force to the cone's edge
    assert result.residual_force_norm == pytest.approx(expected, abs=1e-9)
    assert result.residual_torque_norm < 1e-9


def test_no_contacts_leaves_the_target():
    target = wrench([0.1, 0.2, 0.9], [0.01, -0.02, 0.03])
    result = solve_residual(Contacts.empty(), target)
    assert result.status is SolverStatus.NO_CONTACTS
    np.testing.assert_array_equal(result.residual_force_w, target.force_w)
    np.testing.assert_array_equal(result.residual_torque_w, target.torque_w)
    assert result.forces_w.shape == (0, 3)


def test_no_contact_model_leaves_the_compensation():
    none = SurfaceContactConfig(model=ContactModel.NONE)
    target = wrench([0.0, 0.0, WEIGHT])
    result = solve_residual(
        contacts_at(BELOW),
        target,
        none,
        compensation_force=[0.0, 0.0, 0.3],
        compensation_torque=[0.0, 0.01, 0.0],
    )
    assert result.status is SolverStatus.NO_MODEL
    np.testing.assert_array_equal(result.residual_force_w, [0.0, 0.0, 0.3])
    np.testing.assert_array_equal(result.residual_torque_w, [0.0, 0.01, 0.0])


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_sliding_contact_gets_friction_opposing_the_slide(direction):
    slide = direction * np.array([0.05, 0.0, 0.0])  # object relative to hand, along tangent1
    result = solve_residual(contacts_at(BELOW, v_rel=slide), resting(), SURFACE)
    friction = result.forces_w.sum(axis=0)[0]
    assert friction * direction < -1e-4
    still = solve_residual(
        contacts_at(BELOW, v_rel=slide), resting(), SurfaceContactConfig(rel_weight=0.0)
    )
    # Without E_rel nothing prefers a tangential force, and the weight is carried exactly.
    assert still.residual_force_norm < 1e-9


def test_torsional_friction_is_cheap_only_against_the_twist():
    # A torque about the normal that only the patch's friction can supply (see above), with the
    # object twisting relative to the hand: the extended points slide by ω × d.
    capacity = SURFACE.friction * SURFACE.offset * WEIGHT
    target = wrench([0.0, 0.0, WEIGHT], [0.0, 0.0, 0.4 * capacity])
    against = solve_residual(contacts_at(BELOW, omega_rel=[0.0, 0.0, -2.0]), target, SURFACE)
    along = solve_residual(contacts_at(BELOW, omega_rel=[0.0, 0.0, 2.0]), target, SURFACE)
    # Friction opposing the twist costs nothing: the torque is explained exactly.
    assert against.residual_torque_norm < 1e-9 and against.objective < 1e-12
    # Friction driving the twist costs, so part of the torque is left unexplained.
    assert along.objective > 1e-6
    assert along.residual_torque_norm > 1e-3 * capacity


@pytest.mark.parametrize("config", [SURFACE, POINT], ids=["surface", "point"])
def test_pressure_costs_only_where_the_surfaces_separate(config):
    speed = 0.01
    separating = solve_residual(contacts_at(BELOW, v_rel=[0.0, 0.0, speed]), resting(), config)
    # min (F − mg)² + 2 v F gives F = mg − v: a residual of v (N·s/m · m/s) along the normal.
    np.testing.assert_allclose(separating.residual_force_w, [0.0, 0.0, speed], atol=1e-9)
    approaching = solve_residual(contacts_at(BELOW, v_rel=[0.0, 0.0, -speed]), resting(), config)
    assert approaching.residual_force_norm < 1e-9
    tangential = SurfaceContactConfig(model=config.model, rel_velocity=RelativeVelocity.TANGENTIAL)
    only_t = solve_residual(contacts_at(BELOW, v_rel=[0.0, 0.0, speed]), resting(), tangential)
    assert only_t.residual_force_norm < 1e-9


def test_extended_points_and_edges():
    contacts = contacts_at([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    points = extended_points(contacts, SURFACE).reshape(2, 5, 3)
    d = SURFACE.offset
    expected = [[0, 0, 0], [d, 0, 0], [-d, 0, 0], [0, d, 0], [0, -d, 0]]
    np.testing.assert_allclose(points[0], expected, atol=1e-15)
    np.testing.assert_allclose(points[1] - [1.0, 0.0, 0.0], expected, atol=1e-15)
    edges = pyramid_edges(contacts, 1.0)
    np.testing.assert_allclose(np.linalg.norm(edges, axis=-1), 1.0)
    np.testing.assert_allclose(edges[0, :, 2], 1 / math.sqrt(2))  # 45° from the normal at μ = 1
    result = solve_residual(contacts, resting(), SURFACE)
    np.testing.assert_allclose(result.points_w, extended_points(contacts, SURFACE), atol=1e-15)


def _tilted_body_model(fullinertia, quat) -> mujoco.MjModel:
    spec = mujoco.MjSpec()
    body = spec.worldbody.add_body(name="object", pos=[0.1, -0.2, 0.3], quat=quat)
    body.add_freejoint()
    body.explicitinertial = True
    body.mass = MASS
    body.ipos = [0.01, 0.02, -0.005]
    body.fullinertia = fullinertia
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.01], contype=0, conaffinity=0)
    return spec.compile()


def test_world_inertia_includes_the_principal_axes_rotation():
    full = [3e-5, 2.5e-5, 2e-5, 4e-6, -3e-6, 2e-6]  # xx yy zz xy xz yz: not principal
    tensor = np.array([[3e-5, 4e-6, -3e-6], [4e-6, 2.5e-5, 2e-6], [-3e-6, 2e-6, 2e-5]])
    quat = quat_from_axis_angle(np.array([1.0, 1.0, 0.0]) / math.sqrt(2), 0.7)
    model = _tilted_body_model(full, quat)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    assert abs(model.body_iquat[1, 0]) < 0.999  # MuJoCo rotated the principal axes
    rot = quat_to_matrix(data.xquat[1])
    expected = rot @ tensor @ rot.T
    np.testing.assert_allclose(
        world_inertia(model.body_inertia[1], data.ximat[1]), expected, rtol=1e-9, atol=1e-15
    )


def test_spinning_accelerating_object_gives_the_analytic_target():
    full = [3e-5, 2.5e-5, 2e-5, 4e-6, -3e-6, 2e-6]
    tensor = np.array([[3e-5, 4e-6, -3e-6], [4e-6, 2.5e-5, 2e-6], [-3e-6, 2e-6, 2e-5]])
    model = _tilted_body_model(full, [1.0, 0.0, 0.0, 0.0])
    scene = SimpleNamespace(model=model, index=SimpleNamespace(object_body=1))
    fps, frames = 30.0, 12
    t = np.arange(frames) / fps
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    omega0, alpha = 3.0, 7.0  # rad/s, rad/s², about a fixed axis
    quats = quat_from_axis_angle(axis, omega0 * t + 0.5 * alpha * t**2)
    acc = np.array([0.5, -1.0, 2.0])
    com_b = model.body_ipos[1]
    rot = quat_to_matrix(quats)
    com = np.array([0.1, 0.2, 0.3]) + 0.5 * acc * t[:, None] ** 2
    obj_pos = com - rot @ com_b  # the body origin of a centre of mass on a parabola
    force, torque, com_out = object_dynamics(scene, obj_pos, quats, fps)
    np.testing.assert_allclose(com_out, com, atol=1e-12)
    omega = (omega0 + alpha * t)[:, None] * axis
    inertia = rot @ tensor @ np.swapaxes(rot, 1, 2)
    expected_torque = np.einsum("tij,j->ti", inertia, alpha * axis) + np.cross(
        omega, np.einsum("tij,tj->ti", inertia, omega)
    )
    np.testing.assert_allclose(torque, expected_torque, rtol=1e-7, atol=1e-12)
    assert np.abs(np.cross(omega, np.einsum("tij,tj->ti", inertia, omega))).max() > 1e-5
    np.testing.assert_allclose(
        force, np.tile(MASS * (acc - model.opt.gravity), (frames, 1)), atol=1e-9
    )


def test_object_velocity_and_target_in_a_scene():
    from hoic.scene import build_scene

    scene = build_scene("banana")
    model, data, index = scene.model, scene.data, scene.index
    data.qpos[index.object_qpos[3:]] = quat_from_axis_angle(np.array([0.0, 0.6, 0.8]), 1.1)
    data.qvel[index.object_dofs] = [0.1, 0.2, -0.3, 1.0, -2.0, 0.5]
    mujoco.mj_forward(model, data)
    v_w, omega_w = object_velocity_w(scene)
    res = np.zeros(6)
    body = index.object_body
    mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, body, res, 0)
    np.testing.assert_allclose(omega_w, res[:3], atol=1e-12)
    np.testing.assert_allclose(v_w, res[3:], atol=1e-12)  # at the centre of mass
    alpha = np.array([3.0, 1.0, -2.0])
    target = object_target_wrench(scene, np.zeros(3), omega_w, alpha)
    rot = data.xmat[body].reshape(3, 3)
    inertia = rot @ scene.object.inertia @ rot.T
    np.testing.assert_allclose(
        target.torque_w, inertia @ alpha + np.cross(omega_w, inertia @ omega_w), rtol=1e-6
    )
    np.testing.assert_allclose(target.com_w, data.xpos[body] + rot @ scene.object.com)
    np.testing.assert_allclose(target.force_w, -scene.object.mass * model.opt.gravity)


def test_config_validation():
    with pytest.raises(ConfigError, match="friction"):
        SurfaceContactConfig(friction=-1.0)
    with pytest.raises(ConfigError, match="torque_weight"):
        SurfaceContactConfig(torque_weight=0.0)
    with pytest.raises(ConfigError, match="model"):
        SurfaceContactConfig(model="surface")  # type: ignore[arg-type]


def test_physics_reward():
    assert physics_reward([0.0, 0.0, 0.0], [0.0, 0.0, 0.0]) == 1.0
    value = physics_reward([0.3, 0.4, 0.0], [0.0, 0.001, 0.0], k=2.0, torque_weight=100.0)
    assert value == pytest.approx(math.exp(-2.0 * (0.5 + 0.1)))
    assert physics_reward([np.nan, 0.0, 0.0], [0.0, 0.0, 0.0]) == 0.0
