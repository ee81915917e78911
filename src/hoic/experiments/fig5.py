"""`hoic experiment fig5`: the compensation ablation of the paper's Fig. 5.

Three variants of the default training configuration differ only in the compensation wrench:

- ``none``: no compensation action (`ActionConfig.compensation` off; the hand alone must move
  the object);
- ``always``: compensation on for the whole run (`TrainConfig.compensation_decay` None), as in
  the paper;
- ``decay``: the default, compensation falling from full to none over the middle half of the run.

``fig5.png`` shows the learning curves of the paper's Fig. 5: the total reward of all episodes
of an iteration (mean step reward × the iteration's samples), normalised by its minimum and
maximum over every iteration of every run, and beside it the episode length, the mean step
reward, the compensation share and the contact support. The evaluation of the refinements
follows, as in every training experiment.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

from hoic.experiments.ablation import ABLATION_METRICS, Ablation, Progress, Section, plot_curves

NORMALISED = "normalised_total_reward"
"""The column `normalised_total_reward` adds to the progress rows."""

FIG5_CURVES = (
    (NORMALISED, "total reward per iteration (normalised)"),
    ("episode_length", "episode length (steps)"),
    ("reward", "mean step reward"),
    ("info/comp_share", "compensation share ‖f_c‖/(m‖g‖)"),
    ("info/contact_support", "contact support (0–1)"),
)
"""The panels of ``fig5.png``: (progress column, label)."""


def normalised_total_reward(runs: Mapping[str, Progress]) -> dict[str, Progress]:
    """The progress rows of each run with `NORMALISED`: the iteration's total reward (mean step
    reward × its samples) mapped to 0–1 by the minimum and maximum over all runs (the paper's
    Fig. 5 normalisation; 0 where they are equal)."""
    totals: dict[str, list[float]] = {}
    for variant, rows in runs.items():
        previous = [0.0] + [r["samples"] for r in rows[:-1]]
        totals[variant] = [
            r["reward"] * (r["samples"] - p) for r, p in zip(rows, previous, strict=True)
        ]
    values = [t for run in totals.values() for t in run if math.isfinite(t)]
    low, high = (min(values), max(values)) if values else (0.0, 0.0)
    span = high - low
    return {
        variant: [
            {**r, NORMALISED: (t - low) / span if span > 0 else 0.0}
            for r, t in zip(rows, totals[variant], strict=True)
        ]
        for variant, rows in runs.items()
    }


def _figure_section(runs: Mapping[str, Progress], out: Path) -> Section:
    normalised = normalised_total_reward(runs)
    path = plot_curves(normalised, out / "fig5.png", FIG5_CURVES)
    return Section(
        "Learning curves of the paper's Fig. 5 (total reward per iteration, normalised over "
        "every iteration of every run) with the episode length, step reward, compensation share "
        f"and contact support:\n\n![Fig. 5 learning curves]({path.name})",
        {NORMALISED: {v: [r[NORMALISED] for r in rows] for v, rows in normalised.items()}},
    )


ABLATION = Ablation(
    name="fig5",
    title="Compensation ablation (paper Fig. 5)",
    description=(
        "What the compensation wrench does for learning: none (the hand alone moves the "
        "object), always on (the paper), or decaying from full to none over the middle half "
        "of the run (the default)."
    ),
    variants={
        "none": {"env.action.compensation": False},
        "always": {"compensation_decay": None},
        "decay": {},
    },
    metrics=ABLATION_METRICS,
    section=_figure_section,
)
"""What ``hoic experiment fig5`` runs (`hoic.experiments.ablation.run_ablation`)."""
