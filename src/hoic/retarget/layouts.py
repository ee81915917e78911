"""Keypoint layouts: which point of hoic's hand each keypoint of a tracker's output is.

A layout is an ordered list of hand point names (`hoic.constants.HAND_POINTS`, each a site of
the hand; see docs/retarget.md for a picture). Built in:

- ``mediapipe21``: the 21 joints of MediaPipe Hands, OpenPose's hand model and MANO's joint
  regressor with fingertips (HaMeR, FrankMocap, HOnnotate-style fits): wrist, then thumb
  (CMC, MCP, IP, tip), index, middle, ring, little (MCP, PIP, DIP, tip). ``openpose21`` and
  ``mano21`` are the same order.
- ``openxr26``: the 26 joints of OpenXR's hand tracking (``XR_EXT_hand_tracking``): palm,
  wrist, thumb (metacarpal, proximal, distal, tip), then per finger metacarpal, proximal,
  intermediate, distal, tip.
- ``tips6``: the wrist and the five fingertips (gloves, fingertip markers), thumb first.

A user-defined layout is a small JSON file: ``{"name": "my_glove", "points": ["wrist",
"thumb_tip", ...]}`` with names from `hoic.constants.HAND_POINTS`.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

from hoic import constants as C
from hoic.errors import ConfigError

_MEDIAPIPE_FINGERS = ("index", "middle", "ring", "little")


@dataclass(frozen=True)
class KeypointLayout:
    """An ordered set of keypoints, each a point of hoic's hand.

    Attributes:
        name: The layout's name.
        points: Per keypoint, its hand point (`hoic.constants.HAND_POINTS`).
    """

    name: str
    points: tuple[str, ...]

    def __post_init__(self) -> None:
        if not self.points:
            raise ConfigError(f"layout {self.name!r}: points is empty; fix: name its keypoints")
        unknown = [p for p in self.points if p not in C.HAND_POINT_SITES]
        if unknown:
            raise ConfigError(
                f"layout {self.name!r}: points {unknown} are not hand points; fix: use names "
                f"from {', '.join(C.HAND_POINTS)}"
            )
        repeated = sorted({p for p in self.points if self.points.count(p) > 1})
        if repeated:
            raise ConfigError(
                f"layout {self.name!r}: points {repeated} appear more than once; fix: name "
                "each hand point once"
            )

    @property
    def size(self) -> int:
        """The number of keypoints K."""
        return len(self.points)

    @property
    def sites(self) -> tuple[str, ...]:
        """The hand's site of each keypoint."""
        return tuple(C.HAND_POINT_SITES[p] for p in self.points)

    def index(self, point: str) -> int | None:
        """The keypoint of hand point `point`, or None when the layout lacks it."""
        return self.points.index(point) if point in self.points else None


MEDIAPIPE21 = KeypointLayout(
    "mediapipe21",
    (
        "wrist",
        "thumb_cmc",
        "thumb_mcp",
        "thumb_ip",
        "thumb_tip",
        *(f"{f}_{p}" for f in _MEDIAPIPE_FINGERS for p in ("mcp", "pip", "dip", "tip")),
    ),
)
OPENXR26 = KeypointLayout(
    "openxr26",
    (
        "palm_centre",
        "wrist",
        "thumb_cmc",
        "thumb_mcp",
        "thumb_ip",
        "thumb_tip",
        *(
            f"{f}_{p}"
            for f in _MEDIAPIPE_FINGERS
            for p in ("metacarpal", "mcp", "pip", "dip", "tip")
        ),
    ),
)
TIPS6 = KeypointLayout("tips6", ("wrist", *(f"{f}_tip" for f in ("thumb", *_MEDIAPIPE_FINGERS))))

BUILTIN_LAYOUTS: dict[str, KeypointLayout] = {
    "mediapipe21": MEDIAPIPE21,
    "openpose21": MEDIAPIPE21,
    "mano21": MEDIAPIPE21,
    "openxr26": OPENXR26,
    "tips6": TIPS6,
}
"""The built-in layouts by name (``openpose21`` and ``mano21`` are ``mediapipe21``)."""


def load_layout(name_or_path: str | os.PathLike[str]) -> KeypointLayout:
    """Returns a built-in layout by name, or reads a user-defined one from a JSON file.

    Raises:
        ConfigError: The name is neither a built-in layout nor a readable layout file, or the
            file's points are not hand points.
    """
    name = str(name_or_path)
    if name in BUILTIN_LAYOUTS:
        return BUILTIN_LAYOUTS[name]
    path = Path(name)
    if not path.is_file():
        raise ConfigError(
            f"layout = {name!r} is neither a built-in layout nor a file; fix: use one of "
            f'{", ".join(BUILTIN_LAYOUTS)} or a JSON file {{"name": ..., "points": [...]}}'
        )
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ConfigError(f"layout file {path}: cannot be read as JSON ({error})") from error
    points = data.get("points") if isinstance(data, dict) else None
    if not isinstance(points, list) or not all(isinstance(p, str) for p in points):
        raise ConfigError(
            f"layout file {path}: 'points' must be a list of hand point names; fix: e.g. "
            '{"name": "my_glove", "points": ["wrist", "thumb_tip", "index_tip"]}'
        )
    return KeypointLayout(str(data.get("name", path.stem)), tuple(points))
