"""The physics audit of sequences: Phys. ratio on simulated ground truth and on a corrupted copy,
penetration against the visual mesh, smoothness, JSON and plot outputs, the CLI."""

from __future__ import annotations

import dataclasses
import json

import mujoco
import numpy as np
import pytest

from hoic import constants as C
from hoic.cli import main
from hoic.data import Sequence, save_sequence
from hoic.physics.audit import (
    AuditConfig,
    audit_sequence,
    format_audit_table,
)
from hoic.physics.contacts import hand_object_contacts
from hoic.physics.penetration import MeshSDF
from hoic.rotations import quat_from_axis_angle, world_angular_velocity
from hoic.scene import build_scene, frame_state, read_state, set_state
from hoic.scene.build import home_state
from scripted_grasp import scripted_grasp

FPS = 30.0
POSE_FIELDS = ("hand_root_pos", "hand_root_quat", "hand_joints", "obj_pos", "obj_quat")
SUMMARY_KEYS = {
    "frames",
    "phys_ratio",
    "phys_ratio_unit_consistent",
    "penetration_mm_mean",
    "penetration_mm_max",
    "hand_accel",
    "object_accel",
    "accel_unit",
}


def _record_grasp(scene, seconds: float = 2.0) -> dict[str, np.ndarray]:
    """Grasps the banana, then moves and turns the hand for `seconds`, recording at 30 Hz."""
    scripted_grasp(scene)
    model, data, actuators = scene.model, scene.data, scene.index.actuators
    substeps = round(1.0 / (FPS * model.opt.timestep))
    base = data.ctrl[actuators].copy()
    frames = []
    for k in range(round(seconds * FPS)):
        t = k / FPS
        target = base.copy()
        target[0] += 0.05 * np.sin(np.pi * t)
        target[2] += 0.03 * np.sin(1.4 * np.pi * t)
        target[3] += 0.3 * np.sin(0.8 * np.pi * t)
        data.ctrl[actuators] = target
        mujoco.mj_step(model, data, nstep=substeps)
        mujoco.mj_forward(model, data)
        frames.append(read_state(scene))
    return {f: np.array([getattr(s, f) for s in frames]) for f in POSE_FIELDS}


def _corrupt(gt: dict[str, np.ndarray], rng: np.random.Generator) -> dict[str, np.ndarray]:
    """A tracker-like copy: pose noise, and the hand opened off the object for a third."""
    out = {k: v.copy() for k, v in gt.items()}
    out["obj_pos"] += rng.normal(scale=0.002, size=out["obj_pos"].shape)
    out["hand_root_pos"] += rng.normal(scale=0.001, size=out["hand_root_pos"].shape)
    num = len(out["obj_pos"])
    out["hand_joints"][num // 3 : 2 * num // 3] = 0.0
    return out


@pytest.fixture(scope="module")
def banana_scene():
    return build_scene("banana")


@pytest.fixture(scope="module")
def grasp_sequence(banana_scene) -> Sequence:
    gt = _record_grasp(banana_scene)
    noisy = _corrupt(gt, np.random.default_rng(0))
    return Sequence(fps=FPS, object="banana", gt=gt, **noisy)


@pytest.fixture(scope="module")
def grasp_audit(grasp_sequence, banana_scene):
    return audit_sequence(grasp_sequence, scene=banana_scene)


def test_ground_truth_is_plausible_and_the_corrupted_input_is_not(grasp_audit):
    gt, noisy = grasp_audit.gt.summary, grasp_audit.input.summary
    assert gt.frames == noisy.frames == 60
    assert gt.phys_ratio >= 95.0
    assert gt.phys_ratio_unit_consistent >= 95.0
    assert noisy.phys_ratio <= gt.phys_ratio - 25.0
    assert noisy.phys_ratio_unit_consistent <= gt.phys_ratio_unit_consistent - 25.0
    assert noisy.penetration_mm_mean > gt.penetration_mm_mean
    assert 0.0 <= gt.penetration_mm_mean <= gt.penetration_mm_max < 2.0
    assert noisy.object_accel > gt.object_accel
    # While the fingers are lifted the hand cannot hold the banana.
    lifted = slice(25, 35)
    assert not grasp_audit.input.plausible[lifted].any()
    assert np.all(grasp_audit.gt.num_contacts > 0)


def test_table_and_json_layout(grasp_audit):
    out = grasp_audit.to_json()
    assert set(out) == SUMMARY_KEYS | {"gt"}
    assert set(out["gt"]) == SUMMARY_KEYS
    assert out["accel_unit"] == "m/s^2"
    table = format_audit_table(grasp_audit)
    assert "ground truth" in table and "Phys. ratio (%)" in table


def test_kinematic_contacts_match_mj_forward(grasp_sequence, banana_scene, grasp_audit):
    # The audit reads contacts after mj_kinematics + mj_collision; set_state runs mj_forward.
    for t in (0, 30, 59):
        set_state(banana_scene, frame_state(grasp_sequence, t))
        count = hand_object_contacts(banana_scene, velocity=False).count
        assert count == grasp_audit.input.num_contacts[t]


def _still_sequence(scene, frames: int, obj_z: np.ndarray, hand_offset: float) -> Sequence:
    home = home_state(scene)
    hand_pos = np.tile(home.hand_root_pos + np.array([0.0, 0.0, hand_offset]), (frames, 1))
    obj_pos = np.tile(home.obj_pos, (frames, 1))
    obj_pos[:, 2] = obj_z
    return Sequence(
        fps=FPS,
        object=scene.object.name,
        hand_root_pos=hand_pos,
        hand_root_quat=np.tile(home.hand_root_quat, (frames, 1)),
        hand_joints=np.zeros((frames, C.NUM_FINGER_JOINTS)),
        obj_pos=obj_pos,
        obj_quat=np.tile(home.obj_quat, (frames, 1)),
    )


def test_free_fall_is_plausible_and_hovering_is_not():
    scene = build_scene("box")
    t = np.arange(20) / FPS
    fall = _still_sequence(scene, 20, 0.8 - 0.5 * 9.81 * t**2, hand_offset=0.3)
    result = audit_sequence(fall, scene=scene)
    assert result.gt is None and result.to_json()["gt"] is None
    assert result.input.summary.phys_ratio == 100.0
    assert np.all(result.input.num_contacts == 0)
    np.testing.assert_allclose(result.input.target_force_w, 0.0, atol=1e-9)
    assert result.input.summary.object_accel == pytest.approx(9.81, rel=1e-9)
    hover = _still_sequence(scene, 20, np.full(20, 0.8), hand_offset=0.3)
    result = audit_sequence(hover, scene=scene)
    assert result.input.summary.phys_ratio == 0.0
    assert result.input.summary.penetration_mm_mean == 0.0
    weight = scene.object.mass * 9.81
    np.testing.assert_allclose(result.input.residual_force_w, [[0.0, 0.0, weight]] * 20)


def test_smoothness_of_a_constant_acceleration():
    scene = build_scene("box")
    frames, acc = 15, np.array([0.4, -0.3, 1.2])
    t = (np.arange(frames) / FPS)[:, None]
    still = _still_sequence(scene, frames, np.full(frames, 0.8), hand_offset=0.3)
    moving = dataclasses.replace(
        still,
        hand_root_pos=still.hand_root_pos + 0.5 * acc * t**2,
        obj_pos=still.obj_pos + 0.5 * acc * t**2,
    )
    summary = audit_sequence(moving, scene=scene).input.summary
    assert summary.hand_accel == pytest.approx(np.linalg.norm(acc), rel=1e-6)
    assert summary.object_accel == pytest.approx(np.linalg.norm(acc), rel=1e-9)


def test_world_angular_velocity_of_a_constant_acceleration():
    axis = np.array([2.0, -1.0, 2.0]) / 3.0
    t = np.arange(8) / FPS
    quats = quat_from_axis_angle(axis, 1.5 * t + 0.5 * 4.0 * t**2)
    omega = world_angular_velocity(quats, FPS)
    np.testing.assert_allclose(omega, (1.5 + 4.0 * t)[:, None] * axis, atol=1e-12)
    np.testing.assert_allclose(world_angular_velocity(quats[:2], FPS)[0], omega[0], atol=0.1)


def test_stricter_thresholds_lower_the_ratio(grasp_sequence, banana_scene):
    strict = AuditConfig(threshold=0.0, unit_threshold=0.0)
    result = audit_sequence(grasp_sequence, strict, scene=banana_scene)
    assert result.input.summary.phys_ratio == 0.0


def test_cli_audit_writes_json_and_plot(grasp_sequence, tmp_path, capsys):
    path = save_sequence(grasp_sequence, tmp_path / "grasp.npz")
    out_json, out_png = tmp_path / "audit.json", tmp_path / "audit.png"
    assert main(["audit", str(path), "--json", str(out_json), "--plot", str(out_png)]) == 0
    printed = capsys.readouterr().out
    assert "Phys. ratio" in printed and str(out_json) in printed
    written = json.loads(out_json.read_text())
    assert set(written) == SUMMARY_KEYS | {"gt"}
    assert written["gt"]["phys_ratio"] >= 95.0
    assert out_png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_audit_of_a_refinement_reports_who_carries_the_object(grasp_sequence, tmp_path, capsys):
    frames = grasp_sequence.num_frames
    weight = np.array([0.0, 0.0, 1.0])
    refined = dataclasses.replace(
        grasp_sequence,
        gt={},
        extras={
            "compensation_force": np.tile(0.1 * weight, (frames, 1)),
            "contact_force": np.tile(weight, (frames, 1)),
        },
    )
    path = save_sequence(refined, tmp_path / "refined.npz")
    out_json = tmp_path / "audit.json"
    assert main(["audit", str(path), "--json", str(out_json)]) == 0
    printed = capsys.readouterr().out
    assert "compensation share (refinement)" in printed and "contact support" in printed
    written = json.loads(out_json.read_text())
    assert set(written) == SUMMARY_KEYS | {"gt", "comp_share", "contact_support"}
    assert written["comp_share"] > 0.0 and 0.0 <= written["contact_support"] <= 1.0


def test_cli_audit_reports_a_bad_file(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    np.savez(bad, fps=30.0)
    assert main(["audit", str(bad)]) == 2
    assert "error" in capsys.readouterr().err


def _cube() -> tuple[np.ndarray, np.ndarray]:
    v = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    faces = np.array(
        [
            [0, 1, 3],
            [0, 3, 2],
            [4, 6, 7],
            [4, 7, 5],
            [0, 4, 5],
            [0, 5, 1],
            [2, 3, 7],
            [2, 7, 6],
            [0, 2, 6],
            [0, 6, 4],
            [1, 5, 7],
            [1, 7, 3],
        ]
    )
    return v, faces


def _cube_sdf(points: np.ndarray) -> np.ndarray:
    q = np.abs(points) - 1.0
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    return outside + np.minimum(q.max(axis=1), 0.0)


def test_mesh_sdf_of_a_cube():
    vertices, faces = _cube()
    # Orient outwards: flip faces whose normal points towards the centre.
    tri = vertices[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    inward = np.einsum("ij,ij->i", normal, tri.mean(axis=1)) < 0
    faces[inward] = faces[inward][:, ::-1]
    sdf = MeshSDF(vertices, faces)
    points = np.random.default_rng(0).uniform(-2.0, 2.0, size=(2000, 3))
    np.testing.assert_allclose(sdf(points), _cube_sdf(points), atol=1e-12)
    # Without its top face the mesh is open; points near the other faces keep their sign.
    open_sdf = MeshSDF(vertices, faces[~np.all(vertices[faces][:, :, 2] == 1.0, axis=1)])
    near = points[(points[:, 2] < 0.5) & (np.abs(_cube_sdf(points)) < 0.3)]
    assert len(near) > 100
    np.testing.assert_allclose(open_sdf(near), _cube_sdf(near), atol=1e-12)
