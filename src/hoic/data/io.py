"""Reading and writing `hoic.sequence/1` files (one compressed ``.npz`` per sequence)."""

from __future__ import annotations

import logging
import os
import zipfile
import zlib
from collections.abc import Collection
from pathlib import Path

import numpy as np

from hoic.data.sequence import Sequence
from hoic.data.validate import validate_sequence
from hoic.errors import SequenceError
from hoic.io_utils import atomic_path

logger = logging.getLogger(__name__)

_READ_ERRORS = (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error)
_NPZ_FIX = "write sequence files with hoic.data.save_sequence (format 'hoic.sequence/1')"


_ZIP_EPOCH = (1980, 1, 1, 0, 0, 0)


def _write_npz(path: Path, arrays: dict[str, object]) -> None:
    """Writes a compressed ``.npz`` that `numpy.load` reads, byte-identical for equal arrays
    (`numpy.savez_compressed` stamps every member with the current time)."""
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for key, value in arrays.items():
            info = zipfile.ZipInfo(f"{key}.npy", date_time=_ZIP_EPOCH)
            info.compress_type = zipfile.ZIP_DEFLATED
            with archive.open(info, "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(value), allow_pickle=False)


def save_sequence(seq: Sequence, path: str | os.PathLike[str]) -> Path:
    """Writes a sequence to ``path`` atomically: the file is either the old one or the new one.

    The sequence is validated first, so no invalid file is ever written; its object name is not
    checked, so a sequence for an object imported elsewhere can still be written. The parent
    folder is created if needed.

    Args:
        seq: The sequence to write.
        path: Destination file, conventionally ending in ``.npz`` (used as given).

    Returns:
        The path written.

    Raises:
        SequenceError: The sequence is invalid or the file cannot be written.
    """
    path = Path(path)
    arrays = validate_sequence(seq.to_arrays(), known_objects=(seq.object,)).to_arrays()
    try:
        with atomic_path(path) as tmp:
            _write_npz(tmp, arrays)
    except OSError as exc:
        raise SequenceError(
            str(path), f"cannot be written ({exc})", "check the folder exists and is writable"
        ) from None
    logger.debug("wrote %s (%d frames)", path, seq.num_frames)
    return path


def load_sequence(
    path: str | os.PathLike[str], known_objects: Collection[str] | None = None
) -> Sequence:
    """Reads and validates a `hoic.sequence/1` file; never unpickles.

    Args:
        path: The ``.npz`` file.
        known_objects: Accepted object names; ``None`` means `hoic.paths.known_object_names()`.

    Returns:
        The validated sequence.

    Raises:
        SequenceError: The file is missing or unreadable, is not an ``.npz`` archive, has no or
            a wrong ``format``, or fails `hoic.data.validate_sequence`.
    """
    path = Path(path)
    if not path.is_file():
        raise SequenceError(str(path), "no such file", "check the path; sequence files end in .npz")
    try:
        archive = np.load(path, allow_pickle=False)
        if not isinstance(archive, np.lib.npyio.NpzFile):
            raise SequenceError(str(path), "is a single .npy array, not an .npz archive", _NPZ_FIX)
        with archive:
            arrays = {key: _read_member(archive, key, path) for key in archive.files}
    except SequenceError:
        raise
    except _READ_ERRORS as exc:
        raise SequenceError(
            str(path), f"is not a readable .npz archive ({exc})", _NPZ_FIX
        ) from None
    if "format" not in arrays:
        raise SequenceError(
            "format", f"missing in {path}; this is not a hoic.sequence/1 file", _NPZ_FIX
        )
    return validate_sequence(arrays, known_objects=known_objects)


def _read_member(archive: np.lib.npyio.NpzFile, key: str, path: Path) -> np.ndarray:
    try:
        return archive[key]
    except ValueError as exc:
        # allow_pickle=False makes numpy refuse object arrays with a ValueError.
        raise SequenceError(
            key, f"in {path} cannot be read without unpickling ({exc})", _NPZ_FIX
        ) from None
