"""The bundled test set: the default benchmark's test sequences, with ground truth, shipped with
hoic so that tests and the demo run without generating anything."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from hoic.data.io import sequence_files
from hoic.errors import AssetError

BUNDLED_PACKAGE = "hoic.data.bundled_test"
"""The package folder that holds the bundled ``.npz`` files."""


def bundled_sequences(object_name: str | None = None) -> list[Path]:
    """Paths of the bundled test sequences, sorted; only those of one object if given.

    Raises:
        AssetError: The installation has no bundled sequences (of that object).
    """
    folder = Path(str(resources.files(BUNDLED_PACKAGE)))
    paths = sequence_files(folder)
    if object_name is not None:
        paths = [p for p in paths if p.name.startswith(f"{object_name}_")]
    if not paths:
        which = f"of {object_name!r} " if object_name else ""
        raise AssetError(
            f"no bundled test sequences {which}in {folder}; fix: reinstall hoic, or write them "
            "with `hoic data benchmark` and copy the test files there"
        )
    return paths
