"""The smoothing baseline of `hoic evaluate`: what a user would try before a physics controller.

`smooth_and_push_out` smooths the kinematic input over time, then opens every finger whose tip
lies inside the object just far enough to bring the tip out. It knows nothing about forces, so it
shows how much of a refinement's gain plain filtering already gives.

**Smoothing.** A Savitzky–Golay filter (a least-squares polynomial of degree `order` over a
centred window of `window` frames; at the ends the polynomial fitted to the first or last window,
SciPy's ``mode="interp"``) on the root and object positions and the finger angles. Orientations
are smoothed the same way in the tangent space of each frame: the neighbours' rotations relative
to frame t, log(q_t⁻¹ q_{t+k}), are filtered with the same weights and the result is applied to
q_t. Polynomials of degree ≤ `order` pass unchanged, and so does a rotation at constant angular
velocity about a fixed axis; quaternions stay unit and keep the input's sign. Finger angles are
clipped to the hand's joint ranges afterwards.

**Choice of filter**, measured on the six bundled test sequences (1,801 frames at 30 Hz each)
against their ground truth, mean over the sequences. Error: RMS of the 3-D distance (mm); jitter:
mean acceleration norm by central differences (m/s²); lag: the time shift of the ground truth
that minimises the RMS error (frames; the input's 0.7 frames is the tracker's own lag).

| filter | root err | root jitter | object err | object jitter | lag |
|---|---:|---:|---:|---:|---:|
| input | 4.68 | 0.84 | 5.64 | 0.87 | 0.7 |
| Savitzky–Golay, 7 frames, order 2 | 4.34 | 0.60 | 5.38 | 0.59 | 0.7 |
| **Savitzky–Golay, 9 frames, order 2** | **4.32** | **0.52** | **5.38** | **0.50** | **0.7** |
| Savitzky–Golay, 11 frames, order 2 | 4.38 | 0.46 | 5.42 | 0.43 | 0.7 |
| Savitzky–Golay, 15 frames, order 2 | 4.73 | 0.37 | 5.72 | 0.33 | 0.7 |
| One-Euro, f_min 1 Hz, β 50 Hz/(m/s) | 6.22 | 0.56 | 6.59 | 0.51 | 1.3 |
| One-Euro, f_min 2 Hz, β 5 Hz/(m/s) | 8.71 | 0.46 | 8.27 | 0.43 | 2.1 |
| ground truth | 0 | 0.48 | 0 | 0.42 | 0 |

The One-Euro filter is causal: at equal jitter it adds 0.6–1.4 frames of lag on top of the
tracker's, and its error is 1.5–2 times the Savitzky–Golay filter's. The zero-phase
Savitzky–Golay filter adds no lag; 9 frames (0.3 s) give the lowest error, with a jitter near the
ground truth's. Order 3 gives the same centre weights as order 2 (only the ends differ). On the
finger angles (20 angles, RMS over the angle vector) 9 frames take the error from 189 to
180 mrad and the jitter from 26 to 12 rad/s² (ground truth 3.6): the fingers' errors are mostly
slow drift, which no smoothing removes. The whole baseline at 9 frames (push-out included) takes
the fingertip error (mean 3-D distance) from 5.66 to 5.47 mm, the fingertip jitter from 1.10 to
0.63 m/s² (ground truth 0.51), and the RMS rotation error of the root from 1.65° to 1.55° and of
the object from 2.43° to 2.21°.

**Push-out.** Per frame, every finger whose fingertip site (`hoic.constants.FINGERTIP_SITES`) has
a negative signed distance to the object's visual mesh (`hoic.physics.penetration.object_sdf`,
object frame) gets its three flexion angles blended towards `SmoothingConfig.open_pose`,
(1 − s) q + s q_open, with s found by bisection where the tip's signed distance crosses 0 (the
smallest s with a distance ≥ 0 wherever the distance grows with s); the result is ≥ 0. All
penetrating fingers of a frame are bisected together (the fingers are independent chains, so one
forward-kinematics pass serves all of them). A finger whose tip stays inside even fully open is
left as it was and counted as unresolved. On the bundled test set 139 of the 54,030 fingertips
(frames × fingers) lie inside the object; 134 come out, the other 5 are thumbs, whose flat pose
does not always point away from the object.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from hoic import constants as C
from hoic.assets.hand import root_hinge_angles
from hoic.config import HandConfig, SceneConfig
from hoic.constants import JOINT_LOWER, JOINT_UPPER
from hoic.data.sequence import POSE_FIELDS, Sequence
from hoic.data.smoothing import smooth_rotations, smooth_values
from hoic.data.validate import validate_sequence
from hoic.errors import ConfigError
from hoic.physics.penetration import object_sdf
from hoic.rotations import (
    quat_to_matrix,
)
from hoic.scene import Scene, build_scene

logger = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]

BASELINE_NAME = "smoothing"
"""The baseline's column name in evaluation tables and its ``meta["baseline"]["name"]``."""

_JOINTS_PER_FINGER = len(C.HAND_JOINTS) // len(C.FINGERS)
FLEXION_JOINTS: NDArray[np.int64] = np.array(
    [
        [C.FINGERS.index(f) * _JOINTS_PER_FINGER + k for k in range(1, _JOINTS_PER_FINGER)]
        for f in C.FINGERS
    ]
)
"""Indices into `constants.HAND_JOINTS` of each finger's three flexion joints (5, 3), finger order
`constants.FINGERS` (every finger's first joint is its abduction)."""


@dataclass(frozen=True)
class SmoothingConfig:
    """Settings of the smoothing baseline.

    Attributes:
        window: Savitzky–Golay window (frames, odd, > `order`); shortened to the longest odd
            window that fits a shorter sequence.
        order: Degree of the fitted polynomial (-).
        open_pose: Finger angles (rad, 20, `constants.HAND_JOINTS` order) towards which the
            flexion joints of a penetrating finger are blended; its abduction entries are not
            used (abduction is never changed). All zeros is the flat hand.
        bisection_steps: Bisection steps on the blend factor (its resolution is 2^−steps); each
            costs one forward-kinematics pass per frame with a penetrating finger.
    """

    window: int = 9
    order: int = 2
    open_pose: tuple[float, ...] = (0.0,) * C.NUM_FINGER_JOINTS
    bisection_steps: int = 10

    def __post_init__(self) -> None:
        if not _is_int(self.order) or self.order < 0:
            raise ConfigError(
                f"SmoothingConfig.order = {self.order!r} is invalid; use an integer ≥ 0 (2 fits "
                "a parabola)"
            )
        if not _is_int(self.window) or self.window % 2 == 0 or self.window <= self.order:
            raise ConfigError(
                f"SmoothingConfig.window = {self.window!r} is invalid; use an odd number of "
                f"frames greater than order = {self.order}"
            )
        pose = np.asarray(self.open_pose, dtype=np.float64)
        if pose.shape != (C.NUM_FINGER_JOINTS,):
            raise ConfigError(
                f"SmoothingConfig.open_pose has {pose.size} angles; give "
                f"{C.NUM_FINGER_JOINTS}, in constants.HAND_JOINTS order (rad)"
            )
        outside = (pose < JOINT_LOWER) | (pose > JOINT_UPPER)
        if outside.any():
            k = int(np.flatnonzero(outside)[0])
            raise ConfigError(
                f"SmoothingConfig.open_pose[{k}] ({C.HAND_JOINTS[k]}) = {pose[k]!r} rad lies "
                f"outside the joint range {C.HAND_JOINT_RANGES[C.HAND_JOINTS[k]]}; choose an "
                "angle inside it"
            )
        if not _is_int(self.bisection_steps) or self.bisection_steps < 1:
            raise ConfigError(
                f"SmoothingConfig.bisection_steps = {self.bisection_steps!r} is invalid; use an "
                "integer ≥ 1"
            )


def _is_int(value: object) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool)


@dataclass(frozen=True)
class PushOutCounts:
    """What the push-out changed, counted over frames × fingers.

    Attributes:
        pushed: Fingers opened until their tip left the object.
        unresolved: Fingers whose tip stayed inside even fully open (left unchanged).
    """

    pushed: int
    unresolved: int


def smooth_and_push_out(sequence: Sequence, config: SmoothingConfig | None = None) -> Sequence:
    """Runs the smoothing baseline: temporal smoothing, then fingertips pushed out of the object.

    Args:
        sequence: The kinematic input (every frame is used, `valid` or not).
        config: Baseline settings; `SmoothingConfig()` when None.

    Returns:
        A validated `hoic.sequence/1` sequence with the same frames, `valid`, camera and hand
        scale, no ground truth and no refinement extras; ``meta`` is the input's plus
        ``"baseline"``: the name, the settings and the `PushOutCounts`.

    Raises:
        AssetError: The sequence's object is unknown.
    """
    config = config or SmoothingConfig()
    poses = smooth_poses(sequence, config)
    scene = build_scene(sequence.object, SceneConfig(hand=HandConfig(scale=sequence.hand_scale)))
    joints, counts = push_out_fingertips(scene, poses, config)
    poses["hand_joints"] = joints
    logger.info(
        "smoothing baseline: %d finger-frames pushed out, %d unresolved",
        counts.pushed,
        counts.unresolved,
    )
    settings = dataclasses.asdict(config)
    settings["open_pose"] = list(config.open_pose)
    meta = dict(sequence.meta)
    meta["baseline"] = {
        "name": BASELINE_NAME,
        "settings": settings,
        **dataclasses.asdict(counts),
    }
    output = dataclasses.replace(sequence, **poses, gt={}, meta=meta, extras={})
    return validate_sequence(output.to_arrays(), known_objects=(sequence.object,), max_frames=None)


def smooth_poses(sequence: Sequence, config: SmoothingConfig) -> dict[str, FloatArray]:
    """Returns the smoothed pose fields (`hoic.data.sequence.POSE_FIELDS` keys, same shapes).

    Positions and finger angles by `hoic.data.smoothing.smooth_values`, orientations by
    `hoic.data.smoothing.smooth_rotations`; finger angles are clipped to the joint ranges. A
    sequence too short for any odd window of more than ``order`` frames is returned unchanged.
    """
    num = sequence.num_frames
    window = min(config.window, num if num % 2 else num - 1)
    poses = {name: np.array(getattr(sequence, name), dtype=np.float64) for name in POSE_FIELDS}
    if window <= config.order:
        logger.info("%d frames: too short for order %d, not smoothed", num, config.order)
        return poses
    for name in ("hand_root_pos", "hand_joints", "obj_pos"):
        poses[name] = smooth_values(poses[name], window, config.order)
    for name in ("hand_root_quat", "obj_quat"):
        poses[name] = smooth_rotations(poses[name], window, config.order)
    poses["hand_joints"] = np.clip(poses["hand_joints"], JOINT_LOWER, JOINT_UPPER)
    return poses


def push_out_fingertips(
    scene: Scene, poses: dict[str, FloatArray], config: SmoothingConfig
) -> tuple[FloatArray, PushOutCounts]:
    """Opens, per frame, every finger whose tip lies inside the object, just enough to bring the
    tip out (see the module docstring).

    Args:
        scene: A scene of the poses' object, with a hand of the poses' size; its ``qpos`` and
            kinematics are overwritten.
        poses: The pose fields (`hoic.data.sequence.POSE_FIELDS` keys), each (T, width).
        config: The open pose and the number of bisection steps.

    Returns:
        The finger angles (T, 20), rad, and the counts of what was changed.
    """
    data, index = scene.data, scene.index
    hinges = root_hinge_angles(poses["hand_root_quat"], reference=data.qpos[index.root_hinge_qpos])
    root_qpos = np.concatenate([poses["hand_root_pos"], hinges], axis=1)
    root_adr = index.hand_qpos[: len(C.ROOT_JOINTS)]
    joints = np.array(poses["hand_joints"], dtype=np.float64)
    tips = _FingertipProbe(scene, poses["obj_pos"], quat_to_matrix(poses["obj_quat"]))
    open_flexion = np.asarray(config.open_pose)[FLEXION_JOINTS]
    everyone = np.arange(len(C.FINGERS))
    pushed = unresolved = 0
    for t in range(joints.shape[0]):
        data.qpos[root_adr] = root_qpos[t]
        data.qpos[index.finger_qpos] = joints[t]
        closed = joints[t][FLEXION_JOINTS]
        inside = everyone[tips.distances(t, everyone, closed) < 0.0]
        if inside.size == 0:
            continue
        fully_open = _blend(closed[inside], open_flexion[inside], np.ones(inside.size))
        escapes = tips.distances(t, inside, fully_open) >= 0.0
        unresolved += int(np.count_nonzero(~escapes))
        fingers = inside[escapes]
        if fingers.size == 0:
            continue
        start, end = closed[fingers], open_flexion[fingers]
        low, high = np.zeros(fingers.size), np.ones(fingers.size)
        for _ in range(config.bisection_steps):
            middle = 0.5 * (low + high)
            out = tips.distances(t, fingers, _blend(start, end, middle)) >= 0.0
            high = np.where(out, middle, high)
            low = np.where(out, low, middle)
        joints[t, FLEXION_JOINTS[fingers]] = _blend(start, end, high)
        pushed += int(fingers.size)
    return joints, PushOutCounts(pushed=pushed, unresolved=unresolved)


def _blend(start: FloatArray, end: FloatArray, factor: FloatArray) -> FloatArray:
    """Returns (1 − s) start + s end per row: angles (F, 3), factors s (F,)."""
    return start + factor[:, None] * (end - start)


class _FingertipProbe:
    """Signed distances of fingertips to the object for trial flexion angles of some fingers.

    Args:
        scene: The scene; the caller sets the frame's root and finger ``qpos`` first.
        obj_pos: Object positions (T, 3), m, world.
        obj_rot: Object rotation matrices (T, 3, 3), body to world.
    """

    def __init__(self, scene: Scene, obj_pos: FloatArray, obj_rot: FloatArray) -> None:
        self._scene = scene
        self._sdf = object_sdf(scene.object)
        self._obj_pos = obj_pos
        self._obj_rot = obj_rot
        self._flexion_qpos = scene.index.finger_qpos[FLEXION_JOINTS]

    def distances(self, t: int, fingers: NDArray[np.int64], flexion: FloatArray) -> FloatArray:
        """Returns the signed distances (F,), m, negative inside, of the tips of `fingers` (F,)
        with their flexion joints at `flexion` (F, 3), rad, in frame `t`'s object pose."""
        model, data, index = self._scene.model, self._scene.data, self._scene.index
        data.qpos[self._flexion_qpos[fingers]] = flexion
        mujoco.mj_kinematics(model, data)
        tips_w = data.site_xpos[index.fingertip_sites[fingers]]
        return self._sdf((tips_w - self._obj_pos[t]) @ self._obj_rot[t])
