"""Shared test fixtures."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="package")
def hoic_cache_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One cache folder for the whole run, so each convex decomposition is computed once."""
    return tmp_path_factory.mktemp("hoic-cache")


@pytest.fixture(autouse=True)
def _isolated_hoic_dirs(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, hoic_cache_dir: Path
) -> None:
    """Points the user data folder at a fresh folder per test and the cache at the run's one."""
    monkeypatch.setenv("HOIC_DATA_DIR", str(tmp_path / "hoic-data"))
    monkeypatch.setenv("HOIC_CACHE_DIR", str(hoic_cache_dir))


@pytest.fixture(scope="package")
def untrained_box_policy(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An untrained box policy (seeded weights, small networks), exported like a trained one;
    the path to pass to `Policy.load` or ``--policy``."""
    from hoic.train import PPOConfig, TrainConfig
    from hoic.train.export import export_policy
    from hoic.train.trainer import Trainer

    folder = tmp_path_factory.mktemp("policy")
    config = TrainConfig(ppo=PPOConfig(policy_hidden=(32,), value_hidden=(16,)))
    Trainer("box", config, folder / "run", 617, 32).save()
    export_policy(folder / "run", folder / "box")
    return folder / "box"
