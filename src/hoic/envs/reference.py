"""The kinematic reference of one sequence: joint positions and velocities, forward
kinematics of the hand, and the object's pose and velocity, per frame, built frame by frame
(`ReferenceBuilder`; all at once for training, as frames arrive for streaming refinement).

Velocities are finite differences at the sequence's rate (central, second-order one-sided at the
ends). Angular velocities are in the **world** frame; MuJoCo's free joint stores the object's
angular velocity in its body frame, so `obj_qvel` converts deliberately.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hoic import constants as C
from hoic.assets.hand import root_hinge_angles
from hoic.data.smoothing import smooth_rotations, smooth_values
from hoic.envs.bridge import MEASURED, bridge_tracks, fill_gap, hold
from hoic.envs.grip import GripProbe
from hoic.errors import SequenceError
from hoic.rotations import world_angular_velocity

if TYPE_CHECKING:
    from hoic.data.sequence import Sequence
    from hoic.scene.build import Scene

FloatArray = NDArray[np.float64]

_RAW = ("root_pos", "root_quat", "joints", "obj_pos", "obj_quat")
"""The input's pose fields of one frame, as `ReferenceBuilder.append` takes them."""


class Reference(NamedTuple):
    """Per-frame reference arrays of one sequence (T frames), all world frame.

    A NamedTuple, so that the env's compiled kernels (`hoic.envs.kernels`) read it by field.

    Attributes:
        fps: Frame rate (Hz).
        hand_qpos: Hand joint positions (T, 26): root slides (m), root hinges (rad, continuous),
            finger angles (rad).
        hand_qvel: Their finite-difference rates (T, 26).
        root_pos: Palm origin (T, 3), m.
        root_rot: Palm orientation (T, 3, 3).
        points: Hand points (T, 21, 3), m: the 16 body origins (palm first) then the 5 fingertip
            sites.
        body_quat: Orientations of the 16 hand bodies (T, 16, 4), wxyz.
        obj_pos: Object body origin (T, 3), m.
        obj_quat: Object orientation (T, 4), wxyz.
        obj_rot: Object orientation (T, 3, 3).
        obj_vel: Velocity of the object's body origin (T, 3), m/s.
        obj_omega: Object angular velocity (T, 3), rad/s, world frame.
        obj_qvel: The free-joint velocity (T, 6) in MuJoCo's convention: linear (world, m/s),
            angular (object body frame, rad/s).
        grip_direction: Per finger on the object, the unit joint direction that presses it in,
            weighted by how close it is (T, 20), `constants.HAND_JOINTS` order
            (`hoic.envs.grip`).
        bridged: Per frame, how its pose was found (T,) int8: `hoic.envs.bridge.MEASURED`
            (the input's), ``INTERPOLATED`` or ``HELD`` (a lost frame bridged).
    """

    fps: float
    hand_qpos: FloatArray
    hand_qvel: FloatArray
    root_pos: FloatArray
    root_rot: FloatArray
    points: FloatArray
    body_quat: FloatArray
    obj_pos: FloatArray
    obj_quat: FloatArray
    obj_rot: FloatArray
    obj_vel: FloatArray
    obj_omega: FloatArray
    obj_qvel: FloatArray
    grip_direction: FloatArray
    bridged: NDArray[np.int8]

    @property
    def num_frames(self) -> int:
        """Number of frames T."""
        return int(self.hand_qpos.shape[0])


class ReferenceBuilder:
    """Builds a `Reference` frame by frame, as a tracker delivers them.

    Each frame's kinematics is computed when a `reference` first needs it (and again only where
    later frames change its pose), so a stream that reads a few frames beyond the one it
    refines pays for about one frame per push, however long the smoothing window is. Velocities
    are finite differences
    at the sequence's rate: central where both neighbours exist, second-order one-sided at the
    first and at the current last frame (first-order while there are two frames), so a frame's
    value is final once the next frame (for the first frame: the next two) arrived. Angular
    velocities: `hoic.rotations.world_angular_velocity`, the audit's. Root yaw and roll stay
    continuous: each frame's hinge angles are taken nearest to the previous frame's.

    With a smoothing window W > 1, the reference is the input smoothed by a Savitzky–Golay
    filter over W frames (`hoic.data.smoothing`; finger angles clipped to their ranges): the
    look-ahead that a refinement has anyway takes out the tracker's jitter, which stiff servos
    would otherwise reproduce. A frame's pose is then final once W // 2 frames follow it, and
    the frames before that are recomputed as frames arrive (when next read); the result equals
    the whole input smoothed at once. The finger angles may have a window of their own (then W
    is the larger).

    With a bridge horizon B, lost frames (``valid`` false) are bridged before the smoothing
    (`hoic.envs.bridge`): a lost frame holds the last valid pose until the next valid frame
    arrives, and the B frames before that are then redone; a frame's pose is final once
    W // 2 + B frames follow it. The stream's first frame must be valid.

    Args:
        scene: A scene of the sequence's object and hand scale (its model is not modified).
        fps: The frame rate (Hz).
        capacity: Frames to allocate for at first (grows as needed).
        smoothing_window: W, odd (1: the input as it is).
        smoothing_order: Degree of the fitted polynomial (< W).
        finger_smoothing_window: The finger angles' window (odd; None: `smoothing_window`).
        bridge_frames: B (None: lost frames are used as they are).
    """

    def __init__(
        self,
        scene: Scene,
        fps: float,
        capacity: int = 64,
        smoothing_window: int = 1,
        smoothing_order: int = 2,
        finger_smoothing_window: int | None = None,
        bridge_frames: int | None = None,
    ) -> None:
        self.fps = float(fps)
        self._bridge = bridge_frames
        self._last_valid = -1
        self._windows = _track_windows(smoothing_window, finger_smoothing_window)
        self._window, self._order = max(self._windows), int(smoothing_order)
        self._model, self._index = scene.model, scene.index
        self._data = mujoco.MjData(scene.model)
        index = scene.index
        self._bodies = np.concatenate([[index.palm_body], index.hand_bodies[1:]])
        self._num = 0
        self._final = 0  # frames whose velocities no later frame changes
        self._posed = 0  # frames whose smoothed pose no later frame changes
        self._fresh = 0  # frames whose kinematics is computed from the frames so far
        self._arrays: dict[str, FloatArray] = {}
        num_points = len(self._bodies) + len(index.fingertip_sites)
        self._shapes = {
            "hand_qpos": (26,),
            "hand_qvel": (26,),
            "root_pos": (3,),
            "root_rot": (3, 3),
            "points": (num_points, 3),
            "body_quat": (len(self._bodies), 4),
            "obj_pos": (3,),
            "obj_quat": (4,),
            "obj_rot": (3, 3),
            "obj_vel": (3,),
            "obj_omega": (3,),
            "obj_qvel": (6,),
            "grip_direction": (len(index.finger_qpos),),
        }
        self._raw_shapes = dict(zip(_RAW, ((3,), (4,), (20,), (3,), (4,)), strict=True))
        self._raw: dict[str, FloatArray] = {}
        self._marks = np.zeros(0, dtype=np.int8)
        self._grip = GripProbe(scene.model, index)
        self._allocate(max(int(capacity), 2))

    @property
    def num_frames(self) -> int:
        """Frames appended so far."""
        return self._num

    def _allocate(self, capacity: int) -> None:
        for arrays, shapes in ((self._arrays, self._shapes), (self._raw, self._raw_shapes)):
            for name, shape in shapes.items():
                grown = np.zeros((capacity, *shape))
                if name in arrays:
                    grown[: self._num] = arrays[name][: self._num]
                arrays[name] = grown
        marks = np.zeros(capacity, dtype=np.int8)
        marks[: self._num] = self._marks[: self._num]
        self._marks = marks

    def append(
        self,
        hand_root_pos: ArrayLike | None,
        hand_root_quat: ArrayLike | None,
        hand_joints: ArrayLike | None,
        obj_pos: ArrayLike | None,
        obj_quat: ArrayLike | None,
        valid: bool = True,
    ) -> None:
        """Adds the next frame (the sequence format's pose fields of one frame).

        Args:
            hand_root_pos, hand_root_quat, hand_joints, obj_pos, obj_quat: The pose; with a
                bridge horizon, a lost frame's pose is not used and may be None (without one,
                a lost frame without a pose holds the last one).
            valid: False where the tracker lost the frame.

        Raises:
            SequenceError: The first frame is lost and bridged, or has no pose.
        """
        t = self._num
        bridging = self._bridge is not None
        lost = not valid and (bridging or hand_root_pos is None)  # its pose is not used
        if lost and self._last_valid < 0:
            raise SequenceError(
                "valid",
                "is false at the stream's first frame",
                "start the stream at the first frame the tracker found",
                t,
            )
        if t == self._arrays["hand_qpos"].shape[0]:
            self._allocate(2 * t)
        raw = self._raw
        pose = (hand_root_pos, hand_root_quat, hand_joints, obj_pos, obj_quat)
        changed = t  # the first frame whose input pose changed
        if lost:
            hold(raw, t, t - 1, self._marks)
        else:
            for name, value in zip(_RAW, pose, strict=True):
                raw[name][t] = value
            self._marks[t] = MEASURED
            if self._bridge is not None and self._last_valid < t - 1:
                changed = fill_gap(raw, self._last_valid, t, self._bridge, self._marks)
            self._last_valid = t
        self._num = n = t + 1
        window = self._window
        if window == 1:
            start = changed
        else:
            # the frames whose smoothed pose changes: those within half a window of a changed
            # frame, and the first half window's, fitted over the first W frames
            start = min(self._posed, 0 if changed < window else changed - window // 2)
            self._posed = max(0, n - window // 2) if n >= window else 0
        self._fresh = min(self._fresh, start)
        self._final = min(self._final, max(0, start - 1))  # their neighbours moved

    def _refresh(self, end: int) -> None:
        """Computes the kinematics of the frames before `end` that are not up to date."""
        if self._fresh >= end:
            return
        raw, n = self._raw, self._num
        frames = np.arange(self._fresh, end)
        if self._window == 1:
            poses = [raw[name][frames] for name in _RAW]
        else:
            tracks = [raw[name][:n] for name in _RAW]
            poses = smooth_pose_tracks(tracks, self._windows, self._order, frames)
        for k, frame in enumerate(frames):
            self._pose(int(frame), [pose[k] for pose in poses])
        self._fresh = end

    def _pose(self, t: int, pose: list[ArrayLike]) -> None:
        """Sets frame t's pose (the input's fields of one frame, `_RAW` order) and its
        kinematics."""
        hand_root_pos, hand_root_quat, hand_joints, obj_pos, obj_quat = pose
        a = self._arrays
        previous = a["hand_qpos"][t - 1, 3:6] if t else None
        hinges = root_hinge_angles(np.asarray(hand_root_quat)[None], reference=previous)[0]
        a["hand_qpos"][t, :3] = hand_root_pos
        a["hand_qpos"][t, 3:6] = hinges
        a["hand_qpos"][t, 6:] = hand_joints
        a["obj_pos"][t] = obj_pos
        data, index, bodies = self._data, self._index, self._bodies
        data.qpos[index.hand_qpos] = a["hand_qpos"][t]
        data.qpos[index.object_qpos[:3]] = obj_pos
        data.qpos[index.object_qpos[3:]] = obj_quat
        mujoco.mj_kinematics(self._model, data)  # also normalises the quaternions
        a["points"][t, : len(bodies)] = data.xpos[bodies]
        a["points"][t, len(bodies) :] = data.site_xpos[index.fingertip_sites]
        a["body_quat"][t] = data.xquat[bodies]
        a["root_pos"][t] = data.xpos[bodies[0]]
        a["root_rot"][t] = data.xmat[bodies[0]].reshape(3, 3)
        a["obj_quat"][t] = data.xquat[index.object_body]
        a["obj_rot"][t] = data.xmat[index.object_body].reshape(3, 3)
        self._grip.directions(data, a["grip_direction"][t])

    def _velocities(self, t: int) -> None:
        """(Re)computes frame t's velocities from the frames present."""
        a, n, fps = self._arrays, self._num, self.fps
        q = a["obj_quat"]
        for rate, value in (("hand_qvel", "hand_qpos"), ("obj_vel", "obj_pos")):
            x = a[value]
            if n == 1:
                a[rate][t] = 0.0
            elif n == 2:
                a[rate][t] = (x[1] - x[0]) * fps
            elif t == 0:
                a[rate][t] = (-1.5 * x[0] + 2.0 * x[1] - 0.5 * x[2]) * fps
            elif t == n - 1:
                a[rate][t] = (0.5 * x[t - 2] - 2.0 * x[t - 1] + 1.5 * x[t]) * fps
            else:
                a[rate][t] = (x[t + 1] - x[t - 1]) * (0.5 * fps)
        omega = world_angular_velocity(q[:n], fps, [t])[0]
        a["obj_omega"][t] = omega
        a["obj_qvel"][t, :3] = a["obj_vel"][t]
        a["obj_qvel"][t, 3:] = a["obj_rot"][t].T @ omega

    def reference(self, frames: int | None = None) -> Reference:
        """The reference of the frames so far (views, valid until the next `append`).

        Args:
            frames: Only the first frames (at least 2; all when None or more): a stream that
                reads no further saves computing the provisional poses after them. Their
                values are those of the whole reference so far.
        """
        n, a = self._num, self._arrays
        if n < 2:
            raise SequenceError("frames", f"{n} frame(s)", "use a sequence of at least 2 frames")
        m = n if frames is None else min(max(int(frames), 2), n)
        self._refresh(min(m + 1, n))  # a central difference reads the next frame
        # from three frames on, the first frame's one-sided difference and an inner frame's
        # central one are final; the last frame's is redone on every call
        if n == 2:
            self._velocities(0)
        for t in range(self._final, min(m, n - 1)) if n >= 3 else ():
            self._velocities(t)
        if m == n:
            self._final = n - 1 if n >= 3 else 0
            self._velocities(n - 1)
        else:
            self._final = max(self._final, m)
        views = {name: array[:m] for name, array in a.items()}
        return Reference(fps=self.fps, bridged=self._marks[:m], **views)


def _track_windows(window: int, finger_window: int | None) -> tuple[int, ...]:
    """The smoothing window of each `_RAW` track: `finger_window` for the finger angles (when
    given), `window` for the others."""
    return tuple(
        finger_window if name == "joints" and finger_window is not None else window for name in _RAW
    )


def smooth_pose_tracks(
    poses: list[FloatArray],
    windows: tuple[int, ...],
    order: int,
    frames: NDArray[np.int64] | None = None,
) -> list[FloatArray]:
    """The input's pose tracks (`_RAW` order, each (T, width)) smoothed at `frames` (all when
    None), each over its window (`_RAW` order; 1: as it is): positions and angles by
    `smooth_values`, orientations by `smooth_rotations`, finger angles clipped to their
    ranges."""
    smooth = [
        pose[frames if frames is not None else slice(None)].copy()
        if window == 1
        else (smooth_rotations if name.endswith("quat") else smooth_values)(
            pose, window, order, frames
        )
        for name, pose, window in zip(_RAW, poses, windows, strict=True)
    ]
    smooth[2] = np.clip(smooth[2], C.JOINT_LOWER, C.JOINT_UPPER)
    return smooth


def build_reference(
    scene: Scene,
    sequence: Sequence,
    smoothing_window: int = 1,
    smoothing_order: int = 2,
    finger_smoothing_window: int | None = None,
    bridge_frames: int | None = None,
) -> Reference:
    """Computes the reference arrays of a sequence on a scene's model (which it does not modify).

    Args:
        scene: A scene built with the sequence's hand scale.
        sequence: A kinematic sequence of at least 2 frames.
        smoothing_window: Savitzky–Golay window over the input (frames, odd; 1: none), as
            `ReferenceBuilder` (the whole sequence is smoothed at once, with the same result).
        smoothing_order: Its polynomial degree.
        finger_smoothing_window: The finger angles' window (None: `smoothing_window`).
        bridge_frames: The bridge horizon over lost frames, as `ReferenceBuilder` (None: lost
            frames are used as they are). Lost frames before the first valid one hold its pose.

    Raises:
        SequenceError: The sequence has fewer than 2 frames, or none is valid while bridging.
    """
    num = sequence.num_frames
    if num < 2:
        raise SequenceError("frames", f"{num} frame(s)", "use a sequence of at least 2 frames")
    poses = [
        sequence.hand_root_pos,
        sequence.hand_root_quat,
        sequence.hand_joints,
        sequence.obj_pos,
        sequence.obj_quat,
    ]
    marks = np.zeros(num, dtype=np.int8)
    if bridge_frames is not None and sequence.valid is not None:
        tracks, marks = bridge_tracks(
            dict(zip(_RAW, poses, strict=True)), sequence.valid, bridge_frames
        )
        poses = [tracks[name] for name in _RAW]
    windows = _track_windows(smoothing_window, finger_smoothing_window)
    if max(windows) > 1:
        poses = smooth_pose_tracks(poses, windows, smoothing_order)
    builder = ReferenceBuilder(scene, sequence.fps, capacity=num)
    for t in range(num):
        builder.append(*(pose[t] for pose in poses))
    return builder.reference()._replace(bridged=marks)
