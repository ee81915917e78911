"""The portable path of the training benchmarks: this machine made to look like a CPU without
AMX or AVX-512 (a laptop, an older server), by the libraries' own instruction-set limits.

A library reads its limit when it loads, so a script that takes ``--portable`` runs itself again
in a fresh interpreter with `PORTABLE_ENV` (`run_portable`); the rollout workers it spawns
inherit it.
"""

from __future__ import annotations

import os
import sys

PORTABLE_ENV = {
    "ONEDNN_MAX_CPU_ISA": "AVX2",
    "MKL_ENABLE_INSTRUCTIONS": "AVX2",
    "OPENBLAS_CORETYPE": "Haswell",
    "NUMBA_CPU_NAME": "haswell",
}
"""oneDNN, MKL, OpenBLAS and numba limited to AVX2 (so no AMX, AVX-512 or AVX512-BF16)."""


def is_portable() -> bool:
    """Whether this process runs with `PORTABLE_ENV`."""
    return all(os.environ.get(k) == v for k, v in PORTABLE_ENV.items())


def run_portable() -> None:
    """Replaces this process by the same command with `PORTABLE_ENV` (returns only when it is
    already set)."""
    if not is_portable():
        os.execve(sys.executable, [sys.executable, *sys.argv], os.environ | PORTABLE_ENV)
