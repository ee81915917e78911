"""The rotation module against MuJoCo's own quaternion functions."""

from __future__ import annotations

import mujoco
import numpy as np

from hoic import rotations as R


def _random_quats(n: int = 500) -> np.ndarray:
    return R.quat_normalize(np.random.default_rng(1).normal(size=(n, 4)))


def test_matrix_and_product_agree_with_mujoco():
    quats = _random_quats()
    for a, b in zip(quats[:100], quats[100:200], strict=True):
        expected_mat = np.zeros(9)
        mujoco.mju_quat2Mat(expected_mat, a)
        np.testing.assert_allclose(R.quat_to_matrix(a).ravel(), expected_mat, atol=1e-12)
        expected_product = np.zeros(4)
        mujoco.mju_mulQuat(expected_product, a, b)
        np.testing.assert_allclose(R.quat_multiply(a, b), expected_product, atol=1e-12)


def test_round_trips():
    quats = _random_quats()
    np.testing.assert_allclose(R.matrix_to_quat(R.quat_to_matrix(quats)), quats, atol=1e-12)
    np.testing.assert_allclose(
        R.quat_from_zxy_angles(R.zxy_angles_from_quat(quats)), quats, atol=1e-9
    )
    identity = R.quat_multiply(quats, R.quat_conjugate(quats))
    np.testing.assert_allclose(
        R.quat_normalize(identity), np.tile([1.0, 0, 0, 0], (500, 1)), atol=1e-12
    )


def test_zxy_angles_compose_in_order():
    a, b, c = 0.4, -0.3, 1.1
    rz = R.quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), a)
    rx = R.quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), b)
    ry = R.quat_from_axis_angle(np.array([0.0, 1.0, 0.0]), c)
    expected = R.quat_normalize(R.quat_multiply(R.quat_multiply(rz, rx), ry))
    np.testing.assert_allclose(R.quat_from_zxy_angles([a, b, c]), expected, atol=1e-12)
    np.testing.assert_allclose(R.zxy_angles_from_quat(expected), [a, b, c], atol=1e-12)


def test_quat_angle():
    q = R.quat_from_axis_angle(np.array([0.0, 1.0, 0.0]), 0.7)
    assert abs(R.quat_angle(q, [1.0, 0.0, 0.0, 0.0]) - 0.7) < 1e-9
    assert abs(R.quat_angle(q, -q)) < 1e-6


def test_quat_from_rotvec():
    quats = _random_quats()
    np.testing.assert_allclose(R.quat_from_rotvec(R.quat_to_rotvec(quats)), quats, atol=1e-12)
    rng = np.random.default_rng(2)
    directions = rng.normal(size=(7, 3, 3))
    directions /= np.linalg.norm(directions, axis=-1, keepdims=True)
    rotvecs = rng.uniform(0.0, 3.0, size=(7, 3, 1)) * directions  # angles below π: no wrap
    np.testing.assert_allclose(R.quat_to_rotvec(R.quat_from_rotvec(rotvecs)), rotvecs, atol=1e-12)
    assert np.array_equal(R.quat_from_rotvec(np.zeros(3)), [1.0, 0.0, 0.0, 0.0])
    assert np.array_equal(R.quat_from_rotvec(np.zeros((2, 3))), np.tile([1.0, 0, 0, 0], (2, 1)))
    axis = np.array([0.3, -0.4, 1.2]) / 1.3
    for angle in (1e-3, 1e-6, 1e-12, 1e-100, 1e-200, 1e-300):  # the norm underflows below 1e-154
        r = angle * axis
        q = R.quat_from_rotvec(r)
        expected = np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis])
        np.testing.assert_allclose(q, expected, rtol=1e-14, atol=0.0)
        np.testing.assert_allclose(R.quat_to_rotvec(q), r, rtol=1e-14, atol=0.0)
    q = R.quat_from_rotvec([0.0, 0.7, 0.0])
    np.testing.assert_allclose(q, R.quat_from_axis_angle(np.array([0.0, 1.0, 0.0]), 0.7))


def test_quat_slerp_moves_along_the_shorter_arc() -> None:
    a = R.quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), 0.2)
    b = R.quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), 1.0)
    fractions = np.array([0.0, 0.25, 1.0])
    out = R.quat_slerp(a, b, fractions)
    np.testing.assert_allclose(R.quat_angle(out, a), [0.0, 0.2, 0.8], atol=1e-12)
    np.testing.assert_allclose(
        R.quat_angle(R.quat_slerp(a, -b, 0.5), a), 0.4, atol=1e-12
    )  # −b is b
    np.testing.assert_allclose(out[-1], b, atol=1e-12)


def test_angular_velocity_of_chosen_frames_is_that_of_the_whole_track() -> None:
    quats = _random_quats(9)
    whole = R.world_angular_velocity(quats, 30.0)
    for frames in ([0], [8], [3, 0, 8, 5]):
        np.testing.assert_array_equal(R.world_angular_velocity(quats, 30.0, frames), whole[frames])
    assert R.world_angular_velocity(quats[:1], 30.0).shape == (1, 3)
