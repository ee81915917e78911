"""The `hoic.sequence/1` format: one hand-object sequence per ``.npz`` file.

This package is upstream of the rest of hoic: it imports nothing from the asset, scene, physics or
render packages.
"""

from hoic.data.io import load_sequence, save_sequence
from hoic.data.sequence import Sequence
from hoic.data.validate import summarize, validate_sequence

__all__ = ["Sequence", "load_sequence", "save_sequence", "summarize", "validate_sequence"]
