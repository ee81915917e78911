"""Refinement: a trained policy imitates a kinematic sequence in simulation, offline
(`refine_sequence`) or as frames arrive (`StreamingRefiner`), through one control step
(`ControlLoop`)."""

from __future__ import annotations

from hoic.refine.control import ControlLoop, RefinedFrame
from hoic.refine.offline import RefinedSequence, assemble_output, pd_tracking, refine_sequence
from hoic.refine.streaming import StreamingRefiner

__all__ = [
    "ControlLoop",
    "RefinedFrame",
    "RefinedSequence",
    "StreamingRefiner",
    "assemble_output",
    "pd_tracking",
    "refine_sequence",
]
