"""`hoic experiment table3`: the contact-model ablation of the paper's Table 3.

The variants of the default training configuration differ only in the contact model that
explains the compensation wrench in the physics reward (`SurfaceContactConfig.model`):

- ``none``: no contact model; the residual is the compensation wrench itself (the paper's
  "w/o CM");
- ``point``: one point per contact (PCM);
- ``surface``: each contact extended to 5 points (SCM, the paper's and hoic's default).

Each is run twice: with hoic's default compensation, which decays to nothing over the run
(``none``, ``point``, ``surface``), and with the paper's, on throughout (``none_always``,
``point_always``, ``surface_always``; `TrainConfig.compensation_decay` None). Only in the
second does the contact model still decide, at the end of training, how much of the wrench the
reward lets the policy use.

The report shows the paper's Table 3 metrics (APE, object IoU, Phys. ratio) on the object's test
sequences, with the contact support and the compensation share, and the paper's own figures.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from hoic.experiments.ablation import Ablation, Progress, Section, metric_table
from hoic.physics.surface_contact import ContactModel

PAPER_TABLE3: dict[str, dict[str, float]] = {
    "none": {"ape_px": 13.57, "obj_iou": 0.7585, "phys_ratio": 73.37},
    "point": {"ape_px": 13.38, "obj_iou": 0.7780, "phys_ratio": 90.16},
    "surface": {"ape_px": 13.09, "obj_iou": 0.7814, "phys_ratio": 91.06},
}
"""The paper's Table 3 (its box recording; IoU as a fraction)."""


def _paper_section(runs: Mapping[str, Progress], out: Path) -> Section:
    table = metric_table(PAPER_TABLE3, tuple(PAPER_TABLE3), ("ape_px", "obj_iou", "phys_ratio"))
    return Section(
        "The paper's Table 3 (its own box recording and tracker, 200 M samples; for scale):\n\n"
        + table.to_markdown(),
        {"paper": PAPER_TABLE3},
    )


ABLATION = Ablation(
    name="table3",
    title="Contact-model ablation (paper Table 3)",
    description=(
        "Which contact model should explain the compensation wrench in the physics reward: "
        "none (the residual is the compensation itself), one point per contact, or the "
        "surface-contact model (5 points per contact); each with hoic's decaying compensation "
        "and with the paper's always-on compensation (`_always`)."
    ),
    variants={
        f"{model.value}{suffix}": {"env.physics.model": model, **switches}
        for suffix, switches in (("", {}), ("_always", {"compensation_decay": None}))
        for model in (ContactModel.NONE, ContactModel.POINT, ContactModel.SURFACE)
    },
    metrics=("ape_px", "obj_iou", "phys_ratio", "comp_share", "contact_support"),
    section=_paper_section,
)
"""What ``hoic experiment table3`` runs (`hoic.experiments.ablation.run_ablation`)."""
