"""Typed errors. Every message names the field, the offending value and how to fix it."""

from __future__ import annotations


class HoicError(Exception):
    """Base class of every error hoic raises on purpose."""


class ConfigError(HoicError):
    """A configuration value is invalid."""


class AssetError(HoicError):
    """A hand or object asset cannot be built, imported or found."""


class RenderError(HoicError):
    """Offscreen rendering is not available or failed."""


class SequenceError(HoicError):
    """A sequence file or array does not meet the `hoic.sequence/1` format.

    Attributes:
        field: Name of the offending key, e.g. ``"obj_pos"``.
        frame: Index of the first offending frame, or ``None`` when the problem is not per frame.
    """

    def __init__(self, field: str, problem: str, fix: str, frame: int | None = None) -> None:
        self.field = field
        self.frame = frame
        self.problem = problem
        self.fix = fix
        where = f"{field} (frame {frame})" if frame is not None else field
        super().__init__(f"{where}: {problem}. Fix: {fix}")


class SequenceWarning(UserWarning):
    """A sequence was accepted after a repair (e.g. joint angles clipped to the hand's limits)."""
