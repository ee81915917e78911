"""The `hoic.stream/1` protocol: the messages between a tracker (client) and `hoic serve`.

Every message is one object with a ``type``. JSON in WebSocket text frames, or MessagePack in
binary frames: the server answers a session in the encoding of its ``hello``. Floats travel as
IEEE doubles both ways (JSON through Python's shortest round-trip form), so a refinement over
the network equals the one in process bit for bit. docs/stream.md has an example exchange.

Client → server: ``hello`` (opens the session), ``frame`` (one tracked frame), ``bye`` (ends
it). Server → client: ``welcome``, ``refined`` (a frame N behind), ``busy`` (overload),
``error`` (a message refused; the session goes on), ``bye`` (the last frames are out).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from numbers import Integral, Real
from typing import Any

import msgpack
import numpy as np

from hoic.data.sequence import POSE_FIELDS
from hoic.errors import HoicError, SequenceError
from hoic.refine.control import RefinedFrame
from hoic.scene.state import HandObjectState

PROTOCOL = "hoic.stream/1"

OVERLOAD_POLICIES = ("drop-oldest", "block")
"""What a session does when frames arrive faster than it refines them: drop the oldest queued
frame (it becomes a lost frame, bridged like a tracker's) or stop reading until there is room
(the client's sends wait: TCP back-pressure)."""

CLIENT_TYPES = ("hello", "frame", "bye")
SERVER_TYPES = ("welcome", "refined", "busy", "error", "bye")

_CAMERA_SHAPES = {"K": (3, 3), "T_cw": (4, 4), "image_size": (2,)}


class ProtocolError(HoicError):
    """A message does not follow `hoic.stream/1`.

    Attributes:
        field: The offending field (``"type"``, ``"hand_joints"``, ...).
        value: A short form of the offending value.
        problem: What is wrong with it.
        fix: How to send it right.
    """

    def __init__(self, field: str, value: Any, problem: str, fix: str) -> None:
        self.field = field
        self.value = _short(value)
        self.problem = problem
        self.fix = fix
        super().__init__(f"{field}: {self.value} {problem}. Fix: {fix}")


@dataclass(frozen=True)
class Hello:
    """A session's opening: what is tracked and how.

    Attributes:
        object_name: The tracked object (a policy for it must be served).
        fps: The tracker's frame rate (Hz); must be the policy's.
        hand_scale: The tracked hand's size (`Sequence.hand_scale`).
        overload: The session's overload policy (`OVERLOAD_POLICIES`), or None: the server's.
        as_object: Refine this object with another object's policy (its name), or None.
        camera: Optional camera (``K`` (3, 3), ``T_cw`` (4, 4), ``image_size`` (2,)).
        binary: The session speaks MessagePack (its hello came in a binary frame).
    """

    object_name: str
    fps: float
    hand_scale: float = 1.0
    overload: str | None = None
    as_object: str | None = None
    camera: dict[str, np.ndarray] | None = None
    binary: bool = False


@dataclass(frozen=True)
class FrameMessage:
    """One tracked frame as a client sent it.

    Attributes:
        state: The pose (None for a lost frame sent without one).
        index: The tracker's frame number, or None.
        timestamp: The frame's time (s), or None.
        valid: False where the tracker lost the frame.
    """

    state: HandObjectState | None
    index: int | None
    timestamp: float | None
    valid: bool


def encode(message: dict[str, Any], binary: bool) -> str | bytes:
    """One message as a WebSocket frame's payload: JSON text, or MessagePack bytes."""
    plain = _plain(message)
    return msgpack.packb(plain) if binary else json.dumps(plain, allow_nan=False)


def decode(payload: str | bytes) -> dict[str, Any]:
    """A received payload as a message (JSON from text frames, MessagePack from binary ones).

    Raises:
        ProtocolError: Not JSON / MessagePack, not an object, or without a known ``type``.
    """
    try:
        if isinstance(payload, str):
            message = json.loads(payload)
        else:
            message = msgpack.unpackb(payload, raw=False, strict_map_key=False)
    except (ValueError, msgpack.UnpackException, TypeError) as error:
        kind = "JSON" if isinstance(payload, str) else "MessagePack"
        raise ProtocolError(
            "message", payload[:40], f"is not {kind} ({error})", f"send one {kind} object"
        ) from None
    if not isinstance(message, dict):
        raise ProtocolError(
            "message", message, "is not an object", 'send {"type": ..., ...} objects'
        )
    kind = message.get("type")
    if kind not in CLIENT_TYPES + SERVER_TYPES:
        raise ProtocolError(
            "type", kind, "is not a message type", f"use one of {', '.join(CLIENT_TYPES)}"
        )
    return message


def parse_hello(message: dict[str, Any], binary: bool) -> Hello:
    """Reads a ``hello`` message.

    Raises:
        ProtocolError: A field is missing or invalid.
    """
    _expect(message, "hello")
    protocol = message.get("protocol", PROTOCOL)
    if protocol != PROTOCOL:
        raise ProtocolError("protocol", protocol, "is not spoken here", f"use {PROTOCOL!r}")
    name = message.get("object")
    if not isinstance(name, str) or not name:
        raise ProtocolError("object", name, "is not an object name", 'name it, e.g. "box"')
    fps = _positive(message, "fps", None)
    hand_scale = _positive(message, "hand_scale", 1.0)
    overload = message.get("overload")
    if overload is not None and overload not in OVERLOAD_POLICIES:
        raise ProtocolError(
            "overload", overload, "is not an overload policy", f"use {OVERLOAD_POLICIES}"
        )
    as_object = message.get("as_object")
    if as_object is not None and not isinstance(as_object, str):
        raise ProtocolError("as_object", as_object, "is not an object name", "name the policy's")
    return Hello(
        object_name=name,
        fps=fps,
        hand_scale=hand_scale,
        overload=overload,
        as_object=as_object,
        camera=_camera(message.get("camera")),
        binary=binary,
    )


def parse_frame(message: dict[str, Any]) -> FrameMessage:
    """Reads a ``frame`` message (its pose is checked by the refiner, as a file's).

    Raises:
        ProtocolError: A field is missing or of the wrong kind.
    """
    _expect(message, "frame")
    index = message.get("index")
    if index is not None and (isinstance(index, bool) or not isinstance(index, Integral)):
        raise ProtocolError("index", index, "is not an integer", "number frames 0, 1, 2, ...")
    timestamp = message.get("timestamp")
    if timestamp is not None and (
        isinstance(timestamp, bool)
        or not isinstance(timestamp, Real)
        or not math.isfinite(timestamp)
    ):
        raise ProtocolError("timestamp", timestamp, "is not a time", "give seconds as a number")
    valid = message.get("valid", True)
    if not isinstance(valid, bool):
        raise ProtocolError("valid", valid, "is not true or false", "send a boolean")
    present = [name for name in POSE_FIELDS if message.get(name) is not None]
    if not present and not valid:
        state = None
    else:
        for name in POSE_FIELDS:
            if message.get(name) is None:
                raise ProtocolError(
                    name, None, "is missing", f"send {', '.join(POSE_FIELDS)} (lists of numbers)"
                )
        state = HandObjectState(**{name: _numbers(message, name) for name in POSE_FIELDS})
    return FrameMessage(state, None if index is None else int(index), timestamp, valid)


def frame_message(
    state: HandObjectState | None,
    index: int | None = None,
    timestamp: float | None = None,
    valid: bool = True,
) -> dict[str, Any]:
    """A ``frame`` message of one tracked frame."""
    message: dict[str, Any] = {"type": "frame", "valid": bool(valid)}
    if index is not None:
        message["index"] = int(index)
    if timestamp is not None:
        message["timestamp"] = float(timestamp)
    if state is not None:
        message.update({name: getattr(state, name) for name in POSE_FIELDS})
    return message


def refined_message(frame: RefinedFrame) -> dict[str, Any]:
    """A ``refined`` message of a refined frame (the server adds its timing)."""
    return {
        "type": "refined",
        "index": frame.index,
        **{name: getattr(frame.state, name) for name in POSE_FIELDS},
        "compensation": frame.compensation,
        "residual": frame.residual,
        "contact": frame.contact,
        "num_contacts": frame.num_contacts,
        "reset": frame.reset,
        "bridged": frame.bridged,
    }


def parse_refined(message: dict[str, Any]) -> RefinedFrame:
    """The refined frame of a ``refined`` message (the client's side)."""
    _expect(message, "refined")
    state = HandObjectState(**{name: _numbers(message, name) for name in POSE_FIELDS})
    return RefinedFrame(
        index=int(message["index"]),
        state=state,
        compensation=_numbers(message, "compensation"),
        residual=_numbers(message, "residual"),
        contact=_numbers(message, "contact"),
        num_contacts=int(message["num_contacts"]),
        reset=bool(message["reset"]),
        bridged=int(message["bridged"]),
    )


def error_message(error: Exception) -> dict[str, Any]:
    """An ``error`` message naming the field, the value, the problem and the fix."""
    if isinstance(error, ProtocolError):
        fields = {
            "field": error.field,
            "value": error.value,
            "problem": error.problem,
            "fix": error.fix,
        }
    elif isinstance(error, SequenceError):  # its problem quotes the value
        fields = {"field": error.field, "value": None, "problem": error.problem, "fix": error.fix}
        if error.frame is not None:
            fields["frame"] = error.frame
    else:
        fields = {"field": "message", "value": None, "problem": str(error), "fix": ""}
    return {"type": "error", **fields, "message": str(error)}


def _expect(message: dict[str, Any], kind: str) -> None:
    if message.get("type") != kind:
        raise ProtocolError("type", message.get("type"), f"is not {kind!r}", f"send a {kind}")


def _positive(message: dict[str, Any], name: str, default: float | None) -> float:
    value = message.get(name, default)
    if (
        isinstance(value, bool)
        or not isinstance(value, Real)
        or not math.isfinite(value)
        or value <= 0
    ):
        raise ProtocolError(name, value, "is not a positive number", f"give {name} > 0")
    return float(value)


def _numbers(message: dict[str, Any], name: str) -> np.ndarray:
    value = message.get(name)
    if not isinstance(value, list) or not all(
        isinstance(x, Real) and not isinstance(x, bool) for x in value
    ):
        raise ProtocolError(name, value, "is not a list of numbers", "send [x, y, ...]")
    return np.array(value, dtype=np.float64)


def _camera(camera: Any) -> dict[str, np.ndarray] | None:
    if camera is None:
        return None
    if not isinstance(camera, dict):
        raise ProtocolError("camera", camera, "is not an object", "send {K, T_cw, image_size}")
    out = {}
    for key, shape in _CAMERA_SHAPES.items():
        try:
            array = np.array(camera.get(key), dtype=np.float64)
        except (TypeError, ValueError):
            array = np.zeros(0)
        if array.shape != shape or not np.all(np.isfinite(array)):
            raise ProtocolError(
                f"camera.{key}",
                camera.get(key),
                f"is not a finite {shape} array",
                "send nested lists",
            )
        out[key] = array
    return out


def _plain(value: Any) -> Any:
    """Numpy values as plain Python ones (lists, floats, ints, bools)."""
    if isinstance(value, dict):
        return {key: _plain(item) for key, item in value.items()}
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [_plain(item) for item in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def _short(value: Any) -> Any:
    """A value small enough to quote back (long lists and strings cut)."""
    if isinstance(value, (bytes, bytearray)):
        value = bytes(value[:40]).hex()
    if isinstance(value, str) and len(value) > 80:
        return value[:77] + "..."
    if isinstance(value, list) and len(value) > 8:
        return [_short(v) for v in value[:8]] + ["..."]
    if isinstance(value, dict):
        return {"keys": sorted(str(key) for key in value)[:8]}
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value
