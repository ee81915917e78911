"""Atomic file writes (write to a temporary name in the same folder, then rename) and the one
JSON-safe conversion."""

from __future__ import annotations

import contextlib
import json
import math
import os
import secrets
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yields a temporary path beside `path` and renames it onto `path` on success.

    The destination is then either the old file or the complete new one, never a partial write.
    On an exception the temporary file is removed and an existing `path` is left untouched. The
    temporary name keeps the suffix of `path` (writers that infer the format from it still work),
    and the file gets the permissions a plain `open` would give (the umask decides). The parent
    folder is created if needed.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_name(f".{target.stem}.{secrets.token_hex(6)}.tmp{target.suffix}")
    os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
    mode = stat.S_IMODE(os.stat(tmp).st_mode)  # what the umask left
    try:
        yield tmp
        os.chmod(tmp, mode)  # a writer that replaced the file (safetensors: 0600) is undone
        with open(tmp, "rb+") as written:
            os.fsync(written.fileno())
        os.replace(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)


def write_text_atomic(path: str | os.PathLike[str], text: str) -> None:
    """Writes `text` (UTF-8) to `path` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def json_safe(value: Any) -> Any:
    """`value` (nested dicts, lists and tuples) as JSON can hold it: non-finite floats as None,
    numpy scalars as Python numbers, tuples as lists."""
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_json_atomic(path: str | os.PathLike[str], document: Any, indent: int | None = 1) -> None:
    """Writes `json_safe(document)` to `path` atomically, with a final newline."""
    text = json.dumps(json_safe(document), indent=indent, allow_nan=False)
    write_text_atomic(path, text + "\n")
