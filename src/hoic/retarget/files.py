"""Tracker output files: keypoints and object poses in ``.npz``, ``.json`` or ``.csv``.

Columns (every format; lengths in the file's units, times in seconds):

- ``.npz``: ``keypoints`` (T, K, 3); optional ``confidence`` (T, K) in [0, 1]; ``timestamps``
  (T,) or a scalar ``fps``; the object as ``object_matrix`` (T, 4, 4) or ``object_pos`` (T, 3)
  with ``object_quat`` (T, 4) (its order named by a scalar string ``quat_order``, ``wxyz`` or
  ``xyzw``, or on the command line); optional ``camera_T_wc`` (4, 4), the camera-to-world
  transform when the poses are in camera coordinates.
- ``.json``: ``{"fps": 30 (or "timestamps": [...]), "quat_order": "wxyz" (optional),
  "camera_T_wc": [[...]] (optional), "frames": [{"keypoints": [[x, y, z], ...],
  "confidence": [...], "object_matrix": [[...]] or "object_pos": [...], "object_quat": [...]},
  ...]}``; ``null`` for a missing value.
- ``.csv``: a header, then one row per frame: ``timestamp``, ``kp{k}_x``, ``kp{k}_y``,
  ``kp{k}_z`` for k = 0..K−1 (optional ``kp{k}_c``: confidence), then ``obj_x``, ``obj_y``,
  ``obj_z`` and ``obj_qw``, ``obj_qx``, ``obj_qy``, ``obj_qz`` (the names fix the order); empty
  cells are missing.
"""

from __future__ import annotations

import csv
import io
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from hoic.errors import SequenceError
from hoic.io_utils import atomic_path, json_safe, write_text_atomic
from hoic.retarget.objects import (
    QUAT_ORDERS,
    matrices_to_pose,
    pose_matrices,
    poses_from_matrices,
)

FloatArray = NDArray[np.float64]

FORMATS = (".npz", ".json", ".csv")
_CSV_OBJECT = ("obj_x", "obj_y", "obj_z", "obj_qw", "obj_qx", "obj_qy", "obj_qz")


@dataclass(frozen=True)
class Tracking:
    """A tracker's output, as read (the file's units and frame).

    Attributes:
        times: Per frame, its time (T,), s, increasing.
        keypoints: (T, K, 3); NaN where missing.
        confidence: (T, K) in [0, 1], or None.
        object_matrix: The object's poses (T, 4, 4); NaN rows where missing.
        camera_to_world: The camera-to-world transform (4, 4) when the poses are in camera
            coordinates (the file's ``camera_T_wc``), else None.
    """

    times: FloatArray
    keypoints: FloatArray
    confidence: FloatArray | None
    object_matrix: FloatArray
    camera_to_world: FloatArray | None = None

    @property
    def num_frames(self) -> int:
        """Number of frames T."""
        return int(self.times.shape[0])


def read_tracking(path: str | os.PathLike[str], quat_order: str | None = None) -> Tracking:
    """Reads a tracker's output (see the module docstring for the columns).

    Args:
        path: A ``.npz``, ``.json`` or ``.csv`` file.
        quat_order: ``wxyz`` or ``xyzw``, for ``object_quat`` in ``.npz`` and ``.json`` files
            that do not name it themselves (``quat_order`` in the file, as `write_tracking`
            writes it).

    Raises:
        SequenceError: A field is missing, has the wrong shape, or the times do not increase;
            the file names another quaternion order than `quat_order`.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise SequenceError(
            "file", f"{path.name} has suffix {path.suffix!r}", f"give one of {', '.join(FORMATS)}"
        )
    if not path.is_file():
        raise SequenceError("file", f"{path} does not exist", "give an existing tracker file")
    if suffix == ".npz":
        with np.load(path, allow_pickle=False) as archive:
            fields = {name: archive[name] for name in archive.files}
    elif suffix == ".json":
        fields = _json_fields(path)
    else:
        fields = _csv_fields(path)
        quat_order = "wxyz"
    return _tracking(fields, _named_order(fields.pop("quat_order", None), quat_order))


def _named_order(named: object, given: str | None) -> str | None:
    """The quaternion order a file names (``quat_order``), checked against the caller's."""
    if named is None:
        return given
    order = str(np.asarray(named).reshape(-1)[0])
    if order not in QUAT_ORDERS:
        raise SequenceError(
            "quat_order", f"is {order!r} in the file", f"write one of {', '.join(QUAT_ORDERS)}"
        )
    if given is not None and given != order:
        raise SequenceError(
            "quat_order",
            f"is {order!r} in the file, but {given!r} was given",
            f"give --quat-order {order}, or none: the file names its order",
        )
    return order


def _tracking(fields: dict[str, object], quat_order: str | None) -> Tracking:
    if "keypoints" not in fields:
        raise SequenceError("keypoints", "is missing", "give the (T, K, 3) keypoints")
    keypoints = np.asarray(fields["keypoints"], dtype=np.float64)
    if keypoints.ndim != 3 or keypoints.shape[2] != 3 or keypoints.shape[0] < 2:
        raise SequenceError("keypoints", f"has shape {keypoints.shape}", "give (T ≥ 2, K, 3)")
    num = keypoints.shape[0]
    times = _times(fields, num)
    confidence = None
    if fields.get("confidence") is not None:
        confidence = np.asarray(fields["confidence"], dtype=np.float64)
        if confidence.shape != keypoints.shape[:2]:
            raise SequenceError(
                "confidence", f"has shape {confidence.shape}", f"give {keypoints.shape[:2]}"
            )
    if fields.get("object_matrix") is not None:
        matrix = poses_from_matrices(fields["object_matrix"])
    elif fields.get("object_pos") is not None and fields.get("object_quat") is not None:
        if quat_order is None:
            raise SequenceError(
                "object_quat",
                "has no named order",
                "say which order the quaternions are in: quat_order='wxyz' or 'xyzw' "
                "(hoic data import --quat-order)",
            )
        matrix = pose_matrices(fields["object_pos"], fields["object_quat"], quat_order)
    else:
        raise SequenceError(
            "object", "has no poses", "give object_matrix, or object_pos with object_quat"
        )
    if matrix.shape[0] != num:
        raise SequenceError("object", f"has {matrix.shape[0]} frames", f"give {num}, as keypoints")
    camera = fields.get("camera_T_wc")
    if camera is not None:
        camera = poses_from_matrices(np.asarray(camera, dtype=np.float64)[None], "camera_T_wc")[0]
    return Tracking(times, keypoints, confidence, matrix, camera)


def _times(fields: dict[str, object], num: int) -> FloatArray:
    if fields.get("timestamps") is not None:
        times = np.asarray(fields["timestamps"], dtype=np.float64).reshape(-1)
        if times.shape != (num,):
            raise SequenceError("timestamps", f"has shape {times.shape}", f"give ({num},), s")
        fix = "give finite, strictly increasing times in seconds"
        lost = np.flatnonzero(~np.isfinite(times))
        if lost.size:
            raise SequenceError(f"timestamps[{lost[0]}]", f"is {float(times[lost[0]])}", fix)
        back = np.flatnonzero(~(np.diff(times) > 0))
        if back.size:
            t = int(back[0]) + 1
            raise SequenceError(
                f"timestamps[{t}]", f"is {float(times[t])!r} after {float(times[t - 1])!r}", fix
            )
        return times
    if fields.get("fps") is None:
        raise SequenceError("timestamps", "are missing", "give timestamps (s) or fps")
    fps = float(np.asarray(fields["fps"]).reshape(-1)[0])
    if not np.isfinite(fps) or fps <= 0:
        raise SequenceError("fps", f"is {fps!r}", "give a positive frame rate (Hz)")
    return np.arange(num) / fps


def _json_fields(path: Path) -> dict[str, object]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        frames = data["frames"]
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError) as error:
        raise SequenceError(
            "file", f"{path.name} is not a tracker JSON ({error})", "see the documented columns"
        ) from error

    def column(name: str, shape: tuple[int, ...]) -> FloatArray | None:
        if not any(name in frame for frame in frames):
            return None
        rows = [frame.get(name) for frame in frames]
        return np.array(
            [np.full(shape, np.nan) if r is None else np.asarray(r, float) for r in rows]
        )

    first = np.asarray(frames[0].get("keypoints"), dtype=float) if frames else np.zeros((0, 3))
    fields: dict[str, object] = {
        "keypoints": column("keypoints", first.shape),
        "confidence": column("confidence", first.shape[:1]),
        "object_matrix": column("object_matrix", (4, 4)),
        "object_pos": column("object_pos", (3,)),
        "object_quat": column("object_quat", (4,)),
    }
    for name in ("fps", "timestamps", "camera_T_wc"):
        if data.get(name) is not None:
            fields[name] = np.asarray(data[name], dtype=float)
    if data.get("quat_order") is not None:
        fields["quat_order"] = data["quat_order"]
    return fields


def _csv_fields(path: Path) -> dict[str, object]:
    with path.open(newline="", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    if not rows:
        raise SequenceError("file", f"{path.name} has no rows", "give one row per frame")
    header = list(rows[0])
    missing = [c for c in ("timestamp", *_CSV_OBJECT) if c not in header]
    if missing:
        raise SequenceError("columns", f"{missing} are missing", "see the documented columns")
    count = 0
    while f"kp{count}_x" in header:
        count += 1

    def values(name: str) -> FloatArray:
        return np.array([float(r[name]) if r[name] not in ("", None) else np.nan for r in rows])

    keypoints = np.stack(
        [np.stack([values(f"kp{k}_{a}") for a in "xyz"], axis=1) for k in range(count)], axis=1
    )
    fields: dict[str, object] = {
        "timestamps": values("timestamp"),
        "keypoints": keypoints,
        "object_pos": np.stack([values(c) for c in _CSV_OBJECT[:3]], axis=1),
        "object_quat": np.stack([values(c) for c in _CSV_OBJECT[3:]], axis=1),
    }
    if count and "kp0_c" in header:
        fields["confidence"] = np.stack([values(f"kp{k}_c") for k in range(count)], axis=1)
    return fields


def write_tracking(
    path: str | os.PathLike[str], tracking: Tracking, quat_order: str = "wxyz"
) -> Path:
    """Writes `tracking` atomically in the format of `path`'s suffix (the columns `read_tracking`
    reads; object poses as position + quaternion in `quat_order` for ``.npz`` and ``.json``,
    which name it in their ``quat_order``, ``obj_q*`` columns for ``.csv``)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise SequenceError(
            "out", f"{path.name} has suffix {path.suffix!r}", f"give one of {', '.join(FORMATS)}"
        )
    pos, quat = matrices_to_pose(tracking.object_matrix)
    order = [0, 1, 2, 3] if quat_order == "wxyz" else [1, 2, 3, 0]
    if suffix == ".npz":
        arrays = {
            "keypoints": tracking.keypoints,
            "timestamps": tracking.times,
            "object_pos": pos,
            "object_quat": quat[:, order],
            "quat_order": np.array(quat_order),
        }
        if tracking.confidence is not None:
            arrays["confidence"] = tracking.confidence
        with atomic_path(path) as tmp:
            np.savez(tmp, **arrays)
    elif suffix == ".json":
        frames = [
            {
                "keypoints": tracking.keypoints[t].tolist(),
                "object_pos": pos[t].tolist(),
                "object_quat": quat[t, order].tolist(),
            }
            for t in range(tracking.num_frames)
        ]
        payload = {"timestamps": tracking.times.tolist(), "quat_order": quat_order}
        write_text_atomic(path, json.dumps(json_safe({**payload, "frames": frames})) + "\n")
    else:
        write_text_atomic(path, _csv_text(tracking, pos, quat))
    return path


def _csv_text(tracking: Tracking, pos: FloatArray, quat: FloatArray) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    count = tracking.keypoints.shape[1]
    writer.writerow(
        ["timestamp", *(f"kp{k}_{a}" for k in range(count) for a in "xyz"), *_CSV_OBJECT]
    )
    for t in range(tracking.num_frames):
        cells = [tracking.times[t], *tracking.keypoints[t].reshape(-1), *pos[t], *quat[t]]
        writer.writerow(["" if not np.isfinite(c) else repr(float(c)) for c in cells])
    return buffer.getvalue()
