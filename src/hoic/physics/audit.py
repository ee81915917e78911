"""The physics audit of a kinematic sequence: how physically plausible is each frame?

For every frame the hand and object are put in the frame's pose (no simulation), MuJoCo's contacts
between them are read, and the object's motion is differentiated at the sequence's frame rate
(central differences, second-order one-sided at the ends) to get the wrench it requires about its
centre of mass. The surface-contact model then says how much of that wrench the contacts cannot
explain.

Metrics (see docs/physics.md for the choices):

- Phys. ratio, as the authors computed it: a frame is plausible when
  (‖f_res‖ + ‖τ_res‖) / m < 0.01 (N and N·m per kg, mixed units), with 5 points per contact at
  ±2.5 mm, μ = 1, torque weight 1 and no E_rel.
- Unit-consistent Phys. ratio: plausible when ‖f_res‖/(m‖g‖) + ‖τ_res‖/(m‖g‖L) < 0.01, i.e. the
  residual is below 1 % of the object's weight (the torque measured as a weight at the arm L,
  half the diagonal of the object's bounding box), with the QP's torque weight 1/L² so that it
  minimises the same normalised residual.
- Penetration: the depth of each contact's hand point inside the visual mesh
  (`hoic.physics.penetration`); per frame the mean over its contacts (0 without contacts), then
  the mean over frames; the maximum is over all contacts of all frames. mm.
- Smoothness: the mean norm of the acceleration of the 21 hand points (16 body origins and the 5
  fingertip sites) and of the object's centre of mass, by central differences, m/s².
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from hoic.physics.contacts import cross, geom_roles, hand_object_contacts
from hoic.physics.penetration import hand_surface_points, object_sdf
from hoic.physics.qp import DualSolver
from hoic.physics.surface_contact import (
    PHYS_RATIO_CONTACT,
    SurfaceContactConfig,
    TargetWrench,
)
from hoic.rotations import (
    quat_normalize,
    quat_to_matrix,
    world_angular_velocity,
)
from hoic.scene.state import motion_qpos, read_hand_points

if TYPE_CHECKING:
    from pathlib import Path

    from hoic.data.sequence import Sequence
    from hoic.scene.build import Scene

logger = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]

ACCEL_UNIT = "m/s^2"
_POSE_FIELDS = ("hand_root_pos", "hand_root_quat", "hand_joints", "obj_pos", "obj_quat")


@dataclass(frozen=True)
class AuditConfig:
    """Settings of the physics audit.

    Attributes:
        contact: The contact model of the Phys. ratio (the authors' evaluation setting).
        threshold: Plausibility threshold on (‖f_res‖ + ‖τ_res‖)/m ((N + N·m)/kg).
        unit_threshold: Plausibility threshold on ‖f_res‖/(m‖g‖) + ‖τ_res‖/(m‖g‖L) (-).
    """

    contact: SurfaceContactConfig = PHYS_RATIO_CONTACT
    threshold: float = 0.01
    unit_threshold: float = 0.01


@dataclass(frozen=True)
class AuditSummary:
    """The sequence-level numbers of an audit.

    Attributes:
        frames: Number of frames.
        phys_ratio: Plausible frames, the authors' criterion (%).
        phys_ratio_unit_consistent: Plausible frames, the unit-consistent criterion (%).
        penetration_mm_mean: Mean over frames of the per-frame mean penetration (mm).
        penetration_mm_max: Deepest penetration of any contact (mm).
        hand_accel: Mean acceleration norm of the 21 hand points (m/s²).
        object_accel: Mean acceleration norm of the object's centre of mass (m/s²).
        accel_unit: Unit of the accelerations, ``"m/s^2"``.
    """

    frames: int
    phys_ratio: float
    phys_ratio_unit_consistent: float
    penetration_mm_mean: float
    penetration_mm_max: float
    hand_accel: float
    object_accel: float
    accel_unit: str = ACCEL_UNIT

    def to_json(self) -> dict[str, Any]:
        """Returns the summary as a JSON-ready dict."""
        return {
            "frames": self.frames,
            "phys_ratio": self.phys_ratio,
            "phys_ratio_unit_consistent": self.phys_ratio_unit_consistent,
            "penetration_mm_mean": self.penetration_mm_mean,
            "penetration_mm_max": self.penetration_mm_max,
            "hand_accel": self.hand_accel,
            "object_accel": self.object_accel,
            "accel_unit": self.accel_unit,
        }


@dataclass(frozen=True)
class MotionAudit:
    """Per-frame results of one motion (T frames) and their summary.

    Attributes:
        residual_force_w: Residual force (T, 3), N, world (the Phys. ratio's model).
        residual_torque_w: Residual torque about the centre of mass (T, 3), N·m, world.
        target_force_w: Required force f* = m(a − g) (T, 3), N.
        target_torque_w: Required torque τ* (T, 3), N·m.
        score: (‖f_res‖ + ‖τ_res‖)/m (T,), (N + N·m)/kg.
        unit_score: ‖f_res‖/(m‖g‖) + ‖τ_res‖/(m‖g‖L) from the unit-consistent solve (T,), -.
        plausible: score < threshold (T,).
        plausible_unit: unit_score < unit_threshold (T,).
        num_contacts: Hand–object contacts (T,).
        penetration_mm: Mean penetration over the frame's contacts, 0 without contacts (T,), mm.
        penetration_max_mm: Deepest contact of the frame, 0 without contacts (T,), mm.
        summary: The sequence-level numbers.
    """

    residual_force_w: FloatArray
    residual_torque_w: FloatArray
    target_force_w: FloatArray
    target_torque_w: FloatArray
    score: FloatArray
    unit_score: FloatArray
    plausible: NDArray[np.bool_]
    plausible_unit: NDArray[np.bool_]
    num_contacts: NDArray[np.int64]
    penetration_mm: FloatArray
    penetration_max_mm: FloatArray
    summary: AuditSummary


@dataclass(frozen=True)
class SequenceAudit:
    """The audit of a sequence: its input motion and, when present, its ground truth.

    Attributes:
        object: Object asset name.
        fps: Frame rate (Hz).
        input: The audit of the sequence's pose fields.
        gt: The audit of its ``gt_*`` fields, or None without a complete ground truth.
    """

    object: str
    fps: float
    input: MotionAudit
    gt: MotionAudit | None

    def to_json(self) -> dict[str, Any]:
        """Returns the summary in the `hoic audit --json` layout."""
        out = self.input.summary.to_json()
        out["gt"] = None if self.gt is None else self.gt.summary.to_json()
        return out


@dataclass(frozen=True)
class Motion:
    """Hand and object poses per frame, in the sequence format's terms (T frames).

    Attributes:
        hand_root_pos: (T, 3), m, world.
        hand_root_quat: (T, 4), wxyz.
        hand_joints: (T, 20), rad, `constants.HAND_JOINTS` order.
        obj_pos: Object body origin (T, 3), m, world.
        obj_quat: (T, 4), wxyz.
    """

    hand_root_pos: FloatArray
    hand_root_quat: FloatArray
    hand_joints: FloatArray
    obj_pos: FloatArray
    obj_quat: FloatArray


def _derivative(x: FloatArray, fps: float) -> FloatArray:
    """Central differences along axis 0, second-order one-sided at the ends (first-order for
    two frames), times `fps`; exact for quadratics from three frames on."""
    if x.shape[0] < 2:
        return np.zeros_like(x)
    return np.gradient(x, axis=0, edge_order=2 if x.shape[0] >= 3 else 1) * fps


def object_dynamics(
    scene: Scene, obj_pos: FloatArray, obj_quat: FloatArray, fps: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Returns the target wrench of an object trajectory: f* (T, 3), τ* (T, 3), centre of mass
    (T, 3), all world frame (N, N·m, m).

    The centre of mass moves with the body pose (`body_ipos`), its acceleration comes from
    central differences; ω from `world_angular_velocity`, α = dω/dt; the inertia in world axes is
    the principal inertia rotated by `body_iquat` and the object's orientation.
    """
    model, body = scene.model, scene.index.object_body
    mass = float(model.body_mass[body])
    rot = quat_to_matrix(quat_normalize(obj_quat))
    com = obj_pos + rot @ model.body_ipos[body]
    acc = _derivative(_derivative(com, fps), fps)
    omega = world_angular_velocity(obj_quat, fps)
    alpha = _derivative(omega, fps)
    principal_rot = rot @ quat_to_matrix(model.body_iquat[body])
    inertia = (principal_rot * model.body_inertia[body]) @ np.swapaxes(principal_rot, -1, -2)
    force = mass * (acc - model.opt.gravity)
    i_omega = np.einsum("tij,tj->ti", inertia, omega)
    torque = np.einsum("tij,tj->ti", inertia, alpha) + cross(omega, i_omega)
    return force, torque, com


def characteristic_length(scene: Scene) -> float:
    """Half the diagonal of the object's visual bounding box (m): the arm of the unit-consistent
    torque criterion."""
    return 0.5 * float(np.linalg.norm(scene.object.extents))


def audit_motion(
    scene: Scene,
    motion: Motion,
    fps: float,
    config: AuditConfig | None = None,
) -> MotionAudit:
    """Audits one motion in a scene (moves the scene's hand and object; no simulation).

    Args:
        scene: A scene of the motion's object; its state is overwritten.
        motion: Poses per frame (the sequence format's fields).
        fps: Frame rate (Hz).
        config: Audit settings.
    """
    config = config or AuditConfig()
    model, data, index = scene.model, scene.data, scene.index
    num = motion.obj_pos.shape[0]
    body = index.object_body
    mass = float(model.body_mass[body])
    gravity = float(np.linalg.norm(model.opt.gravity))
    length = characteristic_length(scene)
    unit_contact = replace(config.contact, torque_weight=1.0 / (length * length))

    hand_qpos, obj_qpos = motion_qpos(
        scene,
        motion.hand_root_pos,
        motion.hand_root_quat,
        motion.hand_joints,
        motion.obj_pos,
        motion.obj_quat,
    )
    force, torque, com = object_dynamics(scene, motion.obj_pos, motion.obj_quat, fps)

    roles = geom_roles(scene)
    sdf = object_sdf(scene.object)
    solver = DualSolver()
    residual_force = np.zeros((num, 3))
    residual_torque = np.zeros((num, 3))
    unit_score = np.zeros(num)
    num_contacts = np.zeros(num, dtype=np.int64)
    penetration = np.zeros(num)
    penetration_max = np.zeros(num)
    hand_points = np.zeros((num, len(index.hand_bodies) + len(index.fingertip_sites), 3))
    weight = mass * gravity
    for t in range(num):
        data.qpos[index.hand_qpos] = hand_qpos[t]
        data.qpos[index.object_qpos] = obj_qpos[t]
        mujoco.mj_kinematics(model, data)
        mujoco.mj_collision(model, data)
        read_hand_points(scene, hand_points[t])
        contacts = hand_object_contacts(scene, velocity=False, roles=roles)
        target = TargetWrench(force[t], torque[t], com[t], mass)
        result = solver.solve(contacts, target, config.contact)
        residual_force[t] = result.residual_force_w
        residual_torque[t] = result.residual_torque_w
        unit = solver.solve(contacts, target, unit_contact)
        unit_score[t] = (unit.residual_force_norm + unit.residual_torque_norm / length) / weight
        num_contacts[t] = contacts.count
        if contacts.count:
            rot = data.xmat[body].reshape(3, 3)
            depth = -sdf((hand_surface_points(contacts) - data.xpos[body]) @ rot)
            depth = np.maximum(depth, 0.0)
            penetration[t] = 1000.0 * depth.mean()
            penetration_max[t] = 1000.0 * depth.max()

    with np.errstate(divide="ignore", invalid="ignore"):
        score = (
            np.linalg.norm(residual_force, axis=1) + np.linalg.norm(residual_torque, axis=1)
        ) / mass
    plausible = score < config.threshold
    plausible_unit = unit_score < config.unit_threshold
    hand_accel = _derivative(_derivative(hand_points, fps), fps)
    obj_accel = _derivative(_derivative(com, fps), fps)
    summary = AuditSummary(
        frames=num,
        phys_ratio=_percent(plausible),
        phys_ratio_unit_consistent=_percent(plausible_unit),
        penetration_mm_mean=float(penetration.mean()) if num else 0.0,
        penetration_mm_max=float(penetration_max.max()) if num else 0.0,
        hand_accel=_mean_norm(hand_accel),
        object_accel=_mean_norm(obj_accel),
    )
    return MotionAudit(
        residual_force_w=residual_force,
        residual_torque_w=residual_torque,
        target_force_w=force,
        target_torque_w=torque,
        score=score,
        unit_score=unit_score,
        plausible=plausible,
        plausible_unit=plausible_unit,
        num_contacts=num_contacts,
        penetration_mm=penetration,
        penetration_max_mm=penetration_max,
        summary=summary,
    )


def _percent(mask: NDArray[np.bool_]) -> float:
    return 100.0 * float(mask.mean()) if mask.size else 0.0


def _mean_norm(x: FloatArray) -> float:
    return float(np.linalg.norm(x, axis=-1).mean()) if x.size else 0.0


def _scene_with_hand(object_name: str, hand_scale: float) -> Scene:
    from hoic.config import HandConfig, SceneConfig
    from hoic.scene.build import build_scene

    return build_scene(object_name, SceneConfig(hand=HandConfig(scale=hand_scale)))


def audit_sequence(
    sequence: Sequence, config: AuditConfig | None = None, scene: Scene | None = None
) -> SequenceAudit:
    """Audits a sequence's motion and, when all its ``gt_*`` pose fields are present, its ground
    truth.

    Args:
        sequence: The sequence (every frame is audited, `valid` or not).
        config: Audit settings.
        scene: A scene of the sequence's object to reuse for the pose fields (its state is
            overwritten); built with `hoic.scene.build_scene` and a hand of
            `Sequence.hand_scale` when None. The ground truth is audited with a hand of
            `Sequence.gt_hand_scale` (the scene's own when the scales agree).

    Raises:
        AssetError: If the sequence's object is unknown.
    """
    if scene is None:
        scene = _scene_with_hand(sequence.object, sequence.hand_scale)
    fps = float(sequence.fps)
    motion = Motion(*(np.asarray(getattr(sequence, f), dtype=np.float64) for f in _POSE_FIELDS))
    result = audit_motion(scene, motion, fps, config)
    gt = None
    missing = [f for f in _POSE_FIELDS if f not in sequence.gt]
    if missing and any(f in sequence.gt for f in _POSE_FIELDS):
        logger.info("ground truth lacks %s; auditing the input only", ", ".join(missing))
    if not missing:
        gt_motion = Motion(*(np.asarray(sequence.gt[f], dtype=np.float64) for f in _POSE_FIELDS))
        if not math.isclose(sequence.gt_hand_scale, scene.config.hand.scale):
            scene = _scene_with_hand(sequence.object, sequence.gt_hand_scale)
        gt = audit_motion(scene, gt_motion, fps, config)
    return SequenceAudit(sequence.object, fps, result, gt)


def format_audit_table(audit: SequenceAudit) -> str:
    """Returns the summary as a text table (input and ground-truth columns)."""
    rows = [
        ("frames", "{:d}", "frames"),
        ("Phys. ratio (%)", "{:.1f}", "phys_ratio"),
        ("Phys. ratio, unit-consistent (%)", "{:.1f}", "phys_ratio_unit_consistent"),
        ("penetration mean (mm)", "{:.2f}", "penetration_mm_mean"),
        ("penetration max (mm)", "{:.2f}", "penetration_mm_max"),
        (f"hand acceleration ({ACCEL_UNIT})", "{:.2f}", "hand_accel"),
        (f"object acceleration ({ACCEL_UNIT})", "{:.2f}", "object_accel"),
    ]
    columns = [("input", audit.input.summary)]
    if audit.gt is not None:
        columns.append(("ground truth", audit.gt.summary))
    width = max(len(r[0]) for r in rows)
    lines = [f"{'':<{width}}" + "".join(f"  {name:>12}" for name, _ in columns)]
    for label, fmt, key in rows:
        values = "".join(f"  {fmt.format(getattr(s, key)):>12}" for _, s in columns)
        lines.append(f"{label:<{width}}{values}")
    return "\n".join(lines)


def plot_audit(audit: SequenceAudit, path: str | Path) -> None:
    """Plots residual force, residual torque and penetration over time, implausible frames
    (the authors' criterion) shaded, and writes a PNG atomically.

    Args:
        audit: The audit.
        path: Output PNG path.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from hoic.io_utils import atomic_path

    fig = Figure(figsize=(10, 7), constrained_layout=True)
    FigureCanvasAgg(fig)
    axes = fig.subplots(3, 1, sharex=True)
    series = [("input", audit.input, "-", "C0")]
    if audit.gt is not None:
        series.append(("ground truth", audit.gt, "--", "C2"))
    for label, result, style, colour in series:
        time = np.arange(result.summary.frames) / audit.fps
        force = np.linalg.norm(result.residual_force_w, axis=1)
        torque = np.linalg.norm(result.residual_torque_w, axis=1)
        axes[0].plot(time, force, style, color=colour, lw=1, label=label)
        axes[1].plot(time, torque, style, color=colour, lw=1, label=label)
        axes[2].plot(time, result.penetration_mm, style, color=colour, lw=1, label=label)
    time = np.arange(audit.input.summary.frames) / audit.fps
    bad = ~audit.input.plausible
    half = 0.5 / audit.fps
    for ax in axes:
        for start, stop in _runs(bad):
            ax.axvspan(time[start] - half, time[stop - 1] + half, color="C3", alpha=0.15, lw=0)
    axes[0].set_ylabel("‖f_res‖ (N)")
    axes[1].set_ylabel("‖τ_res‖ (N·m)")
    axes[2].set_ylabel("penetration (mm)")
    axes[2].set_xlabel("time (s)")
    summary = audit.input.summary
    axes[0].set_title(
        f"{audit.object}: Phys. ratio {summary.phys_ratio:.1f} % (shaded: implausible input frames)"
    )
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100, format="png")


def _runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """Returns [start, stop) index ranges where `mask` is true."""
    padded = np.concatenate([[False], mask, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def write_audit_json(
    audit: SequenceAudit, path: str | Path, extra: dict[str, float] | None = None
) -> None:
    """Writes `audit.to_json()`, with the `extra` keys added, atomically (non-finite numbers
    as null)."""
    from hoic.io_utils import write_json_atomic

    write_json_atomic(path, {**audit.to_json(), **(extra or {})}, indent=2)


def audit_file(
    path: str | Path,
    *,
    json_path: str | Path | None = None,
    plot_path: str | Path | None = None,
    config: AuditConfig | None = None,
    extra: Callable[[Sequence], dict[str, float]] | None = None,
) -> tuple[SequenceAudit, dict[str, float]]:
    """Loads a `hoic.sequence/1` file, audits it, and writes the JSON summary and the plot.

    Args:
        path: The sequence file.
        json_path: Where to write `SequenceAudit.to_json()`, or None.
        plot_path: Where to write the PNG of `plot_audit`, or None.
        config: Audit settings.
        extra: More sequence-level numbers (e.g. those of a refinement's force records) to
            return and add to the JSON.

    Returns:
        The audit and the `extra` numbers (empty without `extra`).

    Raises:
        SequenceError: If the file is not a valid sequence.
        AssetError: If its object is unknown.
    """
    from hoic.data.io import load_sequence

    sequence = load_sequence(path)
    audit = audit_sequence(sequence, config)
    numbers = extra(sequence) if extra is not None else {}
    if json_path is not None:
        write_audit_json(audit, json_path, numbers)
    if plot_path is not None:
        plot_audit(audit, plot_path)
    return audit, numbers
