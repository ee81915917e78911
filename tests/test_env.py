"""Tests of the imitation env (`hoic.envs`)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from hoic.data import load_sequence
from hoic.data.bundled import bundled_sequences
from hoic.data.sequence import POSE_FIELDS, Sequence
from hoic.envs import ENV_ID, EnvConfig, HOImitationEnv, RewardForm, observation_size
from hoic.envs.config import ActionConfig, Curriculum, RewardConfig
from hoic.envs.kernels import ERROR_NAMES, RECORD_NAMES, object_com_velocity
from hoic.envs.reference import build_reference
from hoic.envs.reward import reward_terms
from hoic.envs.termination import check_termination
from hoic.errors import ConfigError, SequenceError
from hoic.physics.contacts import geom_roles, hand_object_contacts
from hoic.physics.qp import DualSolver
from hoic.physics.surface_contact import (
    ContactModel,
    PhysicsModel,
    SurfaceContactConfig,
    TargetWrench,
)
from hoic.rotations import (
    matrix_to_rot6d,
    quat_from_axis_angle,
    quat_multiply,
    quat_to_matrix,
    rot6d_to_matrix,
)


def gt_reference(
    object_name: str = "box", frames: int = 60, index: int = 0, start: int = 0
) -> Sequence:
    """A kinematic reference made from a bundled sequence's ground truth (frames from `start`)."""
    seq = load_sequence(bundled_sequences(object_name)[index])
    seq = dataclasses.replace(
        seq,
        **{k: seq.gt[k] for k in POSE_FIELDS},
        gt={},
        valid=None,
        meta={**seq.meta, "hand_scale": seq.gt_hand_scale},
    )
    return seq.slice_frames(start, start + frames)


@pytest.fixture(scope="module")
def box_ref() -> Sequence:
    return gt_reference()


@pytest.fixture(scope="module")
def box_env(box_ref: Sequence) -> HOImitationEnv:
    return HOImitationEnv("box", [box_ref])


def rollout(env: HOImitationEnv, seed: int, steps: int) -> tuple[list, list, list]:
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    observations, rewards, infos = [obs], [], []
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(
            np.clip(rng.normal(0, 0.1, env.action_space.shape), -1, 1)
        )
        observations.append(obs)
        rewards.append(reward)
        infos.append(info)
        if terminated or truncated:
            obs, _ = env.reset()
            observations.append(obs)
    return observations, rewards, infos


def test_check_env_passes(box_env: HOImitationEnv) -> None:
    check_env(box_env, skip_render_check=True)


def test_registered_id_builds_the_env(box_ref: Sequence) -> None:
    env = gym.make(ENV_ID, object_name="box", sequences=[box_ref])
    obs, _ = env.reset(seed=3)
    assert obs.shape == (617,)
    assert env.action_space.shape == (32,)


def test_same_seed_gives_identical_rollouts(box_env: HOImitationEnv) -> None:
    a = rollout(box_env, 7, 25)
    b = rollout(box_env, 7, 25)
    assert len(a[0]) == len(b[0])
    for x, y in zip(a[0], b[0], strict=True):
        np.testing.assert_array_equal(x, y)
    assert a[1] == b[1]
    c = rollout(box_env, 8, 25)
    assert a[1] != c[1]


def test_a_strided_action_acts_like_its_contiguous_copy(box_env: HOImitationEnv) -> None:
    rng = np.random.default_rng(3)
    actions = np.clip(rng.normal(0.0, 0.05, size=(box_env.action_space.shape[0], 2)), -1, 1)
    strided = actions[:, 0]  # a column: a view with a stride of two entries
    steps = []
    for action in (strided, np.ascontiguousarray(strided)):
        box_env.reset(options={"sequence": 0, "frame": 5})
        steps.append(box_env.step(action)[4])
    assert not strided.flags.c_contiguous
    assert steps[0] == steps[1]
    assert steps[0]["compensation_factor"] == 1.0 and steps[0]["residual_force"] > 0.0


def test_observations_finite_and_rewards_are_products(box_env: HOImitationEnv) -> None:
    observations, rewards, infos = rollout(box_env, 1, 40)
    for obs in observations:
        assert box_env.observation_space.contains(obs)
        assert np.isfinite(obs).all()
    for reward, info in zip(rewards, infos, strict=True):
        assert 0.0 <= reward <= 1.0
        assert reward == pytest.approx(info["r_hand"] * info["r_object"] * info["r_phys"])
        for key in ("r_pose", "r_joint", "r_orient", "r_vel", "r_opose", "r_ovel", "r_phys"):
            assert 0.0 <= info[key] <= 1.0


def test_authors_form_adds_physics_to_the_object_reward(box_ref: Sequence) -> None:
    reward = RewardConfig(form=RewardForm.AUTHORS)
    env = HOImitationEnv("box", [box_ref], EnvConfig(reward=reward))
    env.reset(seed=0, options={"sequence": 0, "frame": 0})
    _, r, *_, info = env.step(np.zeros(32))
    assert r == pytest.approx(info["r_hand"] * info["r_object"])
    expected = (
        0.2 * info["r_opos"] + 0.4 * info["r_orot"] + 0.1 * info["r_ovel"] + 0.5 * info["r_phys"]
    ) / 1.2
    assert info["r_object"] == pytest.approx(expected)


def test_observation_matches_its_layout(box_env: HOImitationEnv) -> None:
    obs, _ = box_env.reset(seed=0, options={"sequence": 0, "frame": 10})
    data, index = box_env.scene.data, box_env.scene.index
    rot = data.xmat[index.palm_body].reshape(3, 3)
    np.testing.assert_allclose(obs[:6], matrix_to_rot6d(rot), atol=1e-6)
    np.testing.assert_allclose(obs[6:26], data.qpos[6:26], atol=1e-6)
    ref = box_env.references[0]
    # Future frame 1: finger deltas, then the root position delta in the root frame.
    start = 127
    np.testing.assert_allclose(
        obs[start : start + 20], ref.hand_qpos[11, 6:] - data.qpos[6:26], atol=1e-5
    )
    delta = rot.T @ (ref.root_pos[11] - data.xpos[index.palm_body])
    np.testing.assert_allclose(obs[start + 20 : start + 23], delta, atol=1e-6)
    # Object angular velocity in the root frame, from MuJoCo's body-frame qvel.
    omega_w = data.xmat[index.object_body].reshape(3, 3) @ data.qvel[index.object_dofs[3:]]
    np.testing.assert_allclose(obs[124:127], rot.T @ omega_w, atol=1e-5)
    np.testing.assert_allclose(omega_w, ref.obj_omega[10], atol=1e-9)


def test_zero_residual_follows_the_ground_truth_hand() -> None:
    """Bound: hand points within 1 cm (mean) and palm within 1 cm over 15 steps (0.5 s), where
    the palm moves slower than 2 cm/s (the authors' servos trail a moving target by
    kd/kp = 0.1 s: 4 cm at the 0.4 m/s with which the first box sequence starts)."""
    truth = gt_reference(frames=1801)
    speed = np.linalg.norm(np.diff(truth.hand_root_pos, axis=0), axis=1) * truth.fps
    start = next(t for t in range(len(speed) - 16) if speed[t : t + 16].max() < 0.02)
    env = HOImitationEnv("box", [gt_reference(frames=60, start=start)])
    env.reset(options={"sequence": 0, "frame": 0})
    for _ in range(15):
        *_, terminated, truncated, info = env.step(np.zeros(32))
        assert info["hand_points"] < 0.01
        assert info["palm_position"] < 0.01
        assert info["finger_angle"] < 0.1
        assert not truncated
        if terminated:
            break


def test_lead_targets_put_the_servos_on_the_next_frame_with_the_damping_lead(
    box_ref: Sequence,
) -> None:
    lead = EnvConfig(action=ActionConfig(lead_targets=True))
    for config in (EnvConfig(), lead):
        env = HOImitationEnv("box", [box_ref], config)
        env.reset(options={"sequence": 0, "frame": 5})
        ref = env.references[0]
        env.step(np.zeros(32))
        ctrl = env.scene.data.ctrl[:26]
        if config.action.lead_targets:  # kd/kp = 0.1 s for every actuator group
            np.testing.assert_allclose(ctrl, ref.hand_qpos[6] + 0.1 * ref.hand_qvel[6])
        else:
            np.testing.assert_array_equal(ctrl, ref.hand_qpos[5])


def test_lead_targets_track_a_moving_palm_closer() -> None:
    """PD tracking of 10 s of a bundled sequence: the lead removes most of the servos' lag."""
    from hoic.refine import pd_tracking

    source = load_sequence(bundled_sequences("box")[0]).slice_frames(0, 300)
    errors = []
    for lead in (False, True):
        config = EnvConfig(action=ActionConfig(lead_targets=lead))
        tracked = pd_tracking(source, config).sequence
        gap = np.asarray(tracked.hand_root_pos) - np.asarray(source.hand_root_pos)
        errors.append(np.linalg.norm(gap, axis=1).mean())
    assert errors[1] < 0.5 * errors[0]  # measured: 6.5 mm without, 2.3 mm with


def _free_object_sequence(frames: int = 31) -> Sequence:
    """The box on a parabola, turning about world z at 0.5 rad/s; the hand 25 cm above it."""
    t = np.arange(frames) / 30.0
    obj_pos = np.array([0.0, 0.0, 0.75]) + np.outer(t, [0.05, 0.0, 0.0])
    obj_pos[:, 2] += 0.5 * 0.3 * t**2
    obj_quat = quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), 0.5 * t)
    return Sequence(
        fps=30.0,
        object="box",
        hand_root_pos=np.tile([0.0, -0.05, 1.05], (frames, 1)),
        hand_root_quat=np.tile([1.0, 0.0, 0.0, 0.0], (frames, 1)),
        hand_joints=np.zeros((frames, 20)),
        obj_pos=obj_pos,
        obj_quat=obj_quat,
    )


def test_compensation_alone_carries_a_free_object() -> None:
    env = HOImitationEnv("box", [_free_object_sequence()])
    model, data, body = env.scene.model, env.scene.data, env.scene.index.object_body
    mass = float(model.body_mass[body])
    force = mass * (np.array([0.0, 0.0, 0.3]) - model.opt.gravity)
    for compensate, bound in ((True, 0.003), (False, None)):
        env.reset(options={"sequence": 0, "frame": 0})
        errors = []
        for _ in range(29):
            rot = data.ximat[body].reshape(3, 3)
            inertia = (rot * model.body_inertia[body]) @ rot.T
            omega = np.array([0.0, 0.0, 0.5])
            torque = np.cross(omega, inertia @ omega)
            action = np.zeros(32)
            if compensate:
                action[26:29] = force / 2.5
                action[29:32] = torque / 0.125
            *_, terminated, _, info = env.step(action)
            errors.append(info["object_position"])
            assert info["num_contacts"] == 0
            if terminated:
                break
        if bound is not None:
            assert max(errors) < bound
            assert info["object_rotation"] < 0.02
        else:
            assert max(errors) > 0.03


def _reference_with(env: HOImitationEnv, **changes: np.ndarray) -> None:
    env.references = (env.references[0]._replace(**changes),)


@pytest.mark.parametrize(
    "condition",
    ["palm_position", "palm_rotation", "hand_points", "object_position", "object_rotation"],
)
def test_each_termination_condition_fires(box_ref: Sequence, condition: str) -> None:
    env = HOImitationEnv("box", [box_ref])
    ref = env.references[0]
    shift = np.array([0.15, 0.0, 0.0])
    turn = quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), 1.3)
    # Frames from 1 on leave the reference; the episode starts on the unchanged frame 0.
    if condition == "palm_position":
        points = ref.points.copy()
        points[1:, 0] += shift
        _reference_with(env, points=points)
    elif condition == "palm_rotation":
        body_quat = ref.body_quat.copy()
        body_quat[1:, 0] = quat_multiply(turn, body_quat[1:, 0])
        _reference_with(env, body_quat=body_quat)
    elif condition == "hand_points":
        points = ref.points.copy()
        points[1:, 1:] += np.array([0.12, 0.0, 0.0])
        _reference_with(env, points=points)
    elif condition == "object_position":
        obj_pos = ref.obj_pos.copy()
        obj_pos[1:] += shift
        _reference_with(env, obj_pos=obj_pos)
    else:
        obj_quat = ref.obj_quat.copy()
        obj_quat[1:] = quat_multiply(turn, obj_quat[1:])
        _reference_with(env, obj_quat=obj_quat)
    env.reset(options={"sequence": 0, "frame": 0})
    _, _, terminated, truncated, info = env.step(np.zeros(32))
    assert terminated and not truncated
    assert info["termination"] == condition


def test_unchanged_reference_does_not_terminate_at_once(box_env: HOImitationEnv) -> None:
    box_env.reset(options={"sequence": 0, "frame": 0})
    *_, terminated, _, info = box_env.step(np.zeros(32))
    assert not terminated and info["termination"] is None


def test_simulation_failure_terminates_and_is_counted(
    box_ref: Sequence, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)  # MuJoCo logs its warnings to MUJOCO_LOG.TXT in the cwd
    env = HOImitationEnv("box", [box_ref])
    env.reset(options={"sequence": 0, "frame": 0})
    env.scene.data.qvel[3] = np.nan
    obs, reward, terminated, _, info = env.step(np.zeros(32))
    assert terminated and reward == 0.0
    assert info["sim_failure"] == "nan"
    assert info["sim_failures"]["nan"] == 1
    assert np.isfinite(obs).all()
    env.reset(options={"sequence": 0, "frame": 0})
    env.scene.data.qvel[3] = 1e12  # MuJoCo's bad-velocity warning
    *_, terminated, _, info = env.step(np.zeros(32))
    assert terminated and info["sim_failures"]["nan"] + info["sim_failures"]["warning"] == 2


def test_end_of_the_sequence_truncates(box_env: HOImitationEnv) -> None:
    last = box_env.references[0].num_frames - 2
    box_env.reset(options={"sequence": 0, "frame": last})
    *_, terminated, truncated, info = box_env.step(np.zeros(32))
    assert truncated and not terminated
    assert info["frame"] == last + 1


def test_ablation_switches(box_ref: Sequence) -> None:
    no_comp = HOImitationEnv("box", [box_ref], EnvConfig(action=ActionConfig(compensation=False)))
    assert no_comp.action_space.shape == (26,)
    no_comp.reset(options={"sequence": 0, "frame": 0})
    *_, info = no_comp.step(np.zeros(26))
    assert info["r_phys"] == 1.0
    with pytest.raises(ConfigError):
        no_comp.step(np.zeros(32))

    none = HOImitationEnv(
        "box", [box_ref], EnvConfig(physics=SurfaceContactConfig(model=ContactModel.NONE))
    )
    none.reset(options={"sequence": 0, "frame": 0})
    action = np.zeros(32)
    action[26:29] = [0.4, 0.0, 0.0]
    *_, info = none.step(action)
    assert info["qp_status"] == "no_model"
    assert info["residual_force"] == pytest.approx(1.0)

    for n in (1, 10):
        env = HOImitationEnv("box", [box_ref], EnvConfig(future_frames=n))
        obs, _ = env.reset(seed=0)
        assert obs.shape == (observation_size(n),) == (127 + 98 * n,)

    point = HOImitationEnv(
        "box", [box_ref], EnvConfig(physics=SurfaceContactConfig(model=ContactModel.POINT))
    )
    assert point.config.contact_model is ContactModel.POINT


def test_ground_truth_and_mixed_hand_scales_are_refused(box_ref: Sequence) -> None:
    raw = load_sequence(bundled_sequences("box")[0]).slice_frames(0, 10)
    with pytest.raises(SequenceError, match="ground truth"):
        HOImitationEnv("box", [raw])
    other = dataclasses.replace(box_ref, meta={**box_ref.meta, "hand_scale": 0.9})
    with pytest.raises(SequenceError, match="hand_scale"):
        HOImitationEnv("box", [box_ref, other])
    with pytest.raises(SequenceError, match="object"):
        HOImitationEnv("bottle", [box_ref])


def test_curriculum_is_driven_by_the_method(box_env: HOImitationEnv) -> None:
    start = box_env.set_curriculum_iteration(0)
    assert start.k_phys == pytest.approx(0.1) and start.k_pose == pytest.approx(6.0)
    late = box_env.set_curriculum_iteration(10_000)
    assert late.k_phys == pytest.approx(0.1 * np.exp(8e-4 * 3000))
    assert late.k_joint == pytest.approx(12.0 * np.exp(-5e-4 * 3000))
    assert box_env.reward_config is late
    assert Curriculum().reward_config(RewardConfig(), 3000) == late
    box_env.reward_config = box_env.config.reward


def test_compensation_curriculum_scales_the_wrench(box_ref: Sequence) -> None:
    curriculum = Curriculum(compensation_start=10, compensation_end=30, compensation_floor=0.2)
    factors = [curriculum.compensation_factor(i) for i in (0, 10, 20, 30, 1000)]
    assert factors == pytest.approx([1.0, 1.0, 0.6, 0.2, 0.2])
    assert Curriculum().compensation_factor(10**6) == 1.0  # off by default
    env = HOImitationEnv("box", [box_ref], EnvConfig(curriculum=curriculum))
    action = np.zeros(32)
    action[26:] = 1.0
    for iteration, factor in ((0, 1.0), (20, 0.6), (40, 0.2)):
        env.set_curriculum_iteration(iteration)
        env.reset(options={"sequence": 0, "frame": 0})
        *_, info = env.step(action)
        assert info["compensation_factor"] == pytest.approx(factor)
        scales = factor * np.array([2.5] * 3 + [0.125] * 3)
        np.testing.assert_allclose(env.compensation_wrench, scales)
    for bad in ({"compensation_floor": 1.5}, {"compensation_start": -1}):
        with pytest.raises(ConfigError, match=r"Curriculum\.compensation"):
            Curriculum(**bad)


def test_compensation_in_units_of_the_objects_weight(box_ref: Sequence) -> None:
    action = ActionConfig(force_scale=1.0, torque_scale=0.5, weight_units=True)
    env = HOImitationEnv("box", [box_ref], EnvConfig(action=action))
    model, body = env.scene.model, env.scene.index.object_body
    weight = float(model.body_mass[body]) * np.linalg.norm(model.opt.gravity)
    half_diagonal = 0.5 * np.linalg.norm(env.scene.object.extents)
    env.reset(options={"sequence": 0, "frame": 0})
    env.step(np.ones(32))
    expected = [weight] * 3 + [0.5 * weight * half_diagonal] * 3
    np.testing.assert_allclose(env.compensation_wrench, expected)


def test_compiled_step_matches_the_physics_and_reward_modules(box_env: HOImitationEnv) -> None:
    """The fused post-step against the public contact reader, QP solver, reward and
    termination functions on the same state."""
    box_env.reset(options={"sequence": 0, "frame": 0})
    model, data, body = box_env.scene.model, box_env.scene.data, box_env.scene.index.object_body
    checked = 0
    for _ in range(12):
        vel0, omega0 = object_com_velocity(
            data.qvel[-6:], data.xmat[body], data.xpos[body], data.xipos[body]
        )
        *_, terminated, truncated, info = box_env.step(np.zeros(32))
        contacts = hand_object_contacts(box_env.scene)
        assert info["num_contacts"] == contacts.count
        vel, omega = object_com_velocity(
            data.qvel[-6:], data.xmat[body], data.xpos[body], data.xipos[body]
        )
        fps = box_env.config.policy_frequency
        rot = data.ximat[body].reshape(3, 3)
        inertia = (rot * model.body_inertia[body]) @ rot.T
        mean_omega = 0.5 * (omega + omega0)
        alpha = (omega - omega0) * fps
        mass = float(model.body_mass[body])
        target = TargetWrench(
            mass * ((vel - vel0) * fps - model.opt.gravity),
            inertia @ alpha + np.cross(mean_omega, inertia @ mean_omega),
            data.xipos[body].copy(),
            mass,
        )
        result = DualSolver().solve(contacts, target)
        assert info["qp_status"] == result.status.value
        assert info["residual_force"] == pytest.approx(result.residual_force_norm, abs=1e-9)
        assert info["residual_torque"] == pytest.approx(result.residual_torque_norm, abs=1e-9)
        errors = np.array([info[name] for name in ERROR_NAMES])
        relative, angle = _object_in_palm(box_env, info["frame"])
        assert info["object_in_hand_position"] == pytest.approx(relative, abs=1e-12)
        assert info["object_in_hand_rotation"] == pytest.approx(angle, abs=1e-6)
        terms = reward_terms(errors, info["r_phys"], box_env.reward_config)
        assert terms == pytest.approx({k: info[k] for k in terms}, abs=1e-12)
        assert info["termination"] == check_termination(errors, box_env.config.termination)
        if result.status.value == "optimal":
            # The DAQP path (taken when the compiled solver gives up) finds the same optimum.
            box_env._finish_with_daqp()
            at = RECORD_NAMES.index("residual_force")
            assert box_env._out.record[at] == pytest.approx(info["residual_force"], abs=1e-7)
            checked += 1
        if terminated or truncated:
            break
    assert checked > 0


def _object_in_palm(env: HOImitationEnv, frame: int) -> tuple[float, float]:
    """The distance (m) and angle (rad) between the object's pose in the palm frame and the
    reference's, in numpy."""
    data, index, ref = env.scene.data, env.scene.index, env.references[0]
    palm, body = index.palm_body, index.object_body
    rot_p = data.xmat[palm].reshape(3, 3)
    sim_pos = rot_p.T @ (data.xpos[body] - data.xpos[palm])
    ref_pos = ref.root_rot[frame].T @ (ref.obj_pos[frame] - ref.root_pos[frame])
    sim_rot = rot_p.T @ data.xmat[body].reshape(3, 3)
    ref_rot = ref.root_rot[frame].T @ ref.obj_rot[frame]
    cos = np.clip((np.trace(sim_rot.T @ ref_rot) - 1.0) / 2.0, -1.0, 1.0)
    return float(np.linalg.norm(sim_pos - ref_pos)), float(np.arccos(cos))


def test_object_in_hand_term_rewards_the_grasp_not_the_palm(box_ref: Sequence) -> None:
    """Moving hand and object together off the reference leaves the object-in-hand error at
    zero while the object position error grows; w_orel puts it into r_object."""
    env = HOImitationEnv("box", [box_ref])
    ref = env.references[0]
    shift = np.zeros((ref.num_frames, 1, 3))
    shift[1:, 0, 0] = 0.01  # frames from 1 on: palm, hand points and object 1 cm along x
    _reference_with(
        env,
        points=ref.points + shift,
        root_pos=ref.root_pos + shift[:, 0],
        obj_pos=ref.obj_pos + shift[:, 0],
    )
    env.reset(options={"sequence": 0, "frame": 0})
    *_, info = env.step(np.zeros(32))
    assert info["object_position"] > 0.005
    assert info["object_in_hand_position"] < 0.5 * info["object_position"]
    errors = np.array([info[name] for name in ERROR_NAMES])
    plain = reward_terms(errors, info["r_phys"], RewardConfig())
    with_grasp = reward_terms(errors, info["r_phys"], RewardConfig(w_orel=1.0))
    assert plain["r_object"] == pytest.approx(
        (0.6 * plain["r_opose"] + 0.1 * plain["r_ovel"]) / 0.7
    )
    assert with_grasp["r_orel"] == pytest.approx(plain["r_orel"])
    assert with_grasp["r_object"] > plain["r_object"]  # the grasp is kept: the term is high


def test_termination_tightens_in_training_only(box_ref: Sequence) -> None:
    curriculum = Curriculum(termination_end=10, termination_factor=0.25)
    env = HOImitationEnv("box", [box_ref], EnvConfig(curriculum=curriculum))
    ref = env.references[0]
    obj_pos = ref.obj_pos.copy()
    obj_pos[1:] += np.array([0.065, 0.0, 0.0])  # 6.5 cm off: inside 10 cm, outside 5 cm
    _reference_with(env, obj_pos=obj_pos)
    outcomes = {}
    for iteration, training in ((0, True), (5, True), (10, True), (10, False)):
        env.set_curriculum_iteration(iteration, training=training)
        env.reset(options={"sequence": 0, "frame": 0})
        *_, terminated, _, info = env.step(np.zeros(32))
        outcomes[(iteration, training)] = info["termination"] if terminated else None
    # thresholds 10, 5 and 2.5 cm in training; refinement keeps the base 10 cm
    assert outcomes == {
        (0, True): None,
        (5, True): "object_position",
        (10, True): "object_position",
        (10, False): None,
    }
    half = curriculum.termination_config(EnvConfig().termination, 5)
    assert half.object_position == pytest.approx(0.05) and half.object_rotation == 0.5
    with pytest.raises(ConfigError, match="termination_factor"):
        Curriculum(termination_factor=0.0)


def _simulated_forces(scene) -> tuple[np.ndarray, np.ndarray]:
    """The normal forces of the hand–object contacts (MuJoCo's order) and the total wrench of
    the object's other contacts about its centre of mass, by `mj_contactForce`."""
    model, data = scene.model, scene.data
    roles = geom_roles(scene)
    com = data.xipos[scene.index.object_body]
    normal, other = [], np.zeros(6)
    local = np.zeros(6)
    for i in range(data.ncon):
        c = data.contact[i]
        pair = {roles[c.geom[0]], roles[c.geom[1]]}
        if 2 not in pair:
            continue
        mujoco.mj_contactForce(model, data, i, local)
        if pair == {1, 2}:
            normal.append(local[0])
            continue
        sign = 1.0 if roles[c.geom[1]] == 2 else -1.0
        force = sign * c.frame.reshape(3, 3).T @ local[:3]
        other += np.concatenate([force, np.cross(c.pos - com, force)])
    return np.array(normal), other


@pytest.mark.parametrize("bound", [PhysicsModel.BOUNDED, PhysicsModel.GROUNDED])
def test_compiled_step_with_normal_forces_matches_the_solver(box_ref: Sequence, bound) -> None:
    """Both models that use the simulated normal forces: the fused post-step against the
    public solver given `mj_contactForce`'s forces, the table's wrench taken off the target."""
    config = EnvConfig(physics=SurfaceContactConfig(bound=bound))
    env = HOImitationEnv("box", [box_ref], config)
    env.reset(options={"sequence": 0, "frame": 0})
    model, data, body = env.scene.model, env.scene.data, env.scene.index.object_body
    solved = 0
    for _ in range(12):
        vel0, omega0 = object_com_velocity(
            data.qvel[-6:], data.xmat[body], data.xpos[body], data.xipos[body]
        )
        *_, terminated, truncated, info = env.step(np.zeros(32))
        normal, other = _simulated_forces(env.scene)
        contacts = dataclasses.replace(hand_object_contacts(env.scene), normal_force=normal)
        vel, omega = object_com_velocity(
            data.qvel[-6:], data.xmat[body], data.xpos[body], data.xipos[body]
        )
        fps = config.policy_frequency
        rot = data.ximat[body].reshape(3, 3)
        inertia = (rot * model.body_inertia[body]) @ rot.T
        mean_omega = 0.5 * (omega + omega0)
        mass = float(model.body_mass[body])
        target = TargetWrench(
            mass * ((vel - vel0) * fps - model.opt.gravity) - other[:3],
            inertia @ ((omega - omega0) * fps)
            + np.cross(mean_omega, inertia @ mean_omega)
            - other[3:],
            data.xipos[body].copy(),
            mass,
        )
        result = DualSolver().solve(contacts, target, config.physics)
        assert info["qp_status"] == result.status.value
        assert info["residual_force"] == pytest.approx(result.residual_force_norm, abs=1e-9)
        assert info["residual_torque"] == pytest.approx(result.residual_torque_norm, abs=1e-9)
        required = target.force_w + other[:3]
        share = np.clip(env.contact_wrench[:3] @ required / (required @ required), 0.0, 1.0)
        assert info["contact_support"] == pytest.approx(share, abs=1e-12)
        force = env.compensation_wrench[:3]
        assert info["comp_share"] == pytest.approx(np.linalg.norm(force) / (mass * 9.81))
        solved += result.status.value == "optimal"
        if terminated or truncated:
            break
    assert solved > 0


def test_reference_velocities_are_world_frame(box_env: HOImitationEnv) -> None:
    ref = box_env.references[0]
    t = 20
    rot = quat_to_matrix(ref.obj_quat)
    omega_b = ref.obj_qvel[t, 3:]
    np.testing.assert_allclose(rot[t] @ omega_b, ref.obj_omega[t], atol=1e-12)
    again = build_reference(box_env.scene, gt_reference())
    np.testing.assert_array_equal(again.points, ref.points)


def test_rot6d_round_trip() -> None:
    rng = np.random.default_rng(0)
    quat = rng.normal(size=(10, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    mats = quat_to_matrix(quat)
    np.testing.assert_allclose(rot6d_to_matrix(matrix_to_rot6d(mats)), mats, atol=1e-12)


def test_envs_sharing_a_model_step_like_separate_ones(box_ref: Sequence) -> None:
    first = HOImitationEnv("box", [box_ref])
    shared = HOImitationEnv("box", [box_ref], model=first.scene.model)
    separate = HOImitationEnv("box", [box_ref])
    assert shared.scene.model is first.scene.model
    assert shared.scene.data is not first.scene.data
    rollout(first, 3, 10)  # the other env's steps must not leak into this one's
    a, b = rollout(shared, 4, 30), rollout(separate, 4, 30)
    for x, y in zip(a[0], b[0], strict=True):
        np.testing.assert_array_equal(x, y)
