"""Exported inference policies: the actor, its observation normaliser and the env config it was
trained with, as ``NAME.safetensors`` + ``NAME.json`` (loading never unpickles).

This package needs no PyTorch: a refinement loads and runs a policy in numpy. Training writes
the files (`hoic.train.export.export_policy`)."""

from __future__ import annotations

from hoic.policy.io import Policy, PolicyError, describe_policy

__all__ = ["Policy", "PolicyError", "describe_policy"]
