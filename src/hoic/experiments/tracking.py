"""`hoic experiment tracking`: two changes aimed at the tracking targets, against the default.

The refinements of the shipped policies stay on the object (Phys. ratio ≥ 90 %) but hold it
away from the input's grasp: on the box, the object's pose in the palm frame differs from the
input's by about 21 mm and 19° on average, and the palm lags the input by about three frames.
The variants test a fix for each cause at the same budget:

- ``default``: the default training configuration;
- ``lead``: PD targets led by the reference velocity (`ActionConfig.lead_targets`), which
  removes the PD controller's lag behind a moving reference;
- ``sharp_object``: object pose kernels three times as sharp (`RewardConfig.k_opos` 30 /m,
  `k_orot` 1.5 /rad, from the authors' 10 and 0.5): at 21 mm and 19° the pose term falls
  to 0.32 instead of 0.69, so holding the object off its input pose costs reward.

The report lists every metric, fingertip and object pose errors included.
"""

from __future__ import annotations

from hoic.experiments.ablation import Ablation

ABLATION = Ablation(
    name="tracking",
    title="Tracking fixes: lead targets and sharper object kernels",
    description=(
        "Whether the refinement follows the input closer with PD targets led by the "
        "reference velocity (`lead`) or with object pose kernels three times as sharp "
        "(`sharp_object`), at the same budget as the default."
    ),
    variants={
        "default": {},
        "lead": {"env.action.lead_targets": True},
        "sharp_object": {"env.reward.k_opos": 30.0, "env.reward.k_orot": 1.5},
    },
)
"""What ``hoic experiment tracking`` runs (`hoic.experiments.ablation.run_ablation`)."""
