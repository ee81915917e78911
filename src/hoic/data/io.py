"""Reading and writing `hoic.sequence/1` files (one compressed ``.npz`` per sequence)."""

from __future__ import annotations

import json
import logging
import os
import struct
import zipfile
import zlib
from collections.abc import Collection
from pathlib import Path

import numpy as np

from hoic.constants import FORMAT
from hoic.data.sequence import Sequence
from hoic.data.validate import MAX_FRAMES, check_frame_count, validate_sequence
from hoic.errors import SequenceError
from hoic.io_utils import atomic_path

logger = logging.getLogger(__name__)

_READ_ERRORS = (
    OSError,
    ValueError,
    EOFError,
    KeyError,  # a member whose local name differs from the directory's
    NotImplementedError,  # an unknown compression method
    RuntimeError,  # an encrypted member
    struct.error,
    zipfile.BadZipFile,
    zlib.error,
)
"""What reading a damaged archive raises (found by fuzzing the loader)."""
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
    checked = validate_sequence(seq.to_arrays(), known_objects=(seq.object,), max_frames=None)
    arrays = checked.to_arrays()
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
    path: str | os.PathLike[str],
    known_objects: Collection[str] | None = None,
    max_frames: int | None = MAX_FRAMES,
) -> Sequence:
    """Reads and validates a `hoic.sequence/1` file; never unpickles.

    Args:
        path: The ``.npz`` file.
        known_objects: Accepted object names; ``None`` means `hoic.paths.known_object_names()`.
        max_frames: The most frames accepted, checked on the file's header before anything
            is read (`hoic.data.validate.MAX_FRAMES`; None: no limit).

    Returns:
        The validated sequence.

    Raises:
        SequenceError: The file is missing or unreadable, is not an ``.npz`` archive, has no or
            a wrong ``format``, or fails `hoic.data.validate_sequence`.
    """
    path = Path(path)
    if not path.is_file():
        raise SequenceError(str(path), "no such file", "check the path; sequence files end in .npz")
    _check_magic(path)
    try:
        archive = np.load(path, allow_pickle=False)
        if not isinstance(archive, np.lib.npyio.NpzFile):
            raise SequenceError(str(path), "is a single .npy array, not an .npz archive", _NPZ_FIX)
        with archive:
            if "hand_root_pos" in archive.files:
                shape, _ = _declared_header(archive, "hand_root_pos")
                check_frame_count(int(shape[0]) if shape else 0, None, max_frames)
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
    return validate_sequence(arrays, known_objects=known_objects, max_frames=max_frames)


def sequence_files(folder: str | os.PathLike[str], pattern: str = "*.npz") -> list[Path]:
    """The sequence files of a folder, sorted, without hidden files: an interrupted atomic
    write leaves a hidden ``.NAME.<hex>.tmp.npz`` behind (`hoic.io_utils.atomic_path`), which
    is skipped with a warning that names it.

    Args:
        folder: The folder.
        pattern: Glob pattern of the files (default every ``.npz``).
    """
    files = sorted(Path(folder).glob(pattern))
    hidden = [path for path in files if path.name.startswith(".")]
    if hidden:
        logger.warning(
            "skipped %d hidden file(s) in %s, left by an interrupted write: %s (delete them)",
            len(hidden),
            folder,
            ", ".join(path.name for path in hidden),
        )
    return [path for path in files if not path.name.startswith(".")]


def is_refined_sequence(path: str | os.PathLike[str]) -> bool:
    """Whether `path` is a `hoic.sequence/1` file that a refinement wrote (its ``meta`` has a
    ``refinement`` entry); reads only the ``format`` and ``meta`` members."""
    try:
        with np.load(path, allow_pickle=False) as archive:
            if not isinstance(archive, np.lib.npyio.NpzFile) or "meta" not in archive.files:
                return False
            meta = json.loads(str(archive["meta"]))
            return str(archive["format"]) == FORMAT and "refinement" in meta
    except _READ_ERRORS:
        return False


def _check_magic(path: Path) -> None:
    """Refuses a file that is neither a zip archive nor an ``.npy`` array by its first bytes
    (numpy would take it for pickled data and say so)."""
    try:
        with open(path, "rb") as file:
            start = file.read(6)
    except OSError as exc:
        raise SequenceError(str(path), f"cannot be read ({exc.strerror})", _NPZ_FIX) from None
    if not (start.startswith(b"PK\x03\x04") or start.startswith(b"PK\x05\x06")) and not (
        start == np.lib.format.MAGIC_PREFIX
    ):
        raise SequenceError(
            str(path), f"is not an .npz archive (it starts with {start!r})", _NPZ_FIX
        )


def _declared_header(archive: np.lib.npyio.NpzFile, key: str) -> tuple[tuple[int, ...], np.dtype]:
    """The shape and dtype that a member's ``.npy`` header declares (nothing else is read)."""
    with archive.zip.open(f"{key}.npy") as member:
        version = np.lib.format.read_magic(member)
        read_header = (
            np.lib.format.read_array_header_1_0
            if version == (1, 0)
            else np.lib.format.read_array_header_2_0
        )
        shape, _, dtype = read_header(member)
    return shape, dtype


def _check_declared_size(archive: np.lib.npyio.NpzFile, key: str, path: Path) -> None:
    """Refuses a member whose header declares more data than the member holds (a corrupt or
    forged header would otherwise make numpy allocate it)."""
    info = archive.zip.getinfo(f"{key}.npy")
    shape, dtype = _declared_header(archive, key)
    declared = int(np.prod(shape, dtype=np.float64) * dtype.itemsize)
    if declared > info.file_size:
        raise SequenceError(
            key,
            f"in {path} declares shape {shape} ({declared:,} bytes) but holds "
            f"{info.file_size:,} bytes: the file is corrupt",
            _NPZ_FIX,
        )


def _read_member(archive: np.lib.npyio.NpzFile, key: str, path: Path) -> np.ndarray:
    try:
        _check_declared_size(archive, key, path)
        return archive[key]
    except ValueError as exc:
        # allow_pickle=False makes numpy refuse object arrays with a ValueError.
        raise SequenceError(
            key, f"in {path} cannot be read without unpickling ({exc})", _NPZ_FIX
        ) from None
