"""Keeping freed memory in the process, for the learner and the rollout workers.

Every iteration moves the same few arrays of tens of MB (a worker's segment, the batch, the
normalised observations, the normaliser's deviations). glibc serves blocks above its mmap
threshold (at most 32 MB) from fresh pages and returns them to the system when freed, so each
iteration touches every page anew: on this 2-core machine that made the learner's batch assembly
0.5–0.9 s instead of 0.17 s, and the normaliser update 0.6–0.9 s instead of 0.1 s
(`docs/train.md`). With the threshold raised and trimming off, the freed blocks are reused.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
_LARGEST = 2**31 - 1  # mallopt takes an int


@functools.cache
def retain_freed_memory() -> bool:
    """Tells glibc's allocator to keep large freed blocks for reuse (once per process).

    Returns:
        Whether the setting took effect (False where the C library is not glibc).
    """
    name = ctypes.util.find_library("c")
    if name is None:
        return False
    try:
        mallopt = ctypes.CDLL(name).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    return bool(mallopt(_M_MMAP_THRESHOLD, _LARGEST)) and bool(mallopt(_M_TRIM_THRESHOLD, _LARGEST))
