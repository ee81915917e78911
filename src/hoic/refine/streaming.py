"""Streaming refinement: frames in as a tracker delivers them, refined frames out after a fixed
look-ahead."""

from __future__ import annotations

import warnings

import numpy as np

from hoic.data.sequence import POSE_FIELDS
from hoic.data.validate import validate_frame
from hoic.envs.reference import ReferenceBuilder
from hoic.errors import ConfigError, SequenceError, SequenceWarning
from hoic.policy import Policy
from hoic.refine.control import ControlLoop, RefinedFrame, policy_actor
from hoic.scene.state import HandObjectState

_UNIT = 1e-12
"""A quaternion whose norm is this close to 1 is used as given (normalising it again would
change its last bits, and the stream would no longer equal the offline refinement)."""


class StreamingRefiner:
    """Refines a stream of tracked frames with a look-ahead of N frames.

    The refined frame t comes out of the `push` of input frame t + N; `flush` returns the rest
    once the stream ends. On the same frames the output equals `refine_sequence`'s.

    Args:
        policy: The policy (`hoic.policy.Policy.load`).
        object_name: The tracked object; must be the policy's.
        lookahead: N ≥ the policy's future frames and ≥ 2 (the first frame's velocity is a
            one-sided difference over three frames), plus the frames its input smoothing waits
            for (`EnvConfig.smoothing_delay`); that least value by default.
        hand_scale: The size of the tracked hand (`Sequence.hand_scale`).

    Raises:
        ConfigError: Another object than the policy's, or a look-ahead it cannot use.
    """

    def __init__(
        self,
        policy: Policy,
        object_name: str,
        lookahead: int | None = None,
        hand_scale: float = 1.0,
    ) -> None:
        if object_name != policy.object_name:
            raise ConfigError(
                f"object {object_name!r}: the policy was trained for {policy.object_name!r}; "
                "use a policy of the tracked object"
            )
        config = policy.env_config
        future, delay = config.future_frames, config.smoothing_delay
        least = max(future, 2) + delay
        self.lookahead = least if lookahead is None else int(lookahead)
        if self.lookahead < least:
            raise ConfigError(
                f"lookahead = {self.lookahead}: the policy observes {future} future frames, "
                f"the first frame's velocity needs 2 and the input's smoothing {delay} more; "
                f"use lookahead >= {least}"
            )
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
        )
        self._emitted = 0
        self._flushed = False

    @property
    def resets(self) -> int:
        """How often the simulation was put back on the input so far."""
        return self._loop.resets

    def push(self, frame: HandObjectState, index: int | None = None) -> RefinedFrame | None:
        """Adds the next tracked frame; returns the refined frame it completes, if any.

        The frame is checked as a file's frames are (`hoic.data.validate.validate_frame`):
        shapes, finite values, unit quaternions (normalised), metres, finger ranges (clipped
        when slightly outside). A refused frame leaves the refiner as it was.

        Args:
            frame: The tracked pose.
            index: The frame's index in the stream, if the tracker numbers its frames: it must
                be the next one (frames are not reordered or repeated).

        Raises:
            SequenceError: The frame is invalid or out of order.
            ConfigError: The stream was flushed.
        """
        if self._flushed:
            raise ConfigError("push() after flush(); start a new StreamingRefiner")
        builder = self._builder
        expected = builder.num_frames
        if index is not None and index != expected:
            order = "repeats or goes back" if index < expected else "skips frames"
            raise SequenceError(
                "index",
                f"{index} {order}: the next frame is {expected}",
                "push every frame once, in order",
                expected,
            )
        poses, clipped = validate_frame(
            expected, **{name: getattr(frame, name) for name in POSE_FIELDS}
        )
        for message in clipped:
            warnings.warn(message, SequenceWarning, stacklevel=2)
        for name in ("hand_root_quat", "obj_quat"):  # a loaded file's frames are unit already:
            given = np.asarray(getattr(frame, name), dtype=np.float64)  # keep them bit for bit
            if abs(float(np.linalg.norm(given)) - 1.0) <= _UNIT:
                poses[name] = given
        builder.append(*(poses[name] for name in POSE_FIELDS))
        if builder.num_frames - 1 < self._emitted + self.lookahead:
            return None
        return self._next()

    def flush(self) -> list[RefinedFrame]:
        """Ends the stream: refines the frames still waiting for their look-ahead."""
        self._flushed = True
        if self._builder.num_frames < 2:
            return []
        return [self._next() for _ in range(self._emitted, self._builder.num_frames)]

    def _next(self) -> RefinedFrame:
        reference = self._builder.reference()
        loop = self._loop
        out = loop.start(reference) if self._emitted == 0 else loop.advance(reference)
        self._emitted += 1
        return out
