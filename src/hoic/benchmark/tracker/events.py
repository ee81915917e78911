"""What the tracker model drew: the per-frame events of one corruption."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hoic import constants as C

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class TrackerEvents:
    """The artefacts `corrupt_with_events` drew, per frame.

    Attributes:
        contact: Ground-truth contact per frame and finger (T, 5), `constants.FINGERS` order;
            all false when no contact-dependent artefact was enabled.
        push_depth: Push-in depth per frame and finger (T, 5), m (0 = none).
        lift_height: Lift height per frame and finger (T, 5), m (0 = none).
        slide_offset: Object offset in the hand-root frame (T, 3), m.
        slide_rotation: Object rotation vector in the hand-root frame (T, 3), rad.
        dropout: Lost frames (T,).
        frozen: Lost frames that repeat the last reported pose (T,); the others are perturbed.
    """

    contact: BoolArray
    push_depth: FloatArray
    lift_height: FloatArray
    slide_offset: FloatArray
    slide_rotation: FloatArray
    dropout: BoolArray
    frozen: BoolArray

    def summary(self) -> dict[str, int]:
        """Returns event counts: pushed and lifted finger intervals, slides, dropout runs."""
        return {
            "push_in_intervals": _count_runs(self.push_depth > 0),
            "lifts": _count_runs(self.lift_height > 0),
            "slides": _count_runs(np.any(self.slide_offset != 0.0, axis=1)),
            "dropout_runs": _count_runs(self.dropout),
            "dropout_frames": int(np.count_nonzero(self.dropout)),
        }


def _count_runs(mask: NDArray[np.bool_]) -> int:
    mask = mask.reshape(mask.shape[0], -1)
    starts = mask & ~np.vstack([np.zeros((1, mask.shape[1]), dtype=bool), mask[:-1]])
    return int(np.count_nonzero(starts))


def no_events(num_frames: int) -> TrackerEvents:
    """Returns the events of a corruption that drew nothing: all false or zero."""
    fingers = len(C.FINGERS)
    return TrackerEvents(
        contact=np.zeros((num_frames, fingers), dtype=bool),
        push_depth=np.zeros((num_frames, fingers)),
        lift_height=np.zeros((num_frames, fingers)),
        slide_offset=np.zeros((num_frames, 3)),
        slide_rotation=np.zeros((num_frames, 3)),
        dropout=np.zeros(num_frames, dtype=bool),
        frozen=np.zeros(num_frames, dtype=bool),
    )
