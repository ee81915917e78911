"""Checks of the `hoic.sequence/1` format, and a human-readable summary of a sequence.

Every problem raises `hoic.errors.SequenceError` naming the key, the first offending frame where the
problem is per frame, the offending value and a fix. Two repairs are made silently or with a
warning instead: quaternions within 1e-3 of unit norm are normalised, and finger angles slightly
outside the hand's joint ranges are clipped (`hoic.errors.SequenceWarning`).
"""

from __future__ import annotations

import difflib
import json
import math
import warnings
from collections.abc import Callable, Collection, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hoic.constants import FORMAT, HAND_JOINT_RANGES, HAND_JOINTS, JOINT_LOWER, JOINT_UPPER
from hoic.data.sequence import (
    CAMERA_FIELDS,
    EXTRA_WIDTHS,
    GT_PREFIX,
    POSE_FIELDS,
    POSE_WIDTHS,
    SCALAR_EXTRAS,
    SERVO_TARGETS,
    Sequence,
)
from hoic.errors import SequenceError, SequenceWarning
from hoic.paths import known_object_names

QUAT_NORM_TOLERANCE = 1e-3
"""Largest accepted deviation of a quaternion's norm from 1; smaller ones are normalised."""

MAX_POSITION = 10.0
"""Largest accepted |component| of a position (m); larger values are almost surely millimetres."""

JOINT_ERROR_MARGIN = 1.0
"""How far (rad) a finger angle may lie outside its range and still be clipped, not rejected."""

MIN_FRAMES = 2

MAX_FRAMES = 216_000
"""The most frames a sequence may have unless the caller raises the limit: 2 h at 30 Hz, about
0.2 GB of poses and ground truth, and several times that while it is checked and refined."""


def check_frame_count(num_frames: int, fps: float | None, max_frames: int | None) -> None:
    """Refuses more than `max_frames` frames (None: no limit), before they are read or checked.

    Raises:
        SequenceError: The sequence is longer.
    """
    if max_frames is None or num_frames <= max_frames:
        return
    duration = f" ({num_frames / fps / 60:,.1f} min at {fps:g} Hz)" if fps else ""
    raise SequenceError(
        "frames",
        f"{num_frames:,}{duration} is more than the limit of {max_frames:,}",
        "split the recording into parts (Sequence.slice_frames), or raise the limit "
        "(--max-frames N, or max_frames=N in Python) where the memory allows",
    )


_REQUIRED: dict[str, str] = {
    "fps": "the frame rate in Hz, a float scalar",
    "object": "the object asset name, a str scalar",
    "hand_root_pos": "the hand root position per frame, (T, 3) float in m",
    "hand_root_quat": "the hand root orientation per frame, (T, 4) float wxyz",
    "hand_joints": "the 20 finger angles per frame, (T, 20) float in rad",
    "obj_pos": "the object position per frame, (T, 3) float in m",
    "obj_quat": "the object orientation per frame, (T, 4) float wxyz",
}
_OPTIONAL: tuple[str, ...] = (
    "format",
    "valid",
    *(GT_PREFIX + name for name in POSE_FIELDS),
    GT_PREFIX + SERVO_TARGETS,
    *CAMERA_FIELDS,
    "meta",
    *EXTRA_WIDTHS,
)
_ALLOWED: tuple[str, ...] = (*_REQUIRED, *_OPTIONAL)

_POSITION_FIELDS = ("hand_root_pos", "obj_pos")
_QUAT_FIELDS = ("hand_root_quat", "obj_quat")

_FLOAT_KINDS = "f"
_INT_KINDS = "iu"
_REAL_KINDS = "iuf"
_DTYPES: dict[str, type] = {_FLOAT_KINDS: np.float64, _INT_KINDS: np.int64, "b": np.bool_}
_DTYPE_NAMES: dict[str, str] = {_FLOAT_KINDS: "np.float64", _INT_KINDS: "np.int64", "b": "bool"}


def validate_sequence(
    arrays: Mapping[str, Any],
    known_objects: Collection[str] | None = None,
    max_frames: int | None = MAX_FRAMES,
) -> Sequence:
    """Checks the arrays of one sequence and returns them as a `Sequence`.

    Poses must be floating point (float32 is widened to float64); integers are rejected because
    they usually mean a unit or export mistake. Finger angles up to `JOINT_ERROR_MARGIN` (1 rad)
    outside `hoic.constants.HAND_JOINT_RANGES` are clipped with a `SequenceWarning`; angles further
    out are an error, since they point to degrees or a wrong joint order rather than tracker noise.
    The same rules apply to the ``gt_*`` fields.

    Args:
        arrays: Key → value, as stored in a `hoic.sequence/1` file (``format`` may be absent).
        known_objects: Accepted object names; ``None`` means `hoic.paths.known_object_names()`.
        max_frames: The most frames accepted (`MAX_FRAMES`; None: no limit).

    Returns:
        The validated sequence; its arrays are fresh, read-only float64 (int64 for counts and
        ``image_size``, bool for ``valid``) copies.

    Raises:
        SequenceError: On the first problem found.
    """
    if not isinstance(arrays, Mapping):
        raise SequenceError(
            "arrays",
            f"expected a mapping of key to array, got {type(arrays).__name__}",
            "pass a dict such as dict(np.load(path))",
        )
    _check_keys(arrays)
    if "format" in arrays:
        _check_format(arrays["format"])
    fps = _fps(arrays["fps"])
    object_name = _object_name(arrays["object"])

    num_frames = _num_frames(arrays["hand_root_pos"])
    check_frame_count(num_frames, fps, max_frames)
    clipped: list[str] = []
    poses = {name: _pose(name, name, arrays[name], num_frames, clipped) for name in POSE_FIELDS}
    gt = {
        name: _pose(GT_PREFIX + name, name, arrays[GT_PREFIX + name], num_frames, clipped)
        for name in POSE_FIELDS
        if GT_PREFIX + name in arrays
    }
    if GT_PREFIX + SERVO_TARGETS in arrays:
        gt[SERVO_TARGETS] = _extra(
            SERVO_TARGETS, arrays[GT_PREFIX + SERVO_TARGETS], num_frames, GT_PREFIX + SERVO_TARGETS
        )
    valid = None
    if "valid" in arrays:
        valid = _per_frame("valid", arrays["valid"], num_frames, None, "b", "bool")
    extras = {
        name: _extra(name, arrays[name], num_frames) for name in EXTRA_WIDTHS if name in arrays
    }
    camera = {name: _CAMERA[name](arrays[name]) for name in CAMERA_FIELDS if name in arrays}
    meta = _meta(arrays["meta"]) if "meta" in arrays else {}
    _check_known_object(object_name, known_objects)

    for message in clipped:
        warnings.warn(message, SequenceWarning, stacklevel=2)
    sequence = Sequence(
        fps=fps,
        object=object_name,
        **poses,
        valid=valid,
        gt=gt,
        **camera,
        meta=meta,
        extras=extras,
    )
    for value in (*poses.values(), *gt.values(), *extras.values(), *camera.values(), valid):
        if value is not None:
            value.flags.writeable = False
    return sequence


def validate_frame(frame: int, **poses: Any) -> tuple[dict[str, NDArray[np.float64]], list[str]]:
    """Checks one frame's pose fields as `validate_sequence` checks a file's: each a float
    array of its width (3, 4 or 20), finite, quaternions of unit norm (normalised), positions in
    metres, finger angles within their ranges (clipped, with a message, when slightly outside).

    Args:
        frame: The frame's index, for the messages.
        **poses: The five `POSE_FIELDS` of the frame, by name.

    Returns:
        The checked fields and the clip messages (empty when nothing was clipped).

    Raises:
        SequenceError: A field is missing, unknown or invalid (its ``frame`` is `frame`).
    """
    for name in (*POSE_FIELDS, *poses):
        if name not in poses or name not in POSE_FIELDS:
            problem = "is missing" if name not in poses else "is not a pose field"
            raise SequenceError(name, problem, f"give exactly {', '.join(POSE_FIELDS)}", frame)
    checked, clipped = {}, []
    for name in POSE_FIELDS:
        array = _as_array(name, poses[name])
        width = POSE_WIDTHS[name]
        if array.shape != (width,):
            fix = _shape_fix(width).replace(" per frame", "")
            raise SequenceError(name, f"has shape {array.shape}, expected ({width},)", fix, frame)
        try:
            checked[name] = _pose(name, name, array[None], 1, clipped)[0]
        except SequenceError as error:
            raise SequenceError(error.field, error.problem, error.fix, frame) from None
    return checked, [message.replace("at frame 0", f"at frame {frame}") for message in clipped]


def _check_format(value: Any) -> None:
    array = _as_array("format", value)
    if array.ndim != 0 or array.dtype.kind != "U" or array.item() != FORMAT:
        raise SequenceError(
            "format",
            f"is {_show(array)}, expected {FORMAT!r}",
            f"write the file with hoic.data.save_sequence, or set format to {FORMAT!r}",
        )


def summarize(seq: Sequence) -> str:
    """Returns a short multi-line description of a sequence, for the command line."""
    valid_count = int(np.count_nonzero(seq.valid_mask))
    gt = ", ".join(GT_PREFIX + name for name in seq.gt) if seq.gt else "no"
    camera = [name for name in ("camera_K", "camera_T_cw") if getattr(seq, name) is not None]
    if seq.image_size is not None:
        camera.append(f"image {seq.image_size[0]}x{seq.image_size[1]} px")
    lines = [
        f"frames:          {seq.num_frames} ({valid_count} valid)",
        f"fps:             {seq.fps:g} Hz",
        f"duration:        {seq.duration:.3f} s",
        f"object:          {seq.object}",
        f"ground truth:    {gt}",
        f"root position:   {_axis_ranges(seq.hand_root_pos)} m",
        f"object position: {_axis_ranges(seq.obj_pos)} m",
        f"finger angles:   {seq.hand_joints.min():.3f}..{seq.hand_joints.max():.3f} rad",
        f"camera:          {', '.join(camera) if camera else 'no'}",
        f"extras:          {', '.join(seq.extras) if seq.extras else 'no'}",
    ]
    if seq.meta:
        lines.append(f"meta:            {', '.join(sorted(seq.meta))}")
    return "\n".join(lines)


def _axis_ranges(values: NDArray[np.float64]) -> str:
    return "  ".join(
        f"{axis} {lo:.3f}..{hi:.3f}"
        for axis, lo, hi in zip("xyz", values.min(axis=0), values.max(axis=0), strict=True)
    )


def _check_keys(arrays: Mapping[str, Any]) -> None:
    for key in arrays:
        if key not in _ALLOWED:
            close = difflib.get_close_matches(str(key), _ALLOWED, n=1)
            hint = f"did you mean {close[0]!r}? " if close else ""
            raise SequenceError(
                str(key),
                "unknown key",
                f"{hint}allowed keys are {', '.join(_ALLOWED)}",
            )
    for key, description in _REQUIRED.items():
        if key not in arrays:
            raise SequenceError(key, "required key is missing", f"add {key}: {description}")


def _as_array(name: str, value: Any) -> NDArray[Any]:
    try:
        return np.asarray(value)
    except (ValueError, TypeError) as exc:
        raise SequenceError(
            name, f"is not a rectangular array ({exc})", "store one row per frame, all rows alike"
        ) from None


def _show(value: Any) -> str:
    if isinstance(value, np.ndarray) and value.ndim > 0:
        return np.array2string(
            value,
            separator=", ",
            max_line_width=10_000,
            formatter={"float_kind": lambda v: f"{v:.6g}"},
        ).replace("\n", "")
    return repr(value.item() if isinstance(value, np.ndarray | np.generic) else value)


def _fps(value: Any) -> float:
    array = _as_array("fps", value)
    if array.ndim != 0 or array.dtype.kind not in _REAL_KINDS:
        raise SequenceError(
            "fps",
            f"is {_show(array)} ({array.dtype}, shape {array.shape}), expected a number",
            "store the frame rate in Hz as a float scalar, e.g. np.float64(30.0)",
        )
    fps = float(array)
    if not math.isfinite(fps) or fps <= 0.0:
        raise SequenceError("fps", f"is {fps}, expected a positive finite number", "set fps in Hz")
    return fps


def _object_name(value: Any) -> str:
    array = _as_array("object", value)
    if array.ndim != 0 or array.dtype.kind != "U":
        raise SequenceError(
            "object",
            f"is {_show(array)} ({array.dtype}, shape {array.shape}), expected a str",
            "store the object asset name as a str scalar, e.g. np.str_('box')",
        )
    return str(array.item())


def _check_known_object(name: str, known_objects: Collection[str] | None) -> None:
    known = list(known_objects) if known_objects is not None else known_object_names()
    if name not in known:
        raise SequenceError(
            "object",
            f"unknown object {name!r}",
            f"use one of {', '.join(known) or '(none)'}, or import the mesh first with "
            "`hoic assets import`",
        )


def _num_frames(value: Any) -> int:
    positions = _per_frame("hand_root_pos", value, None, 3, _FLOAT_KINDS, "floating-point")
    if positions.shape[0] < MIN_FRAMES:
        raise SequenceError(
            "hand_root_pos",
            f"has {positions.shape[0]} frame(s), at least {MIN_FRAMES} are needed",
            "provide a sequence of two or more frames",
        )
    return int(positions.shape[0])


def _per_frame(
    name: str,
    value: Any,
    num_frames: int | None,
    width: int | None,
    kinds: str,
    kind_name: str,
) -> NDArray[Any]:
    """Returns a checked copy of a per-frame array: dtype, shape (T,) or (T, width), finite."""
    array = _as_array(name, value)
    if array.dtype.kind not in kinds:
        raise SequenceError(
            name,
            f"has dtype {array.dtype}, expected {kind_name}",
            f"convert it, e.g. {name}.astype({_DTYPE_NAMES[kinds]})",
        )
    ndim, expected = (1, "(T,)") if width is None else (2, f"(T, {width})")
    if array.ndim != ndim or (width is not None and array.shape[1] != width):
        raise SequenceError(
            name, f"has shape {array.shape}, expected {expected}", _shape_fix(width)
        )
    if num_frames is not None and array.shape[0] != num_frames:
        raise SequenceError(
            name,
            f"has {array.shape[0]} frames, hand_root_pos has {num_frames}",
            "give every per-frame key the same number of frames",
        )
    array = np.array(array, dtype=_DTYPES[kinds])
    if kinds == _FLOAT_KINDS:
        bad = ~np.isfinite(array)
        if bad.any():
            frame = _first_frame(bad)
            raise SequenceError(
                name,
                f"non-finite value {_show(array[frame])}",
                "fill lost frames with the last good value and mark them valid = False",
                frame=frame,
            )
    return array


def _shape_fix(width: int | None) -> str:
    if width is None:
        return "store one value per frame"
    if width == len(HAND_JOINTS):
        return f"store the {width} finger angles per frame in hoic.constants.HAND_JOINTS order"
    if width == 4:
        return "store one wxyz quaternion per frame"
    return "store one row of 3 values (x, y, z) per frame"


def _first_frame(bad: NDArray[np.bool_]) -> int:
    rows = bad.reshape(bad.shape[0], -1).any(axis=1)
    return int(np.argmax(rows))


def _pose(
    name: str, base: str, value: Any, num_frames: int, clipped: list[str]
) -> NDArray[np.float64]:
    """Returns a checked pose array; appends a warning message to ``clipped`` when clipping."""
    array = _per_frame(name, value, num_frames, POSE_WIDTHS[base], _FLOAT_KINDS, "floating-point")
    if base in _QUAT_FIELDS:
        return _unit_quats(name, array)
    if base in _POSITION_FIELDS:
        _check_metres(name, array)
        return array
    array, message = _clip_joints(name, array)
    if message:
        clipped.append(message)
    return array


def _unit_quats(name: str, quats: NDArray[np.float64]) -> NDArray[np.float64]:
    with np.errstate(over="ignore"):  # a norm past 1e308 is inf, and refused as any other
        norms = np.linalg.norm(quats, axis=1)
    bad = np.abs(norms - 1.0) > QUAT_NORM_TOLERANCE
    if bad.any():
        frame = _first_frame(bad)
        raise SequenceError(
            name,
            f"quaternion {_show(quats[frame])} has norm {norms[frame]:.6g}, expected 1 "
            f"(tolerance {QUAT_NORM_TOLERANCE:g})",
            "normalise the quaternions (q / |q|) and check they are wxyz, scalar first",
            frame=frame,
        )
    # Plain division keeps each quaternion's sign, so a continuous track stays continuous.
    return quats / norms[:, None]


def _check_metres(name: str, positions: NDArray[np.float64]) -> None:
    bad = np.abs(positions) > MAX_POSITION
    if bad.any():
        frame = _first_frame(bad)
        raise SequenceError(
            name,
            f"position {_show(positions[frame])} is more than {MAX_POSITION:g} m from the origin "
            "along an axis; it looks like millimetres",
            "positions are in metres: divide by 1000 to convert mm to m",
            frame=frame,
        )


def _clip_joints(name: str, angles: NDArray[np.float64]) -> tuple[NDArray[np.float64], str]:
    """Returns the angles clipped to the joint ranges and a warning message ('' if none)."""
    lower, upper = JOINT_LOWER, JOINT_UPPER
    excess = np.maximum(lower - angles, angles - upper)
    if excess.max() <= 0.0:
        return angles, ""
    frame, joint = np.unravel_index(int(np.argmax(excess)), excess.shape)
    worst = HAND_JOINTS[joint]
    value = angles[frame, joint]
    lo, hi = HAND_JOINT_RANGES[worst]
    if excess[frame, joint] > JOINT_ERROR_MARGIN:
        first = _first_frame(excess > JOINT_ERROR_MARGIN)
        joint = int(np.argmax(excess[first]))
        lo, hi = HAND_JOINT_RANGES[HAND_JOINTS[joint]]
        raise SequenceError(
            name,
            f"{HAND_JOINTS[joint]} = {angles[first, joint]:.4g} rad is more than "
            f"{JOINT_ERROR_MARGIN:g} rad outside its range [{lo:g}, {hi:g}]",
            "store angles in radians (np.deg2rad converts degrees) in "
            "hoic.constants.HAND_JOINTS order",
            frame=first,
        )
    count = int(np.count_nonzero(excess > 0.0))
    message = (
        f"{name}: clipped {count} value(s) to the hand's joint ranges; worst: {worst} = "
        f"{value:.4g} rad at frame {frame}, range [{lo:g}, {hi:g}]"
    )
    return np.clip(angles, lower, upper), message


def _extra(name: str, value: Any, num_frames: int, key: str | None = None) -> NDArray[Any]:
    """Returns a checked per-frame field of `EXTRA_WIDTHS`, stored under `key` (default `name`)."""
    width = EXTRA_WIDTHS[name]
    key = key or name
    if width is not None or name in SCALAR_EXTRAS:
        return _per_frame(key, value, num_frames, width, _FLOAT_KINDS, "floating-point")
    counts = _per_frame(key, value, num_frames, None, _INT_KINDS, "integer")
    negative = counts < 0
    if negative.any():
        frame = _first_frame(negative)
        raise SequenceError(
            key,
            f"count {counts[frame]} is negative",
            "store a non-negative count per frame",
            frame=frame,
        )
    return counts


def _fixed(name: str, value: Any, shape: tuple[int, ...], kinds: str, fix: str) -> NDArray[Any]:
    """Returns a checked copy of a fixed-shape array (not per frame)."""
    array = _as_array(name, value)
    if array.dtype.kind not in kinds or array.shape != shape:
        raise SequenceError(
            name, f"has dtype {array.dtype} and shape {array.shape}, expected {shape}", fix
        )
    array = np.array(array, dtype=np.float64 if "f" in kinds else np.int64)
    if not np.isfinite(array).all():
        raise SequenceError(name, f"non-finite value {_show(array)}", fix)
    return array


def _intrinsics(value: Any) -> NDArray[np.float64]:
    return _fixed(
        "camera_K", value, (3, 3), _REAL_KINDS, "store the 3×3 OpenCV intrinsics matrix in px"
    )


def _world_to_camera(value: Any) -> NDArray[np.float64]:
    fix = "store the 4×4 world-to-camera transform [[R, t], [0, 0, 0, 1]] (t in m)"
    transform = _fixed("camera_T_cw", value, (4, 4), _REAL_KINDS, fix)
    if not np.allclose(transform[3], (0.0, 0.0, 0.0, 1.0)):
        raise SequenceError(
            "camera_T_cw", f"last row is {_show(transform[3])}, expected [0, 0, 0, 1]", fix
        )
    return transform


def _image_size(value: Any) -> NDArray[np.int64]:
    fix = "store (width, height) in px as two positive integers"
    size = _fixed("image_size", value, (2,), _INT_KINDS, fix)
    if (size <= 0).any():
        raise SequenceError("image_size", f"is {_show(size)}, expected positive sizes", fix)
    return size


def _meta(value: Any) -> dict[str, Any]:
    fix = "store meta as a JSON object string, e.g. json.dumps({'source': 'tracker'})"
    array = _as_array("meta", value)
    if array.ndim != 0 or array.dtype.kind != "U":
        raise SequenceError("meta", f"has dtype {array.dtype} and shape {array.shape}", fix)
    try:
        meta = json.loads(str(array.item()))
    except json.JSONDecodeError as exc:
        raise SequenceError("meta", f"is not valid JSON ({exc})", fix) from None
    if not isinstance(meta, dict):
        raise SequenceError("meta", f"is JSON {type(meta).__name__}, expected an object", fix)
    return meta


_CAMERA: dict[str, Callable[[Any], NDArray[Any]]] = {
    "camera_K": _intrinsics,
    "camera_T_cw": _world_to_camera,
    "image_size": _image_size,
}
