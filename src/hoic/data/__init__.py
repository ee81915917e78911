"""The `hoic.sequence/1` format: one hand-object sequence per ``.npz`` file.

This package is upstream of the rest of hoic: it imports nothing from the asset, scene, physics or
render packages.
"""

from hoic.data.io import is_refined_sequence, load_sequence, save_sequence, sequence_files
from hoic.data.sequence import Sequence
from hoic.data.validate import summarize, validate_sequence

__all__ = [
    "Sequence",
    "is_refined_sequence",
    "load_sequence",
    "save_sequence",
    "sequence_files",
    "summarize",
    "validate_sequence",
]
