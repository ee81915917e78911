"""`hoic experiment table1`: the look-ahead ablation of the paper's Table 1.

Three variants of the default training configuration differ only in N, the number of future
kinematic frames the policy observes (`EnvConfig.future_frames`): 1, 5 (the default) and 10.
Refinement runs each policy with its own N (the exported policy's env configuration); streaming
refinement needs a look-ahead of at least max(N, 2) frames, so N is also the latency a policy
adds (N / 30 s).

The paper's Table 1 is the average step reward over the last 500 of its ~3,000 training
iterations (1.0 is the maximum): here, over the last sixth of each run's iterations
(`TAIL_FRACTION`), from ``progress.csv``. The evaluation of the refinements follows.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from hoic.experiments.ablation import ABLATION_METRICS, Ablation, Progress, Section

FUTURE_FRAMES = {"n1": 1, "n5": 5, "n10": 10}
"""N of each variant."""

PAPER_TABLE1 = {1: 0.910, 5: 0.924, 10: 0.920}
"""The paper's Table 1: average reward by N."""

TAIL_FRACTION = 1 / 6
"""The share of a run's last iterations its average reward is taken over (the paper's last
500 of ~3,000)."""


def average_reward(rows: Progress, fraction: float = TAIL_FRACTION) -> float:
    """The mean step reward over the last `fraction` of a run's iterations (at least one);
    NaN before the first iteration."""
    if not rows:
        return math.nan
    tail = rows[-max(1, math.ceil(fraction * len(rows))) :]
    return float(np.mean([r["reward"] for r in tail]))


def _reward_section(runs: Mapping[str, Progress], out: Path) -> Section:
    rewards = {variant: average_reward(rows) for variant, rows in runs.items()}
    frames = [FUTURE_FRAMES[v] for v in rewards]
    lines = [
        "Average step reward over the last sixth of each run's iterations (paper Table 1: the "
        "last 500 of ~3,000; 1.0 is the maximum):",
        "",
        "| number of future frames (N) | " + " | ".join(str(n) for n in frames) + " |",
        "|:---|" + "---:|" * len(frames),
        "| average reward | " + " | ".join(f"{r:.3f}" for r in rewards.values()) + " |",
        "| paper | " + " | ".join(f"{PAPER_TABLE1[n]:.3f}" for n in frames) + " |",
    ]
    return Section("\n".join(lines), {"average_reward": rewards})


ABLATION = Ablation(
    name="table1",
    title="Look-ahead ablation (paper Table 1)",
    description=(
        "How many future kinematic frames N the policy needs: 1, 5 (the default) or 10. Each "
        "policy refines with its own N; streaming needs a look-ahead of max(N, 2) frames."
    ),
    variants={name: {"env.future_frames": n} for name, n in FUTURE_FRAMES.items()},
    metrics=ABLATION_METRICS,
    section=_reward_section,
)
"""What ``hoic experiment table1`` runs (`hoic.experiments.ablation.run_ablation`)."""
