"""The simulated "real" world of the ground truth: the hoic scene with perturbed physics."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import mujoco
import numpy as np

from hoic.benchmark.synth.config import GroundTruthModel, PhysicsPerturbation
from hoic.config import ContactConfig, FrictionCone, HandConfig, SceneConfig
from hoic.scene import Scene, build_scene


@dataclass(frozen=True)
class GroundTruthPhysics:
    """One draw of the perturbed physics (see `PhysicsPerturbation` for the meaning).

    Attributes:
        hand_scale: Hand size factor (-).
        friction: Sliding friction of hand and object (-).
        contact_timeconst: solref time constant of hand and object contacts (s).
        object_mass_scale: Factor on the object's mass and inertia (-).
    """

    hand_scale: float
    friction: float
    contact_timeconst: float
    object_mass_scale: float

    @classmethod
    def sample(cls, ranges: PhysicsPerturbation, rng: np.random.Generator) -> GroundTruthPhysics:
        """Draws every value uniformly from its range (the time constant log-uniformly)."""
        low, high = (math.log(v) for v in ranges.contact_timeconst)
        return cls(
            hand_scale=float(rng.uniform(*ranges.hand_scale)),
            friction=float(rng.uniform(*ranges.friction)),
            contact_timeconst=float(math.exp(rng.uniform(low, high))),
            object_mass_scale=float(rng.uniform(*ranges.object_mass_scale)),
        )

    def as_dict(self) -> dict[str, float]:
        """The values as a JSON-ready dict."""
        return dataclasses.asdict(self)


def ground_truth_scene_config(physics: GroundTruthPhysics, model: GroundTruthModel) -> SceneConfig:
    """Returns the scene configuration of the simulated world (object mass is set afterwards)."""
    base = ContactConfig()
    contact = dataclasses.replace(
        base,
        condim=model.condim,
        friction=(physics.friction, model.torsional_friction, base.friction[2]),
        solref=(physics.contact_timeconst, base.solref[1]),
    )
    hand = HandConfig(
        scale=physics.hand_scale,
        slide_gains=model.slide_gains,
        wrist_gains=model.wrist_gains,
        finger_gains=model.finger_gains,
        contact=contact,
    )
    return SceneConfig(
        hand=hand, object_contact=contact, cone=FrictionCone.ELLIPTIC, impratio=model.impratio
    )


def build_ground_truth_scene(
    object_name: str, physics: GroundTruthPhysics, model: GroundTruthModel
) -> Scene:
    """Builds the simulated world for one sequence.

    Args:
        object_name: A built-in or imported object.
        physics: The drawn perturbation.
        model: Servo gains and solver of the simulated hand.

    Returns:
        The scene, with the object's mass and inertia scaled by `physics.object_mass_scale`
        (its centre of mass unchanged).
    """
    scene = build_scene(object_name, ground_truth_scene_config(physics, model))
    body = scene.index.object_body
    scene.model.body_mass[body] *= physics.object_mass_scale
    scene.model.body_inertia[body] *= physics.object_mass_scale
    mujoco.mj_setConst(scene.model, scene.data)  # derived quantities follow the new mass
    return scene
