"""PPO training of the imitation policy: rollout workers (local processes or Ray actors),
the update, checkpoints and logs. See docs/train.md."""

from __future__ import annotations

from hoic.train.config import Backend, PPOConfig, Precision, TrainConfig

__all__ = ["Backend", "PPOConfig", "Precision", "TrainConfig"]
