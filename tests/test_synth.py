"""The ground-truth generator: held by the hand alone, physically consistent, reproducible."""

from __future__ import annotations

import dataclasses
import json

import mujoco
import numpy as np
import pytest

from hoic import constants as C
from hoic.assets.hand import finger_axis_elevation
from hoic.benchmark.synth import PROGRAMS, GroundTruthPhysics, SynthConfig, generate_ground_truth
from hoic.benchmark.synth.generate import _Manipulator
from hoic.benchmark.synth.grasp import ContactReader, find_grasp
from hoic.benchmark.synth.physics import build_ground_truth_scene
from hoic.benchmark.synth.programs import PROGRAM_FUNCTIONS, ProgramStart
from hoic.data.validate import validate_sequence
from hoic.rotations import quat_conjugate, quat_multiply, quat_to_matrix
from hoic.scene import HandObjectState, set_state

SHORT = SynthConfig(duration=4.0)


@pytest.fixture(scope="module")
def box_truth() -> object:
    return generate_ground_truth("box", seed=3, config=SHORT)


def _replay_contacts(sequence: object) -> tuple[np.ndarray, np.ndarray]:
    """Per frame: hand–object contact count, and whether the object touches anything else."""
    physics = GroundTruthPhysics(**sequence.meta["ground_truth_physics"])
    scene = build_ground_truth_scene(sequence.object, physics, SHORT.model)
    reader = ContactReader(scene)
    hand, other = [], []
    for t in range(sequence.num_frames):
        set_state(
            scene,
            HandObjectState(
                sequence.hand_root_pos[t],
                sequence.hand_root_quat[t],
                sequence.hand_joints[t],
                sequence.obj_pos[t],
                sequence.obj_quat[t],
            ),
        )
        hand.append(reader.hand_object_count())
        other.append(reader.object_touches_other())
    return np.array(hand), np.array(other)


def test_object_is_held_by_the_hand_alone(box_truth: object) -> None:
    hand, other = _replay_contacts(box_truth)
    assert box_truth.num_frames == round(SHORT.duration * SHORT.fps) + 1
    assert np.all(hand > 0), "every frame has hand–object contact"
    assert not np.any(other), "the object touches nothing but the hand"
    table = 0.5
    assert np.all(box_truth.obj_pos[:, 2] > table + 0.05)


def test_ground_truth_is_a_valid_sequence_with_its_settings(box_truth: object) -> None:
    validate_sequence(box_truth.to_arrays())
    meta = box_truth.meta
    ranges = SHORT.perturbation
    physics = meta["ground_truth_physics"]
    for name in ("hand_scale", "friction", "contact_timeconst", "object_mass_scale"):
        low, high = getattr(ranges, name)
        assert low <= physics[name] <= high
    assert meta["hand_scale"] == physics["hand_scale"]
    assert meta["seed"] == 3
    assert json.loads(json.dumps(meta["settings"])) == json.loads(
        json.dumps(dataclasses.asdict(SHORT))
    )
    assert {p["name"] for p in meta["programs"]} <= set(PROGRAMS)
    covered = sum(p["frames"] for p in meta["programs"])
    assert covered >= box_truth.num_frames - 1
    assert box_truth.camera_K is not None and box_truth.image_size is not None


def test_same_seed_same_sequence_other_seed_other() -> None:
    config = SynthConfig(duration=1.0)
    a = generate_ground_truth("box", seed=11, config=config)
    b = generate_ground_truth("box", seed=11, config=config)
    c = generate_ground_truth("box", seed=12, config=config)
    for name in ("hand_root_pos", "hand_root_quat", "hand_joints", "obj_pos", "obj_quat"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert not np.allclose(a.obj_quat, c.obj_quat)
    assert a.meta == b.meta


def _held_box() -> tuple[_Manipulator, np.random.Generator]:
    rng = np.random.default_rng(5)
    physics = GroundTruthPhysics.sample(SHORT.perturbation, rng)
    scene = build_ground_truth_scene("box", physics, SHORT.model)
    grasp = find_grasp(scene, SHORT.grasp, np.array([0.0, 0.03, 0.8]), rng)
    return _Manipulator(scene, grasp, SHORT), rng


def test_a_finger_sunk_into_the_object_fails_the_frame() -> None:
    """A held grasp overlaps the object by its soft contacts' fraction of a millimetre; a finger
    flexed deep into it (as one that closed through the seam of two convex parts) is a failure,
    replaced like a drop."""
    from hoic.benchmark.synth.grasp import object_in_palm

    manipulator, rng = _held_box()
    scene, reader = manipulator.scene, manipulator.reader
    model, data, index = scene.model, scene.data, scene.index
    assert 0.0 < reader.deepest_overlap() <= SHORT.grasp.max_overlap
    segment = PROGRAM_FUNCTIONS["shake"](manipulator._start(), SHORT.programs, rng)
    held = object_in_palm(scene)
    warnings = manipulator._warnings()
    assert manipulator._failure(segment, held, warnings, 0) is None
    finger = next(f for f in sorted(manipulator.grasp.touching) if f < C.FINGERS.index("thumb"))
    joints = index.finger_qpos[4 * finger : 4 * finger + 4]
    data.qpos[joints] += 0.4 * manipulator.grasp.flex_direction[4 * finger : 4 * finger + 4]
    mujoco.mj_forward(model, data)
    assert reader.deepest_overlap() > SHORT.grasp.max_overlap
    failure = manipulator._failure(segment, object_in_palm(scene), warnings, 0)
    assert failure == "a finger sank into the object"


def test_no_grasp_keeps_a_finger_inside_the_object() -> None:
    """The seed whose grasp closed the ring finger through the seam of two of the banana's
    convex parts (9–11 mm deep for the whole sequence; benchmark banana_test_009 on the
    development machine) now gets another grasp."""
    truth = generate_ground_truth("banana", 2052815671, SynthConfig(duration=1.0))
    physics = GroundTruthPhysics(**truth.meta["ground_truth_physics"])
    scene = build_ground_truth_scene("banana", physics, SHORT.model)
    reader = ContactReader(scene)
    for t in range(truth.num_frames):
        state = HandObjectState(
            truth.hand_root_pos[t],
            truth.hand_root_quat[t],
            truth.hand_joints[t],
            truth.obj_pos[t],
            truth.obj_quat[t],
        )
        set_state(scene, state)
        assert reader.deepest_overlap() <= SHORT.grasp.max_overlap, t


def test_object_acceleration_matches_the_contact_wrench() -> None:
    """Newton–Euler on the held box: m a = Σ contact forces + m g, I α + ω × I ω = Σ torques."""
    manipulator, rng = _held_box()
    scene = manipulator.scene
    model, data, index = scene.model, scene.data, scene.index
    assert manipulator.run(40, rng)
    shake = PROGRAM_FUNCTIONS["shake"](manipulator._start(), SHORT.programs, rng)
    for k in range(shake.steps // 3):  # stop mid-shake, where the object accelerates
        data.ctrl[index.actuators[:3]] = shake.root_pos[k]
        mujoco.mj_step(model, data)
    mujoco.mj_forward(model, data)
    body = index.object_body
    np.testing.assert_allclose(model.body_ipos[body], 0.0, atol=1e-12)  # box: COM at the origin
    mass = model.body_mass[body]
    rotation = data.xmat[body].reshape(3, 3) @ quat_to_matrix(model.body_iquat[body])
    inertia = rotation @ np.diag(model.body_inertia[body]) @ rotation.T
    frame = data.xmat[body].reshape(3, 3)
    acc = data.qacc[index.object_dofs]
    omega = frame @ data.qvel[index.object_dofs[3:]]
    alpha = frame @ acc[3:]
    force, torque = mass * model.opt.gravity.copy(), np.zeros(3)
    objects = set(index.object_geoms.tolist())
    touching, magnitude = 0, 0.0
    for k in range(data.ncon):
        contact = data.contact[k]
        if contact.geom1 not in objects and contact.geom2 not in objects:
            continue
        touching += 1
        local = np.zeros(6)
        mujoco.mj_contactForce(model, data, k, local)
        axes = contact.frame.reshape(3, 3).T
        sign = 1.0 if contact.geom2 in objects else -1.0  # the force acts on geom2
        f, tau = sign * axes @ local[:3], sign * axes @ local[3:]
        force += f
        torque += np.cross(contact.pos - data.xipos[body], f) + tau
        magnitude += np.linalg.norm(f)
    assert touching >= 2
    assert np.linalg.norm(mass * acc[:3]) > 0.1 * mass * 9.81, "the shake accelerates the box"
    # Agreement up to the constraint solver's tolerance, relative to the squeeze forces.
    np.testing.assert_allclose(mass * acc[:3], force, atol=1e-5 * magnitude)
    expected = inertia @ alpha + np.cross(omega, inertia @ omega)
    np.testing.assert_allclose(expected, torque, atol=1e-5 * magnitude * 0.05)


def test_programs_respect_their_limits() -> None:
    manipulator, rng = _held_box()
    limits = SHORT.programs
    dt = manipulator.scene.model.opt.timestep
    for name, program in PROGRAM_FUNCTIONS.items():
        for _ in range(10):
            segment = program(manipulator._start(), limits, rng)
            if segment is None:
                continue
            assert segment.name == name
            assert segment.steps % manipulator.steps_per_frame == 0
            velocity = np.diff(segment.root_pos, axis=0) / dt
            acceleration = np.diff(velocity, axis=0) / dt
            assert np.linalg.norm(velocity, axis=1).max() <= limits.max_speed * 1.01 + 0.5
            if name in ("translate", "hold", "regrasp"):
                assert np.linalg.norm(velocity, axis=1).max() <= limits.max_speed * 1.01
            if name == "shake":
                assert np.linalg.norm(acceleration, axis=1).max() <= limits.max_shake_accel
            turn = quat_multiply(segment.root_quat[1:], quat_conjugate(segment.root_quat[:-1]))
            rate = 2 * np.arccos(np.clip(np.abs(turn[:, 0]), 0, 1)) / dt
            assert rate.max() <= limits.max_angular_speed * 1.01
            elevation = np.abs(finger_axis_elevation(segment.root_quat))
            assert elevation.max() <= limits.max_finger_elevation + 1e-9


def test_regrasp_lifts_one_finger_at_a_time() -> None:
    manipulator, rng = _held_box()
    start: ProgramStart = manipulator._start()
    segment = PROGRAM_FUNCTIONS["regrasp"](start, SHORT.programs, rng)
    assert segment is not None
    moved = np.abs(segment.fingers - start.fingers).reshape(segment.steps, 5, 4).max(axis=2) > 1e-6
    assert moved.sum(axis=1).max() == 1, "never two fingers off at once"
    assert not moved[:, C.FINGERS.index("thumb")].any()
    np.testing.assert_allclose(segment.fingers[-1], start.fingers, atol=1e-12)


def test_a_recorded_frame_is_one_state_of_the_simulation() -> None:
    """After `mj_step`, MuJoCo's body poses still belong to the state before the step; the
    recorded palm must be the palm of the recorded joint angles, not one substep behind."""
    from hoic.benchmark.synth.generate import _Recording

    manipulator, _ = _held_box()
    scene = manipulator.scene
    model, data, index = scene.model, scene.data, scene.index
    data.qvel[index.hand_dofs[:3]] = (0.4, -0.3, 0.2)  # the hand moves at 0.5 m/s
    mujoco.mj_step(model, data)
    recording = _Recording()
    recording.append(scene)
    check = mujoco.MjData(model)
    check.qpos[:] = data.qpos
    mujoco.mj_kinematics(model, check)
    np.testing.assert_allclose(recording.root_pos[0], check.xpos[index.palm_body], atol=1e-12)
    np.testing.assert_allclose(recording.root_quat[0], check.xquat[index.palm_body], atol=1e-12)
    np.testing.assert_array_equal(recording.servo_targets[0], data.ctrl[index.actuators])


@pytest.mark.slow
def test_ground_truth_passes_its_own_physics_audit() -> None:
    """The generator's truth is physical by the audit's measure (both criteria), and every
    frame carries the servo targets that made it."""
    from hoic.benchmark.splits import sequence_seed
    from hoic.physics.audit import audit_sequence

    config = SynthConfig(duration=15.0)
    for name in C.BUILTIN_OBJECTS:
        truth = generate_ground_truth(name, sequence_seed(0, name, "test", 4), config)
        summary = audit_sequence(truth).input.summary
        assert summary.phys_ratio >= 95.0, name
        assert summary.phys_ratio_unit_consistent >= 95.0, name
        targets = truth.extras["servo_targets"]
        assert targets.shape == (truth.num_frames, C.NUM_HAND_DOFS)
        # the root follows its targets closely (3000 N/m): within 2 cm even in a shake
        assert np.abs(targets[:, :3] - truth.hand_root_pos).max() < 0.02, name


def test_the_worlds_friction_lies_inside_the_audits_contact_model() -> None:
    """Every force and torsion that the ground truth's elliptic condim-4 cone allows (μ up to
    the drawn range's top, the torsional coefficient) is explained exactly by the Phys. ratio's
    contact patch; the former range (μ up to 1.3) and MuJoCo's default torsion (5 mm) are not."""
    from hoic.physics.contacts import Contacts
    from hoic.physics.qp import DualSolver
    from hoic.physics.surface_contact import PHYS_RATIO_CONTACT, TargetWrench

    config = SynthConfig()
    ids = np.zeros(1, dtype=np.int64)
    contact = Contacts(
        pos_w=np.zeros((1, 3)),
        normal_w=np.array([[0.0, 0.0, 1.0]]),
        tangent1_w=np.array([[1.0, 0.0, 0.0]]),
        tangent2_w=np.array([[0.0, 1.0, 0.0]]),
        dist=np.zeros(1),
        hand_geom=ids,
        object_geom=ids,
        v_rel_w=np.zeros((1, 3)),
    )
    directions = np.random.default_rng(0).normal(size=(200, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    solver = DualSolver()

    def largest_residual(mu: float, torsion: float) -> float:
        """Over points of the cone's surface at a normal force of 1 N (N + N·m)."""
        largest = 0.0
        for u in directions:
            force = np.array([mu * u[0], mu * u[1], 1.0])
            torque = np.array([0.0, 0.0, torsion * u[2]])  # about the contact point
            target = TargetWrench(force, torque, np.zeros(3), 1.0)
            result = solver.solve(contact, target, PHYS_RATIO_CONTACT)
            residual = np.linalg.norm(result.residual_force_w)
            largest = max(largest, residual + np.linalg.norm(result.residual_torque_w))
        return largest

    mu = config.perturbation.friction[1]
    assert largest_residual(mu, config.model.torsional_friction) < 1e-9
    assert largest_residual(1.3, config.model.torsional_friction) > 0.1
    assert largest_residual(mu, 0.005) > 1e-3
