"""Checks of the `hoic` command's arguments: numeric flag types and output paths that must not
overwrite inputs or unrelated files."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable, Sequence
from pathlib import Path

from hoic.errors import ConfigError


def positive_int(text: str) -> int:
    """An argparse type: a whole number ≥ 1 (counts, sizes)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number; use one ≥ 1") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} is invalid; use a whole number ≥ 1")
    return value


def positive_float(text: str) -> float:
    """An argparse type: a finite number > 0 (durations, masses, scales)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number; use one > 0") from None
    if not math.isfinite(value) or value <= 0.0:
        raise argparse.ArgumentTypeError(f"{value} is invalid; use a finite number > 0")
    return value


def check_suffix(path: Path, suffix: str, flag: str = "--out") -> None:
    """Refuses an output path that is a folder or does not end in `suffix`."""
    if path.is_dir() or path.suffix.lower() != suffix:
        what = "is a folder" if path.is_dir() else f"does not end in {suffix}"
        raise ConfigError(f"{flag} {path} {what}; fix: name a {suffix} file, e.g. out{suffix}")


def check_output(
    out: Path, inputs: Sequence[Path], overwrite: bool, ours: Callable[[Path], bool]
) -> None:
    """Refuses an output path that is one of the inputs, a folder, or an existing file that
    `ours` does not recognise as this command's output (unless `overwrite`)."""
    if out.is_dir():
        raise ConfigError(f"--out {out} is a folder; fix: name the output file, e.g. {out}/x.npz")
    for source in inputs:
        if out.exists() and source.exists() and out.samefile(source):
            raise ConfigError(
                f"--out {out} is the input file: writing it would replace the input (and any "
                "ground truth in it); fix: write the output to another path"
            )
    if out.exists() and not overwrite and not ours(out):
        raise ConfigError(
            f"--out {out} exists and is not an output of this command; fix: choose another "
            "path, or pass --overwrite to replace it"
        )
