"""Where hoic keeps user data (imported objects) and caches (convex decompositions).

Both locations follow the XDG base-directory convention and can be overridden:
``HOIC_DATA_DIR`` (default ``$XDG_DATA_HOME/hoic`` or ``~/.local/share/hoic``) and
``HOIC_CACHE_DIR`` (default ``$XDG_CACHE_HOME/hoic`` or ``~/.cache/hoic``).
"""

from __future__ import annotations

import os
from pathlib import Path

from hoic.constants import BUILTIN_OBJECTS

OBJECT_MANIFEST = "object.json"


def data_dir() -> Path:
    """Returns the user data folder (not created)."""
    if env := os.environ.get("HOIC_DATA_DIR"):
        return Path(env)
    base = os.environ.get("XDG_DATA_HOME") or Path.home() / ".local" / "share"
    return Path(base) / "hoic"


def cache_dir() -> Path:
    """Returns the cache folder (not created)."""
    if env := os.environ.get("HOIC_CACHE_DIR"):
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "hoic"


def imported_objects_dir() -> Path:
    """Returns the folder that holds one sub-folder per imported object."""
    return data_dir() / "objects"


def imported_object_names() -> list[str]:
    """Returns the names of the imported objects, sorted."""
    root = imported_objects_dir()
    if not root.is_dir():
        return []
    return sorted(p.name for p in root.iterdir() if (p / OBJECT_MANIFEST).is_file())


def known_object_names() -> list[str]:
    """Returns every object name hoic can build a scene for: built-in first, then imported."""
    return list(BUILTIN_OBJECTS) + [n for n in imported_object_names() if n not in BUILTIN_OBJECTS]
