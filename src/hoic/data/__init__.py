"""The `hoic.sequence/1` format: one hand-object sequence per ``.npz`` file.

The file format alone: this package imports nothing from the rest of hoic but its base modules
(docs/architecture.md). The benchmark that writes sequence files is `hoic.benchmark`.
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
