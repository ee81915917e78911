"""One colour scheme for every picture of hoic: videos, strips and the browser viewer.

Each sequence is drawn in the colours of its role: the tracker's input, a refinement, or the
ground truth (a translucent ghost). Within a role the hand is a light shade and the object a dark
shade of one hue, so that hand and object stay apart where they touch, and no role's colours are
near the hand's skin tone or the table's brown, which used to hide the one behind the other.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from hoic.data.sequence import Sequence
from hoic.scene.build import Scene

RGB = tuple[float, float, float]


class Role(enum.Enum):
    """What a drawn pose is.

    Attributes:
        INPUT: A tracker's kinematic input (or any sequence that no refinement wrote).
        REFINED: A refinement's output (its ``meta`` has a ``refinement`` entry).
        TRUTH: The ground truth (the ``gt_*`` fields).
    """

    INPUT = "input"
    REFINED = "refined"
    TRUTH = "truth"


@dataclass(frozen=True)
class RoleColours:
    """The colours of one role.

    Attributes:
        hand: RGB of the hand (0–1 each).
        object: RGB of the object (0–1 each).
        opacity: Opacity of both (0–1]; below 1 for the ghost of the truth.
    """

    hand: RGB
    object: RGB
    opacity: float

    def rgba(self, part: str) -> tuple[float, float, float, float]:
        """``(r, g, b, a)`` of ``"hand"`` or ``"object"``."""
        return (*getattr(self, part), self.opacity)

    def rgb255(self, part: str) -> tuple[int, int, int]:
        """RGB of ``"hand"`` or ``"object"`` in 0–255."""
        red, green, blue = (round(255 * c) for c in getattr(self, part))
        return red, green, blue


ROLE_COLOURS: dict[Role, RoleColours] = {
    Role.INPUT: RoleColours(hand=(0.98, 0.66, 0.30), object=(0.62, 0.22, 0.05), opacity=1.0),
    Role.REFINED: RoleColours(hand=(0.45, 0.68, 1.00), object=(0.08, 0.22, 0.62), opacity=1.0),
    Role.TRUTH: RoleColours(hand=(0.45, 0.92, 0.45), object=(0.05, 0.50, 0.15), opacity=0.2),
}
"""The colours of each role: orange the input, blue the refinement, green the truth's ghost."""


def role_of(sequence: Sequence) -> Role:
    """`Role.REFINED` for a refinement's output, else `Role.INPUT`."""
    return Role.REFINED if "refinement" in sequence.meta else Role.INPUT


def paint(scene: Scene, role: Role) -> None:
    """Colours a scene's hand and object (its visual mesh) in a role's colours; the table and
    the hidden collision geoms keep theirs. Changes the scene's compiled model."""
    colours = ROLE_COLOURS[role]
    model, index = scene.model, scene.index
    model.geom_rgba[index.hand_geoms] = np.array(colours.rgba("hand"), dtype=np.float32)
    model.geom_rgba[index.object_visual_geom] = np.array(colours.rgba("object"), np.float32)
