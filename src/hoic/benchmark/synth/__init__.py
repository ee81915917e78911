"""Simulated ground truth for the synthetic benchmark.

It drives the simulator (the scene, the physics audit); see docs/benchmark.md.
"""

from hoic.benchmark.synth.config import (
    PROGRAMS,
    GraspSearchConfig,
    GroundTruthModel,
    PhysicsPerturbation,
    ProgramConfig,
    SynthConfig,
)
from hoic.benchmark.synth.generate import generate_ground_truth
from hoic.benchmark.synth.grasp import GenerationError
from hoic.benchmark.synth.physics import GroundTruthPhysics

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
