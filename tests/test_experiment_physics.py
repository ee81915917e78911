"""The physics experiment's configurations and report (the training itself is a benchmark)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from hoic.errors import ConfigError
from hoic.experiments.physics import (
    VARIANTS,
    PhysicsExperimentConfig,
    _cached,
    _report,
    variant_config,
)
from hoic.physics.surface_contact import PhysicsModel


def test_variants_differ_only_in_their_switches() -> None:
    config = PhysicsExperimentConfig(budget=1_000_000)
    configs = {name: variant_config(config, name) for name in VARIANTS}
    iterations = math.ceil(1_000_000 / configs["paper"].batch_size)
    for name, (bound, decay, weighted) in VARIANTS.items():
        train = configs[name]
        assert train.samples == 1_000_000 and train.seed == config.seed
        assert train.env.physics.bound is bound
        curriculum = train.run_env.curriculum
        # the authors' 3,000-iteration schedule compressed into the run
        assert curriculum.horizon == iterations
        assert curriculum.phys_rate * iterations == pytest.approx(8e-4 * 3000)
        final = curriculum.compensation_factor(iterations)
        assert final == (0.0 if decay else 1.0)
        assert curriculum.compensation_factor(round(0.25 * iterations)) == 1.0
        assert train.env.action.weight_units == weighted
    assert configs["paper"].env.physics.bound is PhysicsModel.PAPER
    with pytest.raises(ConfigError, match="variant"):
        variant_config(config, "mystery")
    with pytest.raises(ConfigError, match="decay_start"):
        PhysicsExperimentConfig(decay_start=0.8, decay_end=0.2)


def test_report_and_cached_evaluations(tmp_path: Path) -> None:
    results = {
        "input": {"phys_ratio": 70.0, "contact_support": math.nan, "tip_err_mm": 6.0},
        "grounded": {"phys_ratio": 95.0, "contact_support": 0.8, "resets": 3.0},
    }
    runs = {"grounded": [{"samples": 50_000.0, "wall_s": 60.0}]}
    text = _report(PhysicsExperimentConfig(budget=50_000), results, runs, "curves.png")
    assert "| metric | input | grounded |" in text
    assert "| grounded | 50,000 | 1.0 | 3.0 |" in text
    path = tmp_path / "summary.json"
    path.write_text(json.dumps({"iteration": 4, "columns": {"hoic": {"a": None, "b": 1.0}}}))
    assert _cached(path, 5) is None  # trained further since: evaluate again
    cached = _cached(path, 4)
    assert math.isnan(cached["hoic"]["a"]) and cached["hoic"]["b"] == 1.0
