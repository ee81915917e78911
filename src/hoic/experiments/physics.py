"""`hoic experiment physics`: which physics reward makes the fingers, not the compensation
wrench, carry the object.

Five configurations train at the same budget on the same kinematic clips of one object:

- ``paper``: the paper's surface-contact residual (edge forces unbounded above), compensation
  always on;
- ``paper_decay``: the same, with the default compensation curriculum (its scale falls linearly
  from 1 to 0 between 25 % and 75 % of the run's iterations);
- ``grounded``: the grounded residual (each contact bounded by its simulated normal force);
- ``grounded_decay``: the grounded residual with the same curriculum;
- ``grounded_decay_weight``: the same, with the compensation action in units of the object's
  weight (`ActionConfig.weight_units`): the authors' 2.5 N per unit is 12 × the box's weight, so the
  exploration noise alone (σ = 0.1 unit) pushes the box with more than its weight.

The report gives, per configuration and beside the kinematic input, the Phys. ratio, contact
support, compensation share and tracking errors against ground truth, and the learning curves
(step reward, physics reward, compensation share, contact support, episode length).
"""

from __future__ import annotations

from typing import Any

from hoic.experiments.ablation import Ablation
from hoic.physics.surface_contact import PhysicsModel

VARIANTS: dict[str, tuple[PhysicsModel, bool, bool]] = {
    "paper": (PhysicsModel.PAPER, False, False),
    "paper_decay": (PhysicsModel.PAPER, True, False),
    "grounded": (PhysicsModel.GROUNDED, False, False),
    "grounded_decay": (PhysicsModel.GROUNDED, True, False),
    "grounded_decay_weight": (PhysicsModel.GROUNDED, True, True),
}
"""Each configuration's physics model, whether its compensation decays (the default
`TrainConfig.compensation_decay`), and whether its compensation action is in units of the
object's weight instead of the authors' 2.5 N and 0.125 N·m per unit."""


def _switches(bound: PhysicsModel, decay: bool, weight_units: bool) -> dict[str, Any]:
    switches: dict[str, Any] = {"env.physics.bound": bound}
    if not decay:
        switches["compensation_decay"] = None
    if weight_units:  # one unit: the object's weight (and that times its half diagonal)
        switches |= {
            "env.action.weight_units": True,
            "env.action.force_scale": 1.0,
            "env.action.torque_scale": 1.0,
        }
    return switches


ABLATION = Ablation(
    name="physics",
    title="Physics experiment",
    description=(
        "Which physics reward makes the fingers, not the compensation wrench, carry the object: "
        "the paper's surface-contact residual (edge forces unbounded above) or the grounded one "
        "(each contact bounded by its simulated normal force), with the compensation always on "
        "or decaying, and with the compensation action in units of the object's weight."
    ),
    variants={name: _switches(*switches) for name, switches in VARIANTS.items()},
)
"""What ``hoic experiment physics`` runs (`hoic.experiments.ablation.run_ablation`)."""
