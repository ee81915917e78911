"""Early termination: the simulated motion left the reference too far (all five checks of the
authors' list, the object rotation one included, which their code compared with itself)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from hoic.envs.config import TerminationConfig

TERMINATION_REASONS = (
    "palm_position",
    "palm_rotation",
    "hand_points",
    "object_position",
    "object_rotation",
)
"""The conditions, in the order they are checked; `check_termination` returns the first."""

_ERROR_SLOT = {
    "palm_position": 2,
    "palm_rotation": 4,
    "hand_points": 1,
    "object_position": 6,
    "object_rotation": 7,
}
"""Position of each condition's error in `kernels.ERROR_NAMES`."""


def exceeded(errors: NDArray[np.float64], config: TerminationConfig) -> list[str]:
    """Returns every condition whose error exceeds its threshold (NaN errors exceed all)."""
    if not config.enabled:
        return []
    out = []
    for name in TERMINATION_REASONS:
        value = errors[_ERROR_SLOT[name]]
        if not value <= getattr(config, name):
            out.append(name)
    return out


def check_termination(errors: NDArray[np.float64], config: TerminationConfig) -> str | None:
    """Returns the first condition that fires (`TERMINATION_REASONS` order), or None."""
    fired = exceeded(errors, config)
    return fired[0] if fired else None
