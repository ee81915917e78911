"""Lost frames: the reference bridged across the frames a tracker lost (``valid`` false).

A lost frame's pose is unknown (a tracker repeats its last frame or reports a guess), so it is
not imitated. Over a gap between the valid frames p and n, each lost frame holds frame p's pose,
except the last `horizon` frames before n, which move on to n: linearly in position and angle,
along the shorter arc in rotation, from the last held frame a = max(p, n − horizon − 1) at
fraction (t − a) / (n − a). A stream knows frame n once it arrives, so a frame's bridge is
final `horizon` frames after it, and the result equals bridging the whole sequence at once.
Lost frames before the first valid one (a file's; a stream refuses them) hold that frame's
pose.

The pose tracks are a dict keyed by the input's field names, each (T, width); those whose name
ends in ``quat`` are rotations (wxyz).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from hoic.errors import SequenceError
from hoic.rotations import quat_slerp

FloatArray = NDArray[np.float64]
Marks = NDArray[np.int8]

MEASURED = 0
"""Mark of a frame whose pose is the tracker's."""
INTERPOLATED = 1
"""Mark of a lost frame moved on towards the next valid frame."""
HELD = 2
"""Mark of a lost frame that holds the last valid frame (or, before it, the first)."""


def hold(tracks: dict[str, FloatArray], frame: int, source: int, marks: Marks) -> None:
    """Gives lost `frame` the pose of frame `source`, marked `HELD`."""
    for track in tracks.values():
        track[frame] = track[source]
    marks[frame] = HELD


def fill_gap(
    tracks: dict[str, FloatArray], before: int, after: int, horizon: int, marks: Marks
) -> int:
    """Bridges the lost frames between the valid frames `before` and `after` (in place).

    The frames in between must hold frame `before`'s pose already (`hold`).

    Args:
        tracks: The pose tracks.
        before: The last valid frame before the gap.
        after: The first valid frame after it.
        horizon: Frames before `after` that move on to it.
        marks: Per-frame marks (T,), updated.

    Returns:
        The first frame whose pose changed (`after` when none did).
    """
    start = max(before, after - horizon - 1)
    frames = np.arange(start + 1, after)
    if frames.size == 0:
        return after
    fraction = (frames - start) / (after - start)
    for name, track in tracks.items():
        if name.endswith("quat"):
            track[frames] = quat_slerp(track[start], track[after], fraction)
        else:
            track[frames] = track[start] + fraction[:, None] * (track[after] - track[start])
    marks[frames] = INTERPOLATED
    return int(frames[0])


def bridge_tracks(
    tracks: dict[str, FloatArray], valid: NDArray[np.bool_], horizon: int
) -> tuple[dict[str, FloatArray], Marks]:
    """Bridges every gap of a whole sequence.

    Args:
        tracks: The pose tracks, each (T, width) (not modified).
        valid: Per-frame validity (T,).
        horizon: Frames before each next valid frame that move on to it.

    Returns:
        The bridged tracks (copies) and the per-frame marks (T,) int8.

    Raises:
        SequenceError: No frame is valid.
    """
    frames = np.flatnonzero(valid)
    if frames.size == 0:
        raise SequenceError(
            "valid", "is false in every frame", "refine a sequence with at least one valid frame"
        )
    bridged = {name: np.array(track, dtype=np.float64) for name, track in tracks.items()}
    marks = np.zeros(len(valid), dtype=np.int8)
    first = int(frames[0])
    for frame in range(first):
        hold(bridged, frame, first, marks)
    last = first
    for frame in range(first + 1, len(valid)):
        if not valid[frame]:
            hold(bridged, frame, frame - 1, marks)
            continue
        if frame > last + 1:
            fill_gap(bridged, last, frame, horizon, marks)
        last = frame
    return bridged, marks
