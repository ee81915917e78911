"""The in-memory form of one `hoic.sequence/1` sequence.

A `Sequence` is normally obtained from `hoic.data.validate_sequence` or `hoic.data.load_sequence`,
which check every field and return read-only arrays, so that a validated sequence stays valid (copy
an array before changing it). The constructor itself checks nothing.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hoic.constants import FORMAT, NUM_FINGER_JOINTS, NUM_HAND_DOFS
from hoic.errors import SequenceError

POSE_FIELDS: tuple[str, ...] = (
    "hand_root_pos",
    "hand_root_quat",
    "hand_joints",
    "obj_pos",
    "obj_quat",
)
"""The required per-frame fields, in the order they are checked; each may have a ``gt_`` twin."""

POSE_WIDTHS: dict[str, int] = {
    "hand_root_pos": 3,
    "hand_root_quat": 4,
    "hand_joints": NUM_FINGER_JOINTS,
    "obj_pos": 3,
    "obj_quat": 4,
}
"""Second dimension of each pose field: (T, width)."""

GT_PREFIX = "gt_"

EXTRA_WIDTHS: dict[str, int | None] = {
    "compensation_force": 3,
    "compensation_torque": 3,
    "residual_force": 3,
    "residual_torque": 3,
    "contact_force": 3,
    "contact_torque": 3,
    "num_contacts": None,
    "reset": None,
    "bridged": None,
    "servo_targets": NUM_HAND_DOFS,
    "fit_residual": None,
}
"""Per-frame fields beyond the poses, of refined outputs and of simulated ground truth: (T, width),
or (T,) where the width is ``None`` (counts, except the `SCALAR_EXTRAS`).

Forces are in N and torques in N·m, world frame, about the object's centre of mass;
``contact_force``/``contact_torque`` are what the simulated contacts (hand and table) exert on the
object at the last simulator step of the frame; ``num_contacts`` counts hand–object contacts;
``reset`` is 1 where the refiner lost the input and put the simulation back on it (the frame is
then the input's pose), else 0. ``bridged`` is how a refinement found the input of each frame:
0 where the tracker had it, 1 where the frame was lost and its input interpolated towards the
next valid frame, 2 where it held the last valid frame (`hoic.envs.bridge`); a refinement keeps
the input's ``valid``, so its lost frames stay marked. ``servo_targets`` (simulated ground
truth only) are the hand's actuator targets in `hoic.constants.HAND_DOFS` order (root slides in
m, root hinges and finger joints in rad) during the simulator step that ended at the frame: with
the generator's servo gains (``meta["settings"]["model"]``) they are what moved the hand. A
tracker's output keeps them as ``gt_servo_targets``, evaluation-only like every ``gt_*`` field.
``fit_residual`` (imported keypoints only, `hoic.retarget`) is the mean distance (m) of the
fitted hand's keypoints from the tracker's, 0 on frames that could not be fitted (lost).
"""

SCALAR_EXTRAS: tuple[str, ...] = ("fit_residual",)
"""The (T,) extras that are real numbers rather than counts."""

SERVO_TARGETS = "servo_targets"
"""The ground truth's servo targets: a field of a simulated sequence, ``gt_servo_targets`` in a
tracked one (see `EXTRA_WIDTHS`)."""

CAMERA_FIELDS: tuple[str, ...] = ("camera_K", "camera_T_cw", "image_size")

HAND_SCALE_KEY = "hand_scale"
"""``meta`` key: size of the hand the pose fields describe, relative to hoic's hand (default 1)."""
GT_HAND_SCALE_KEY = "gt_hand_scale"
"""``meta`` key: the same for the ``gt_*`` fields (default: the pose fields' scale)."""


@dataclass(frozen=True, eq=False)
class Sequence:
    """One hand-object sequence of T frames.

    Attributes:
        fps: Frame rate (Hz), finite and positive.
        object: Object asset name (built-in or imported).
        hand_root_pos: Hand root position (m, world frame), shape (T, 3), float64.
        hand_root_quat: Hand root orientation, unit quaternions wxyz (world frame), shape (T, 4).
        hand_joints: Finger angles (rad) in `hoic.constants.HAND_JOINTS` order, shape (T, 20).
        obj_pos: Object body origin (m, world frame), shape (T, 3).
        obj_quat: Object orientation, unit quaternions wxyz, shape (T, 4).
        valid: False where the tracker lost the frame, shape (T,) bool; ``None`` means all valid.
        gt: Ground truth of the pose fields, keyed by the base name (``"obj_pos"``, not
            ``"gt_obj_pos"``), same shapes, and optionally the truth's ``servo_targets``
            (T, 26); for evaluation only.
        camera_K: OpenCV intrinsics, shape (3, 3), or ``None``.
        camera_T_cw: World-to-camera transform, shape (4, 4), or ``None``.
        image_size: Image (width, height) in px, shape (2,) int64, or ``None``.
        meta: Free-form JSON object (source, generator, seed, tracker settings).
        extras: Per-frame outputs of refinement, keyed by name (see `EXTRA_WIDTHS`).
    """

    fps: float
    object: str
    hand_root_pos: NDArray[np.float64]
    hand_root_quat: NDArray[np.float64]
    hand_joints: NDArray[np.float64]
    obj_pos: NDArray[np.float64]
    obj_quat: NDArray[np.float64]
    valid: NDArray[np.bool_] | None = None
    gt: dict[str, NDArray[np.float64]] = field(default_factory=dict)
    camera_K: NDArray[np.float64] | None = None  # noqa: N815 (the file's key)
    camera_T_cw: NDArray[np.float64] | None = None  # noqa: N815 (the file's key)
    image_size: NDArray[np.int64] | None = None
    meta: dict[str, Any] = field(default_factory=dict)
    extras: dict[str, NDArray[Any]] = field(default_factory=dict)

    @property
    def num_frames(self) -> int:
        """Number of frames T."""
        return int(self.hand_root_pos.shape[0])

    @property
    def duration(self) -> float:
        """Time from the first to the last frame (s): (T − 1) / fps."""
        return (self.num_frames - 1) / self.fps

    @property
    def has_ground_truth(self) -> bool:
        """Whether any ``gt_*`` field is present."""
        return bool(self.gt)

    @property
    def hand_scale(self) -> float:
        """Size of the hand of the pose fields (``meta["hand_scale"]``, default 1)."""
        return float(self.meta.get(HAND_SCALE_KEY, 1.0))

    @property
    def gt_hand_scale(self) -> float:
        """Size of the hand of the ``gt_*`` fields (``meta["gt_hand_scale"]``, default
        `hand_scale`): a tracker fits hoic's hand to a real hand of another size."""
        return float(self.meta.get(GT_HAND_SCALE_KEY, self.hand_scale))

    @property
    def valid_mask(self) -> NDArray[np.bool_]:
        """Per-frame validity, shape (T,) bool; all true when the file has no ``valid``."""
        if self.valid is None:
            return np.ones(self.num_frames, dtype=bool)
        return self.valid

    def to_arrays(self) -> dict[str, Any]:
        """Returns the file's key-value form, including ``format``; ``meta`` as a JSON string.

        Raises:
            SequenceError: ``meta`` cannot be written as JSON.
        """
        arrays: dict[str, Any] = {
            "format": np.str_(FORMAT),
            "fps": np.float64(self.fps),
            "object": np.str_(self.object),
        }
        arrays.update({name: getattr(self, name) for name in POSE_FIELDS})
        arrays.update({GT_PREFIX + name: value for name, value in self.gt.items()})
        optional = {name: getattr(self, name) for name in ("valid", *CAMERA_FIELDS)}
        arrays.update({name: value for name, value in optional.items() if value is not None})
        if self.meta:
            try:
                arrays["meta"] = np.str_(json.dumps(self.meta, sort_keys=True))
            except (TypeError, ValueError) as exc:
                raise SequenceError(
                    "meta", f"cannot be written as JSON ({exc})", "keep only JSON types in meta"
                ) from None
        arrays.update(self.extras)
        return arrays

    def slice_frames(self, start: int | None = None, stop: int | None = None) -> Sequence:
        """Returns frames ``start:stop`` (Python slice rules) as a new sequence.

        Raises:
            SequenceError: The slice holds fewer than 2 frames.
        """
        frames = slice(start, stop)
        count = len(range(*frames.indices(self.num_frames)))
        if count < 2:
            raise SequenceError(
                "frames",
                f"slice {start}:{stop} of {self.num_frames} frames holds {count}",
                "choose a range of at least 2 frames",
            )
        return dataclasses.replace(
            self,
            **{name: getattr(self, name)[frames] for name in POSE_FIELDS},
            valid=None if self.valid is None else self.valid[frames],
            gt={name: value[frames] for name, value in self.gt.items()},
            extras={name: value[frames] for name, value in self.extras.items()},
        )
