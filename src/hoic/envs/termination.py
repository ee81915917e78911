"""Early termination: the simulated motion left the reference too far (all five checks of the
authors' list, the object rotation one included, which their code compared with itself)."""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

from hoic.envs.config import TERMINATION_CHECKS, TerminationConfig
from hoic.envs.layout import ERROR_NAMES

FloatArray = NDArray[np.float64]

TERMINATION_REASONS = TERMINATION_CHECKS
"""The conditions, in the order they are checked; `check_termination` returns the first."""

ERROR_SLOTS = np.array([ERROR_NAMES.index(name) for name in TERMINATION_REASONS], dtype=np.int64)
"""The slot of each condition's error in `hoic.envs.layout.ERROR_NAMES` (a condition is named
after its error)."""


def pack_termination(config: TerminationConfig) -> FloatArray:
    """Returns the thresholds in `TERMINATION_REASONS` order (5,), all +inf when termination
    is off (a NaN error then still fires: the state is lost)."""
    if not config.enabled:
        return np.full(len(TERMINATION_REASONS), np.inf)
    return np.array([getattr(config, name) for name in TERMINATION_REASONS])


@numba.njit(cache=True, nogil=True)
def first_exceeded(errors: FloatArray, thresholds: FloatArray) -> int:  # pragma: no cover
    """Returns the index (`TERMINATION_REASONS`) of the first condition whose error exceeds its
    threshold (NaN exceeds every threshold), or −1."""
    for i in range(ERROR_SLOTS.shape[0]):
        if not errors[ERROR_SLOTS[i]] <= thresholds[i]:
            return i
    return -1


def check_termination(errors: FloatArray, config: TerminationConfig) -> str | None:
    """Returns the first condition that fires (`TERMINATION_REASONS` order), or None."""
    index = first_exceeded(np.asarray(errors, dtype=np.float64), pack_termination(config))
    return None if index < 0 else TERMINATION_REASONS[index]
