"""Streaming refinement: frames in as a tracker delivers them, refined frames out after a fixed
look-ahead."""

from __future__ import annotations

import math
import warnings
from numbers import Integral, Real

import numpy as np

from hoic.data.sequence import POSE_FIELDS
from hoic.data.validate import MAX_FRAMES, validate_frame
from hoic.envs.reference import ReferenceBuilder
from hoic.errors import ConfigError, SequenceError, SequenceWarning
from hoic.policy import Policy
from hoic.refine.control import (
    ControlLoop,
    RefinedFrame,
    check_stand_in,
    policy_actor,
    stand_in_fix,
    warn_stand_in,
)
from hoic.scene.state import HandObjectState

_UNIT = 1e-12
"""A quaternion whose norm is this close to 1 is used as given (normalising it again would
change its last bits, and the stream would no longer equal the offline refinement)."""


class StreamingRefiner:
    """Refines a stream of tracked frames with a look-ahead of N frames.

    The refined frame t comes out of the `push` of input frame t + N; `flush` returns the rest
    once the stream ends. On the same frames (lost ones included) the output equals
    `refine_sequence`'s. With input smoothing over W frames the first frames' smoothed poses
    depend on the stream's first W frames, so nothing comes out before frame W − 1 has arrived
    (2 s with the shipped policies' 61-frame finger window); the frames then due come out
    together.

    Frames carry their place in the stream: an index (counted from the first frame's) or a
    timestamp (s, from the first frame's; rounded to the policy's rate), or neither, when each
    push is the next frame. Frames that a later index or timestamp skips are lost frames, as
    are frames pushed with ``valid=False``: the reference bridges them (`EnvConfig.bridge_frames`).

    Args:
        policy: The policy (`hoic.policy.Policy.load`).
        object_name: The tracked object; must be the policy's.
        lookahead: N ≥ the policy's future frames and ≥ 2 (the first frame's velocity is a
            one-sided difference over three frames), plus the frames its input waits for
            (`EnvConfig.input_delay`: the smoothing and the lost frames' bridge); that least
            value by default.
        hand_scale: The size of the tracked hand (`Sequence.hand_scale`).
        max_gap: The longest run of lost frames a push may skip (s); a longer pause is
            refused (start a new refiner after it).
        max_frames: The most frames of one stream (`hoic.data.validate.MAX_FRAMES`, 2 h at
            30 Hz, as for files; None: no limit). The refiner keeps every frame's reference
            (3 kB a frame), so a stream's memory grows with its length: a longer one is
            refused, to be continued in a new refiner.
        as_object: Refine another object than the policy's anyway (a scan of it under its own
            name): the policy's object's name. The tracked object's own geometry is simulated;
            a warning is logged and `as_object` keeps it.

    Attributes:
        as_object: The policy's object where it stands in for the tracked one, else None.

    Raises:
        ConfigError: Another object than the policy's (without ``as_object``), an
            ``as_object`` that is not the policy's object, or a look-ahead it cannot use.
    """

    def __init__(
        self,
        policy: Policy,
        object_name: str,
        lookahead: int | None = None,
        hand_scale: float = 1.0,
        max_gap: float = 10.0,
        max_frames: int | None = MAX_FRAMES,
        *,
        as_object: str | None = None,
    ) -> None:
        self.as_object = check_stand_in(policy, object_name, as_object)
        if self.as_object is None and object_name != policy.object_name:
            raise ConfigError(
                f"object {object_name!r}: the policy was trained for {policy.object_name!r}; "
                f"{stand_in_fix(object_name, policy.object_name)}"
            )
        config = policy.env_config
        future, delay = config.future_frames, config.input_delay
        least = max(future, 2) + delay
        self.lookahead = least if lookahead is None else int(lookahead)
        if self.lookahead < least:
            raise ConfigError(
                f"lookahead = {self.lookahead}: the policy observes {future} future frames, "
                f"the first frame's velocity needs 2 and the input's smoothing and bridge "
                f"{delay} more; use lookahead >= {least}"
            )
        if not (math.isfinite(max_gap) and max_gap >= 0):
            raise ConfigError(f"max_gap = {max_gap!r} s is invalid; use a duration >= 0")
        self.fps = config.policy_frequency
        self._max_gap = round(max_gap * self.fps)
        self._max_frames = max_frames
        if self.as_object is not None:
            warn_stand_in(object_name, self.as_object)
        self._loop = ControlLoop(
            object_name,
            policy.env_config,
            hand_scale,
            policy_actor(policy),
            curriculum_iteration=policy.curriculum_iteration,
        )
        self._builder = ReferenceBuilder(
            self._loop.scene,
            config.policy_frequency,
            smoothing_window=config.smoothing_window,
            smoothing_order=config.smoothing_order,
            finger_smoothing_window=config.finger_smoothing_window,
            bridge_frames=config.bridge_frames,
        )
        self._bridging = config.bridge_frames is not None
        # the frames after the refined one that the control step reads: its look-ahead without
        # the input's delay (a stream without smoothing or bridge sees no more than these)
        self._reads = max(future, 2) + 1
        window = max(config.smoothing_window, config.finger_window)
        self._warmup = window if window > 1 else 0
        self._origin: tuple[int | None, float | None] | None = None  # the first frame's place
        self._emitted = 0
        self._flushed = False

    @property
    def resets(self) -> int:
        """How often the simulation was put back on the input so far."""
        return self._loop.resets

    @property
    def warmup(self) -> int:
        """Frames that must arrive before the first refined frame can come out (the longest
        smoothing window; 0 without smoothing): the look-ahead applies from then on."""
        return self._warmup

    @property
    def num_frames(self) -> int:
        """Input frames so far, lost ones included."""
        return self._builder.num_frames

    def push(
        self,
        frame: HandObjectState | None,
        index: int | None = None,
        *,
        timestamp: float | None = None,
        valid: bool = True,
    ) -> list[RefinedFrame]:
        """Adds the next tracked frame; returns the refined frames it completes (none, one, or
        more after a gap).

        A valid frame is checked as a file's frames are (`hoic.data.validate.validate_frame`):
        shapes, finite values, unit quaternions (normalised), metres, finger ranges (clipped
        when slightly outside). A refused frame leaves the refiner as it was.

        Args:
            frame: The tracked pose; None (or any pose) for a lost frame.
            index: The frame's number (the tracker's count), if it has one.
            timestamp: The frame's time (s), if it has one; with an index, the two must agree.
            valid: False where the tracker lost the frame.

        Raises:
            SequenceError: The frame is invalid, out of order, repeated, after too long a
                gap, or the stream's first frame and lost.
            ConfigError: The stream was flushed.
        """
        if self._flushed:
            raise ConfigError("push() after flush(); start a new StreamingRefiner")
        position, field = self._position(index, timestamp)
        expected = self._builder.num_frames
        if position < expected:
            raise SequenceError(
                field,
                f"{index if field == 'index' else timestamp} repeats or goes back: the next "
                f"frame is number {expected} of the stream",
                "push every frame once, in order",
                expected,
            )
        gap = position - expected
        if self._max_frames is not None and position >= self._max_frames:
            raise SequenceError(
                "frames",
                f"frame {position} is more than the limit of {self._max_frames:,} frames of one "
                "stream",
                "start a new StreamingRefiner (a new session) to go on",
                expected,
            )
        if gap > self._max_gap:
            raise SequenceError(
                field,
                f"{index if field == 'index' else timestamp} skips {gap} frames "
                f"({gap / self.fps:.1f} s, more than max_gap)",
                "start a new StreamingRefiner after a pause, or raise max_gap",
                expected,
            )
        lost = not valid or frame is None
        # a lost frame's pose is not used where the reference bridges it
        poses = (
            None if frame is None or (lost and self._bridging) else self._checked(frame, position)
        )
        if expected == 0 and poses is None:
            raise SequenceError(
                "valid",
                "is false at the stream's first frame",
                "start the stream at the first frame the tracker found",
                0,
            )
        if self._origin is None:
            self._origin = (index, timestamp)
        out = []
        for _ in range(gap):
            self._builder.append(None, None, None, None, None, valid=False)
            out += self._ready()
        values = [None] * len(POSE_FIELDS) if poses is None else [poses[n] for n in POSE_FIELDS]
        self._builder.append(*values, valid=not lost)
        return out + self._ready()

    def _position(self, index: int | None, timestamp: float | None) -> tuple[int, str]:
        """The frame's place in the stream (0: the first frame) and the field that gave it."""
        origin = self._origin
        expected = self._builder.num_frames
        if index is not None and (isinstance(index, bool) or not isinstance(index, Integral)):
            raise SequenceError(
                "index", f"is {index!r}", "number the frames with integers", expected
            )
        if timestamp is not None and (
            isinstance(timestamp, bool)
            or not isinstance(timestamp, Real)
            or not math.isfinite(timestamp)
        ):
            raise SequenceError(
                "timestamp", f"is {timestamp!r}", "give each frame's time in seconds", expected
            )
        if origin is None:
            return 0, "index" if index is not None or timestamp is None else "timestamp"
        first_index, first_time = origin
        for name, value, first in (
            ("index", index, first_index),
            ("timestamp", timestamp, first_time),
        ):
            if (value is None) != (first is None):
                given = "has" if value is not None else "lacks"
                raise SequenceError(
                    name,
                    f"{value!r}: this frame {given} one and the stream's first frame "
                    f"{'lacks' if value is not None else 'has'} one",
                    f"give every frame of a stream its {name}, or none",
                    expected,
                )
        by_time = None
        if timestamp is not None and first_time is not None:
            by_time = round((timestamp - first_time) * self.fps)
        if index is None or first_index is None:
            return (expected, "index") if by_time is None else (by_time, "timestamp")
        position = index - first_index
        if by_time is not None and by_time != position:
            raise SequenceError(
                "timestamp",
                f"{timestamp} is frame {by_time} of the stream at {self.fps:g} Hz, its index "
                f"{index} says frame {position}",
                "give the frame's own index and time",
                expected,
            )
        return position, "index"

    def _checked(self, frame: HandObjectState, position: int) -> dict[str, np.ndarray]:
        """The frame's validated pose."""
        poses, clipped = validate_frame(
            position, **{name: getattr(frame, name) for name in POSE_FIELDS}
        )
        for message in clipped:
            warnings.warn(message, SequenceWarning, stacklevel=3)
        for name in ("hand_root_quat", "obj_quat"):  # a loaded file's frames are unit already:
            given = np.asarray(getattr(frame, name), dtype=np.float64)  # keep them bit for bit
            if abs(float(np.linalg.norm(given)) - 1.0) <= _UNIT:
                poses[name] = given
        return poses

    def _ready(self) -> list[RefinedFrame]:
        """The refined frames that the input so far completes: each frame t once frame
        t + lookahead has arrived and, while the smoothing window is longer than the stream,
        none (the first frames' windows are the stream's first W frames)."""
        arrived = self._builder.num_frames
        out = []
        while arrived >= self._warmup and arrived - 1 >= self._emitted + self.lookahead:
            out.append(self._next())
        return out

    def prepare(self) -> None:
        """Computes ahead what the next refined frame reads of the reference (its poses,
        kinematics and velocities), so that the push that completes it only has to step the
        simulation. Call it between pushes, e.g. while waiting for the tracker's next frame;
        the output is the same with or without it (a later frame that changes what was computed
        ahead, such as the end of a gap, has it computed again)."""
        if self._flushed or self._builder.num_frames < max(self._warmup, 2):
            return
        self._builder.reference(self._emitted + self._reads)

    def flush(self) -> list[RefinedFrame]:
        """Ends the stream: refines the frames still waiting for their look-ahead."""
        self._flushed = True
        if self._builder.num_frames < 2:
            return []
        return [self._next() for _ in range(self._emitted, self._builder.num_frames)]

    def _next(self) -> RefinedFrame:
        frames = None if self._flushed else self._emitted + self._reads
        reference = self._builder.reference(frames)
        loop = self._loop
        out = loop.start(reference) if self._emitted == 0 else loop.advance(reference)
        self._emitted += 1
        return out
