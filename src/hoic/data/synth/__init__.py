"""Simulated ground truth for the synthetic benchmark.

Unlike the rest of `hoic.data`, this subpackage drives the simulator (it imports the scene), so
`hoic.data` does not import it; import it as ``hoic.data.synth``. See docs/benchmark.md.
"""

from hoic.data.synth.config import (
    PROGRAMS,
    GraspSearchConfig,
    GroundTruthModel,
    PhysicsPerturbation,
    ProgramConfig,
    SynthConfig,
)
from hoic.data.synth.generate import generate_ground_truth
from hoic.data.synth.grasp import GenerationError
from hoic.data.synth.physics import GroundTruthPhysics

__all__ = [
    "PROGRAMS",
    "GenerationError",
    "GraspSearchConfig",
    "GroundTruthModel",
    "GroundTruthPhysics",
    "PhysicsPerturbation",
    "ProgramConfig",
    "SynthConfig",
    "generate_ground_truth",
]
