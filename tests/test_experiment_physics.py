"""The physics experiment's configurations and report (the training itself is a benchmark)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from hoic.experiments.ablation import AblationConfig, read_cached, report, variant_config
from hoic.experiments.physics import ABLATION, VARIANTS
from hoic.physics.surface_contact import PhysicsModel


def test_variants_differ_only_in_their_switches() -> None:
    config = AblationConfig(budget=1_000_000)
    configs = {name: variant_config(ABLATION, config, name) for name in VARIANTS}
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
        assert train.env.action.force_scale == (1.0 if weighted else 2.5)
    assert configs["paper"].env.physics.bound is PhysicsModel.PAPER


def test_report_and_cached_evaluations(tmp_path: Path) -> None:
    results = {
        "input": {"phys_ratio": 70.0, "contact_support": math.nan, "tip_err_mm": 6.0},
        "grounded": {"phys_ratio": 95.0, "contact_support": 0.8, "resets": 3.0},
    }
    runs = {"grounded": [{"samples": 50_000.0, "wall_s": 60.0}]}
    text = report(ABLATION, AblationConfig(budget=50_000), results, runs)
    assert "| metric | input | grounded |" in text
    assert "Budget 50,000 samples per run" in text
    switches = "`env.physics.bound = grounded`; `compensation_decay = None`"
    assert f"| grounded | {switches} | 50,000 | 1.0 | 3.0 |" in text
    path = tmp_path / "summary.json"
    path.write_text(json.dumps({"iteration": 4, "columns": {"hoic": {"a": None, "b": 1.0}}}))
    assert read_cached(path, {"iteration": 5}) is None  # trained further since: evaluate again
    cached = read_cached(path, {"iteration": 4})
    assert math.isnan(cached["columns"]["hoic"]["a"]) and cached["columns"]["hoic"]["b"] == 1.0
