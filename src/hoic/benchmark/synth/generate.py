"""Ground-truth sequences: a simulated grasp, then manipulation programs chained at random.

The object is moved only by the hand's contacts: no compensation force, no constraint, no reset
of its state once the grasp holds. When a program drops the object (it slips by more than the
program's limit, touches anything but the hand, or the simulator warns), or leaves more frames
than `SynthConfig.min_plausible` allows that the physics audit cannot explain at the recording's
frame rate, the simulation is rolled back to the program's start and another program is drawn;
after too many failures the sequence starts again with a new grasp. Recorded frames therefore
never contain a drop, and the audit finds the recording physical.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from hoic import __version__
from hoic import constants as C
from hoic.assets.hand import root_hinge_angles
from hoic.benchmark.synth.config import SynthConfig
from hoic.benchmark.synth.grasp import (
    ContactReader,
    GenerationError,
    Grasp,
    find_grasp,
    object_in_palm,
)
from hoic.benchmark.synth.physics import GroundTruthPhysics, build_ground_truth_scene
from hoic.benchmark.synth.programs import ProgramStart, Segment, draw_segment, probe_segments
from hoic.data.sequence import SERVO_TARGETS, Sequence
from hoic.physics.audit import Motion, audit_motion
from hoic.scene import Scene

logger = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]

_STATE = mujoco.mjtState.mjSTATE_INTEGRATION
_BACKTRACK_AFTER = 4
"""Failed programs in a row after which the last successful one is undone too."""
_MIN_HAND_CONTACT_GAP = 3
"""Frames in a row without any hand–object contact that count as a drop."""


def _stored_joints(joints: FloatArray) -> FloatArray:
    """Finger angles (T, 20) clipped to their ranges, as a sequence file holds them: MuJoCo's
    soft joint limits let a squeezing finger pass its range by ~0.01 rad."""
    return np.clip(joints, C.JOINT_LOWER, C.JOINT_UPPER)


@dataclass(frozen=True)
class _Checkpoint:
    """The simulation, the servo targets, the recording's length and its count of implausible
    frames at the start of a program."""

    state: FloatArray
    targets: tuple[FloatArray, FloatArray, FloatArray, FloatArray]
    frames: int
    programs: int
    implausible: int


@dataclass
class _Recording:
    """Frames recorded so far, one list entry per frame."""

    root_pos: list[FloatArray] = field(default_factory=list)
    root_quat: list[FloatArray] = field(default_factory=list)
    joints: list[FloatArray] = field(default_factory=list)
    obj_pos: list[FloatArray] = field(default_factory=list)
    obj_quat: list[FloatArray] = field(default_factory=list)
    servo_targets: list[FloatArray] = field(default_factory=list)
    programs: list[dict[str, Any]] = field(default_factory=list)

    def append(self, scene: Scene) -> None:
        """Records the scene's current state.

        After `mj_step`, `qpos` is the new state but `xpos`/`xquat` still describe the state
        before the last integration (one substep earlier), so the kinematics are recomputed
        first: otherwise the recorded palm trails the fingers and the object by one substep,
        about 1 mm at 0.5 m/s, enough to lose the shallow contacts of a held grasp. The
        simulation does not change: the next `mj_step` recomputes everything from `qpos`.
        """
        data, index = scene.data, scene.index
        mujoco.mj_kinematics(scene.model, data)
        self.root_pos.append(data.xpos[index.palm_body].copy())
        self.root_quat.append(data.xquat[index.palm_body].copy())
        self.joints.append(data.qpos[index.finger_qpos].copy())
        self.obj_pos.append(data.qpos[index.object_qpos[:3]].copy())
        self.obj_quat.append(data.qpos[index.object_qpos[3:]].copy())
        self.servo_targets.append(data.ctrl[index.actuators].copy())

    def _poses(self) -> tuple[list[FloatArray], ...]:
        return (self.root_pos, self.root_quat, self.joints, self.obj_pos, self.obj_quat)

    def truncate(self, frames: int) -> None:
        for values in (*self._poses(), self.servo_targets):
            del values[frames:]

    def motion(self, start: int) -> Motion:
        """The recorded poses from frame `start` on, as the sequence will store them."""
        root_pos, root_quat, joints, obj_pos, obj_quat = (
            np.array(values[start:]) for values in self._poses()
        )
        return Motion(root_pos, root_quat, _stored_joints(joints), obj_pos, obj_quat)

    @property
    def frames(self) -> int:
        return len(self.root_pos)


class _Manipulator:
    """Runs programs on a held grasp, recording frames and rolling back failed programs."""

    def __init__(self, scene: Scene, grasp: Grasp, config: SynthConfig) -> None:
        self.scene = scene
        self.grasp = grasp
        self.config = config
        self.reader = ContactReader(scene)
        self.steps_per_frame = round(1.0 / (config.fps * scene.model.opt.timestep))
        self.recording = _Recording()
        actuators = scene.index.actuators
        self.root_target = scene.data.ctrl[actuators[:3]].copy()
        self.hinge_target = scene.data.ctrl[actuators[3:6]].copy()
        self.finger_target = scene.data.ctrl[actuators[6:]].copy()
        self.root_quat_target = scene.data.xquat[scene.index.palm_body].copy()
        # The audit poses its own copy of the world, leaving the simulation state alone.
        self.audit_scene = dataclasses.replace(scene, data=mujoco.MjData(scene.model))
        self.implausible = 0

    def _warnings(self) -> int:
        return int(np.sum(self.scene.data.warning.number))

    def _failure(
        self, segment: Segment, start_relative: FloatArray, warnings: int, without_contact: int
    ) -> str | None:
        """Why the current frame counts as a drop, or None."""
        table = self.scene.config.table_height
        if np.linalg.norm(object_in_palm(self.scene) - start_relative) > segment.max_slip:
            return "slipped in the hand"
        if without_contact >= _MIN_HAND_CONTACT_GAP:
            return "lost all hand contact"
        if self.reader.object_touches_other():
            return "touched something else"
        if self.reader.deepest_overlap() > self.config.grasp.max_overlap:
            return "a finger sank into the object"
        if self._warnings() > warnings:
            return "simulator warning"
        if table is not None and self.scene.data.xipos[self.scene.index.object_body, 2] < table:
            return "fell below the table top"
        return None

    def _run(self, segment: Segment, record: bool = True) -> str | None:
        """Simulates a segment, recording frames; returns why it failed, or None."""
        model, data = self.scene.model, self.scene.data
        actuators = self.scene.index.actuators
        hinges = root_hinge_angles(segment.root_quat, reference=self.hinge_target)
        targets = np.concatenate([segment.root_pos, hinges, segment.fingers], axis=1)
        start_relative = settle_start = object_in_palm(self.scene)
        warnings = self._warnings()
        without_contact = 0
        for k in range(segment.steps):
            data.ctrl[actuators] = targets[k]
            mujoco.mj_step(model, data)
            if (k + 1) % self.steps_per_frame:
                continue
            without_contact = 0 if self.reader.hand_object_count() else without_contact + 1
            failure = self._failure(segment, start_relative, warnings, without_contact)
            if failure:
                return failure
            if record:
                self.recording.append(self.scene)
            if k + 1 == segment.steps - segment.settle_steps:
                settle_start = object_in_palm(self.scene)
        if np.linalg.norm(object_in_palm(self.scene) - settle_start) > segment.max_settle_slip:
            return "still sliding at the end"
        self.root_target = segment.root_pos[-1].copy()
        self.root_quat_target = segment.root_quat[-1].copy()
        self.hinge_target = hinges[-1].copy()
        self.finger_target = segment.fingers[-1].copy()
        return None

    def _start(self) -> ProgramStart:
        return ProgramStart(
            root_pos=self.root_target,
            root_quat=self.root_quat_target,
            fingers=self.finger_target,
            object_centre=self.scene.data.xipos[self.scene.index.object_body].copy(),
            grasp=self.grasp,
            dt=float(self.scene.model.opt.timestep),
            steps_per_frame=self.steps_per_frame,
        )

    def _checkpoint(self) -> _Checkpoint:
        model, data = self.scene.model, self.scene.data
        state = np.empty(mujoco.mj_stateSize(model, _STATE))
        mujoco.mj_getState(model, data, state, _STATE)
        targets = (self.root_target, self.root_quat_target, self.hinge_target, self.finger_target)
        return _Checkpoint(
            state, targets, self.recording.frames, len(self.recording.programs), self.implausible
        )

    def _restore(self, checkpoint: _Checkpoint) -> None:
        model, data = self.scene.model, self.scene.data
        mujoco.mj_setState(model, data, checkpoint.state, _STATE)
        mujoco.mj_forward(model, data)
        self.root_target, self.root_quat_target, self.hinge_target, self.finger_target = (
            checkpoint.targets
        )
        self.recording.truncate(checkpoint.frames)
        del self.recording.programs[checkpoint.programs :]
        self.implausible = checkpoint.implausible

    def _audit(self, first: int) -> str | None:
        """Audits the frames of the program just recorded (from `first` on) and adds those the
        physics audit finds implausible (by either criterion) to the recording's count; returns
        why they are too many for `SynthConfig.min_plausible`, or None.

        At 30 Hz the audit sees the contacts of one instant against the object's acceleration
        over two frames, so a contact that makes and breaks between frames (a rattling grip, a
        finger lifted in a regrasp) leaves frames it cannot explain although the simulation was
        physical; such programs are replaced like drops.
        """
        if self.config.min_plausible <= 0.0:
            return None
        start = max(first - 1, 0)  # one frame before: central differences at the first frame
        audit = audit_motion(self.audit_scene, self.recording.motion(start), self.config.fps)
        plausible = (audit.plausible & audit.plausible_unit)[first - start :]
        implausible = self.implausible + int(np.sum(~plausible))
        if implausible > (1.0 - self.config.min_plausible) * self.recording.frames:
            return "frames the physics audit cannot explain"
        self.implausible = implausible
        return None

    def survives_probe(self) -> bool:
        """Whether the grasp survives `probe_segments`; the simulation state is restored after."""
        checkpoint = self._checkpoint()
        survived = all(
            self._run(segment, record=False) is None
            for segment in probe_segments(self._start(), self.config.programs)
        )
        self._restore(checkpoint)
        return survived

    def run(self, frames: int, rng: np.random.Generator) -> bool:
        """Records `frames` frames; returns False after too many failed programs.

        A failed program is rolled back and replaced. Every `_BACKTRACK_AFTER` failures in a row,
        the last successful program is undone as well: it may have left the object about to
        slide out (at rest, but on the edge of friction), and no program can start from there.
        """
        self.recording.append(self.scene)
        checkpoints = [self._checkpoint()]
        failures = total_failures = 0
        while self.recording.frames < frames:
            segment = draw_segment(self._start(), self.config.programs, rng)
            first = self.recording.frames
            failure = self._run(segment) or self._audit(first)
            if failure is None:
                self.recording.programs.append(
                    {
                        "name": segment.name,
                        "start_frame": first,
                        "frames": self.recording.frames - first,
                    }
                )
                checkpoints.append(self._checkpoint())
                failures = 0
                continue
            failures += 1
            total_failures += 1
            logger.debug("%s: %s; rolled back (%d in a row)", segment.name, failure, failures)
            if total_failures > self.config.max_program_failures:
                return False
            if failures % _BACKTRACK_AFTER == 0 and len(checkpoints) > 1:
                checkpoints.pop()
            self._restore(checkpoints[-1])
        self.recording.truncate(frames)
        return True


def _sequence(
    scene: Scene,
    recording: _Recording,
    config: SynthConfig,
    physics: GroundTruthPhysics,
    grasp: Grasp,
    seed: int,
    restarts: int,
) -> Sequence:
    meta = {
        "source": "hoic synthetic ground truth",
        "generator": "hoic.benchmark.synth",
        "hoic_version": __version__,
        "seed": seed,
        "hand_scale": physics.hand_scale,
        "ground_truth_physics": physics.as_dict(),
        "grasp": {
            "touching": sorted(
                C.FINGERS[p] if p < len(C.FINGERS) else "palm" for p in grasp.touching
            ),
            "squeeze": grasp.squeeze,
            "attempts": grasp.attempts,
            "restarts": restarts,
        },
        "programs": recording.programs,
        "settings": dataclasses.asdict(config),
    }
    return Sequence(
        fps=config.fps,
        object=scene.object.name,
        hand_root_pos=np.array(recording.root_pos),
        hand_root_quat=np.array(recording.root_quat),
        hand_joints=_stored_joints(np.array(recording.joints)),
        obj_pos=np.array(recording.obj_pos),
        obj_quat=np.array(recording.obj_quat),
        camera_K=scene.camera_K,
        camera_T_cw=scene.camera_T_cw,
        image_size=scene.image_size,
        meta=meta,
        extras={SERVO_TARGETS: np.array(recording.servo_targets)},
    )


def generate_ground_truth(
    object_name: str, seed: int, config: SynthConfig | None = None
) -> Sequence:
    """Simulates one ground-truth sequence.

    Args:
        object_name: A built-in or imported object.
        seed: Seed of everything random (physics draw, grasp, programs); the same seed gives the
            same sequence on the same machine.
        config: Generator settings; defaults to `SynthConfig()`.

    Returns:
        The sequence (pose fields are the ground truth, no ``gt_*`` fields), with the camera of
        the scene and the generator settings, the drawn physics and the programs in ``meta``;
        ``meta["hand_scale"]`` is the size of the hand that moved (see docs/benchmark.md).

    Raises:
        GenerationError: No grasp held, or programs kept dropping the object after
            `config.max_restarts` new grasps.
    """
    config = config or SynthConfig()
    rng = np.random.default_rng(seed)
    frames = round(config.duration * config.fps) + 1
    low = np.asarray(config.programs.workspace_low)
    high = np.asarray(config.programs.workspace_high)
    for restart in range(config.max_restarts):
        physics = GroundTruthPhysics.sample(config.perturbation, rng)
        scene = build_ground_truth_scene(object_name, physics, config.model)
        centre = rng.uniform(low + 0.25 * (high - low), high - 0.25 * (high - low))
        grasp = find_grasp(scene, config.grasp, centre, rng)
        manipulator = _Manipulator(scene, grasp, config)
        if not manipulator.survives_probe():
            logger.debug("grasp of %s failed the probe", object_name)
            continue
        if manipulator.run(frames, rng):
            return _sequence(scene, manipulator.recording, config, physics, grasp, seed, restart)
        logger.debug("restarting %s (seed %d) with a new grasp", object_name, seed)
    raise GenerationError(
        f"{object_name!r} (seed {seed}): programs kept dropping the object after "
        f"{config.max_restarts} grasps; fix: lower the program limits (programs.max_speed, "
        "max_shake_accel) or raise max_restarts"
    )
