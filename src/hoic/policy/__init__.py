"""Exported inference policies: the actor, its observation normaliser and the env config it was
trained with, as ``NAME.safetensors`` + ``NAME.json`` (loading never unpickles)."""

from __future__ import annotations

from hoic.policy.io import Policy, describe_policy, export_policy

__all__ = ["Policy", "describe_policy", "export_policy"]
