"""The training experiments (`hoic.experiments.ablation` and the paper's Table 1, Table 3 and
Fig. 5 on top of it): their variants, the runner's caching and outputs, the CLI. No training:
runs are hand-made ``progress.csv`` files and cached evaluations."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import pytest

from hoic.cli import main
from hoic.config_io import config_to_dict, with_overrides
from hoic.errors import ConfigError
from hoic.experiments import fig5, physics, table1, table3, tracking
from hoic.experiments.ablation import (
    EXPERIMENT_PPO,
    AblationConfig,
    compressed_curriculum,
    mean_columns,
    read_cached,
    run_ablation,
    variant_config,
    write_cached,
)
from hoic.physics.surface_contact import ContactModel
from hoic.train import TrainConfig
from hoic.train.trainer import PROGRESS_COLUMNS

ABLATIONS = [physics.ABLATION, table1.ABLATION, table3.ABLATION, fig5.ABLATION, tracking.ABLATION]


def _leaves(value: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(value, dict):
        return {
            k: v
            for key, inner in value.items()
            for k, v in _leaves(inner, f"{prefix}{key}.").items()
        }
    return {prefix[:-1]: value}


@pytest.mark.parametrize("ablation", ABLATIONS, ids=lambda a: a.name)
def test_variants_differ_exactly_in_their_switches(ablation) -> None:
    config = AblationConfig(budget=1_000_000)
    default = compressed_curriculum(
        TrainConfig(samples=1_000_000, workers=2, seed=1, ppo=EXPERIMENT_PPO)
    )
    base = _leaves(config_to_dict(default))
    for name, switches in ablation.variants.items():
        leaves = _leaves(config_to_dict(variant_config(ablation, config, name)))
        changed = {p for p in base.keys() | leaves.keys() if base.get(p, "") != leaves.get(p, "")}
        switched = {
            path for path in switches if any(p == path or p.startswith(f"{path}.") for p in changed)
        }
        # every changed field is under a switch; every switch changes something, unless it
        # sets the default's own value (the physics experiment's explicit paper bound)
        assert all(any(p == s or p.startswith(f"{s}.") for s in switches) for p in changed), name
        unchanged = set(switches) - switched
        assert all(with_overrides(default, {s: switches[s]}) == default for s in unchanged), name


def test_the_switches_of_the_paper_ablations() -> None:
    config = AblationConfig()
    contact = {v: variant_config(table3.ABLATION, config, v) for v in table3.ABLATION.variants}
    assert {v: c.env.physics.model for v, c in contact.items()} == {
        "none": ContactModel.NONE,
        "point": ContactModel.POINT,
        "surface": ContactModel.SURFACE,
        "none_always": ContactModel.NONE,
        "point_always": ContactModel.POINT,
        "surface_always": ContactModel.SURFACE,
    }
    assert {v for v, c in contact.items() if c.compensation_decay is None} == {
        "none_always",
        "point_always",
        "surface_always",
    }
    frames = {
        v: variant_config(table1.ABLATION, config, v).env.future_frames
        for v in table1.ABLATION.variants
    }
    assert frames == {"n1": 1, "n5": 5, "n10": 10}
    runs = {v: variant_config(fig5.ABLATION, config, v) for v in ("none", "always", "decay")}
    assert not runs["none"].env.action.compensation
    assert runs["always"].env.action.compensation and runs["always"].compensation_decay is None
    assert runs["decay"] == variant_config(table3.ABLATION, config, "surface")  # the default
    assert runs["decay"].compensation_decay == TrainConfig().compensation_decay
    assert runs["decay"].samples == 1_500_000  # the default budget
    assert runs["always"] == contact["surface_always"]
    fixes = {v: variant_config(tracking.ABLATION, config, v) for v in tracking.ABLATION.variants}
    assert fixes["default"] == runs["decay"]  # one run serves every experiment's default
    assert fixes["lead"].env.action.lead_targets and not runs["decay"].env.action.lead_targets
    reward = fixes["sharp_object"].env.reward
    assert (reward.k_opos, reward.k_orot) == (3 * TrainConfig().env.reward.k_opos, 1.5)


def test_unknown_variants_and_switches_are_named() -> None:
    with pytest.raises(
        ConfigError,
        match=r"variants = 'none,mystery'.*mystery.*some of none, point, surface, none_always",
    ):
        table3.ABLATION.check_variants(("none", "mystery"))
    with pytest.raises(ConfigError, match="variant"):
        variant_config(table1.ABLATION, AblationConfig(), "n3")
    with pytest.raises(ConfigError, match=r"'future' is not a field of EnvConfig"):
        with_overrides(TrainConfig(), {"env.future": 3})
    with pytest.raises(ConfigError, match="budget"):
        AblationConfig(budget=0)


def test_refinement_uses_the_policys_own_future_frames(tmp_path: Path) -> None:
    from dataclasses import replace

    from hoic.data import load_sequence
    from hoic.data.bundled import bundled_sequences
    from hoic.envs.action import action_size
    from hoic.envs.observation import observation_size
    from hoic.policy import Policy
    from hoic.refine import StreamingRefiner, refine_sequence
    from hoic.train import PPOConfig
    from hoic.train.export import export_policy
    from hoic.train.trainer import Trainer

    clip = load_sequence(bundled_sequences("box")[0]).slice_frames(0, 12)
    for n in (1, 10):
        train = variant_config(table1.ABLATION, AblationConfig(), f"n{n}")
        train = replace(train, ppo=PPOConfig(policy_hidden=(16,), value_hidden=(8,)))
        run = tmp_path / f"n{n}"
        Trainer("box", train, run, observation_size(n), action_size(train.env.action)).save()
        export_policy(run, tmp_path / f"policy{n}")
        policy = Policy.load(tmp_path / f"policy{n}")
        assert policy.env_config.future_frames == n
        bridge = policy.env_config.bridge_frames  # a lost frame's bridge looks ahead too
        assert StreamingRefiner(policy, "box").lookahead == max(n, 2) + bridge
        refined = refine_sequence(policy, replace(clip, gt={}))  # observations of size 127 + 98 N
        assert refined.sequence.num_frames == 12


def test_table1_average_reward_over_the_last_sixth() -> None:
    rows = [{"reward": float(i), "samples": 1e5 * i} for i in range(1, 13)]  # 12 iterations
    assert table1.average_reward(rows) == pytest.approx((11 + 12) / 2)
    assert table1.average_reward(rows[:3]) == 3.0  # at least one iteration
    assert math.isnan(table1.average_reward([]))


def test_fig5_normalises_the_total_reward_over_every_run() -> None:
    runs = {
        "none": [{"reward": 0.2, "samples": 100.0}, {"reward": 0.3, "samples": 200.0}],
        "always": [{"reward": 0.5, "samples": 100.0}, {"reward": 0.6, "samples": 300.0}],
    }
    normalised = fig5.normalised_total_reward(runs)  # totals 20, 30 | 50, 120
    values = {v: [r[fig5.NORMALISED] for r in rows] for v, rows in normalised.items()}
    assert values["none"] == pytest.approx([0.0, 10 / 100])
    assert values["always"] == pytest.approx([30 / 100, 1.0])
    assert normalised["none"][0]["reward"] == 0.2  # the rows are kept


def _write_run(run: Path, config: TrainConfig, samples: list[float], rewards: list[float]) -> None:
    """A trained run as the runner reads it: ``config.json`` and ``progress.csv``."""
    run.mkdir(parents=True)
    document = {"object": "box", "config": config_to_dict(config)}
    (run / "config.json").write_text(json.dumps(document))
    with open(run / "progress.csv", "w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=PROGRESS_COLUMNS)
        writer.writeheader()
        for i, (s, r) in enumerate(zip(samples, rewards, strict=True)):
            writer.writerow(
                {
                    "iteration": i + 1,
                    "samples": s,
                    "wall_s": 60.0 * (i + 1),
                    "reward": r,
                    "episode_length": 10 + i,
                    "info/comp_share": 1.0 - 0.1 * i,
                }
            )


def _sequences(hoic_value: float) -> dict[str, Any]:
    return {
        "box_test_000": {
            "input": {
                "ape_px": 5.0,
                "phys_ratio": 66.0,
                "contact_support": math.nan,
                "resets": 0.0,
            },
            "hoic": {
                "ape_px": hoic_value,
                "phys_ratio": 90.0,
                "contact_support": 0.5,
                "resets": 2.0,
            },
        },
        "box_test_001": {
            "input": {
                "ape_px": 7.0,
                "phys_ratio": 70.0,
                "contact_support": math.nan,
                "resets": 0.0,
            },
            "hoic": {
                "ape_px": hoic_value + 2,
                "phys_ratio": 94.0,
                "contact_support": 0.7,
                "resets": 4.0,
            },
        },
    }


def test_cache_round_trip_and_means(tmp_path: Path) -> None:
    path = tmp_path / "summary.json"
    written = write_cached(path, {"policy_sha256": "ab"}, _sequences(10.0))
    assert written["columns"]["hoic"] == {
        "ape_px": 11.0,
        "phys_ratio": 92.0,
        "contact_support": 0.6,
        "resets": 3.0,
    }
    assert math.isnan(written["columns"]["input"]["contact_support"])
    assert read_cached(path, {"policy_sha256": "cd"}) is None
    cached = read_cached(path, {"policy_sha256": "ab"})
    assert cached["columns"]["hoic"] == written["columns"]["hoic"]
    assert math.isnan(cached["sequences"]["box_test_001"]["input"]["contact_support"])
    assert mean_columns(cached["sequences"])["input"]["ape_px"] == 6.0


def test_runner_reuses_runs_and_evaluations(tmp_path: Path, monkeypatch) -> None:
    """Runs with their budget are not trained again, evaluations of their last iteration not
    repeated: the runner only writes the report, the results and the figures."""
    import hoic.experiments.ablation as runner

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("no training or evaluation expected")

    monkeypatch.setattr(runner, "evaluate_policy", refuse)
    monkeypatch.setattr("hoic.train.trainer.train", refuse)
    config = AblationConfig(budget=100_000)
    for i, variant in enumerate(fig5.ABLATION.variants):
        run = tmp_path / "runs" / variant
        trained = variant_config(fig5.ABLATION, config, variant)
        _write_run(run, trained, [50_000, 100_000], [0.1 * i, 0.2 * i])
        summary = tmp_path / "evaluation" / variant / "summary.json"
        write_cached(summary, {"iteration": 2.0}, _sequences(10.0 + i))
    results = run_ablation(fig5.ABLATION, config, tmp_path, data=tmp_path / "clips", progress=False)
    assert results["results"]["always"]["ape_px"] == 12.0
    assert results["results"]["input"]["phys_ratio"] == 68.0
    assert results["variants"]["none"] == {"env.action.compensation": False}
    assert results["runs"]["decay"]["samples"] == 100_000
    assert results["normalised_total_reward"]["decay"] == pytest.approx([0.5, 1.0])
    stored = json.loads((tmp_path / "results.json").read_text())
    assert stored["results"]["input"]["contact_support"] is None
    assert stored["sequences"]["none"]["box_test_000"]["hoic"]["resets"] == 2.0
    text = (tmp_path / "report.md").read_text()
    assert "| metric | input | none | always | decay |" in text
    assert "| always | `compensation_decay = None` | 100,000 | 2.0 | 3.0 |" in text
    assert "Budget 100,000 samples per run" in text
    assert "![Fig. 5 learning curves](fig5.png)" in text
    for figure in ("curves.png", "fig5.png"):
        assert (tmp_path / figure).stat().st_size > 10_000
    # a run of another configuration (here: another variant's, copied in) is refused
    none = tmp_path / "runs" / "none" / "config.json"
    (tmp_path / "runs" / "always" / "config.json").write_bytes(none.read_bytes())
    with pytest.raises(ConfigError, match="runs/always was trained with another configuration"):
        run_ablation(fig5.ABLATION, config, tmp_path, data=tmp_path / "clips", progress=False)
    (tmp_path / "runs" / "always" / "config.json").unlink()
    with pytest.raises(ConfigError, match="no hoic run config"):
        run_ablation(fig5.ABLATION, config, tmp_path, data=tmp_path / "clips", progress=False)
    # a run short of its budget trains on (here: refused)
    with pytest.raises(AssertionError, match="no training"):
        run_ablation(
            fig5.ABLATION,
            AblationConfig(budget=150_000),
            tmp_path,
            data=tmp_path / "clips",
            progress=False,
        )


def test_table_sections(tmp_path: Path) -> None:
    rows = [{"reward": 0.9, "samples": 1.0}]
    section = table1.ABLATION.section({"n1": rows, "n10": rows}, tmp_path)
    assert "| number of future frames (N) | 1 | 10 |" in section.markdown
    assert "| average reward | 0.900 | 0.900 |" in section.markdown
    assert "| paper | 0.910 | 0.920 |" in section.markdown
    assert section.data == {"average_reward": {"n1": 0.9, "n10": 0.9}}
    paper = table3.ABLATION.section({}, tmp_path).markdown
    assert "| metric | none | point | surface |" in paper
    assert "| APE (px) ↓ | 13.57 | 13.38 | 13.09 |" in paper


@pytest.mark.parametrize("name", ["physics", "table1", "table3", "fig5", "tracking", "table2"])
def test_experiment_commands_have_help(name: str, capsys) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["experiment", name, "--help"])
    assert exit_info.value.code == 0
    assert f"usage: hoic experiment {name}" in capsys.readouterr().out


def test_ablation_commands_build_their_config(tmp_path: Path, monkeypatch, capsys) -> None:
    calls = []
    monkeypatch.setattr(
        "hoic.experiments.ablation.run_ablation", lambda *a, **k: calls.append((a, k))
    )
    args = [
        "--budget",
        "200000",
        "--workers",
        "1",
        "--variants",
        "none,point",
        "--out",
        str(tmp_path),
    ]
    assert main(["experiment", "table3", *args]) == 0
    (ablation, config, out), kwargs = calls[-1]
    assert ablation is table3.ABLATION and out == tmp_path
    assert config == AblationConfig(budget=200_000, workers=1)
    assert kwargs == {"data": None, "variants": ("none", "point")}
    assert main(["experiment", "fig5"]) == 0
    (ablation, config, out), kwargs = calls[-1]
    assert ablation is fig5.ABLATION and out == Path("runs/fig5")
    assert config == AblationConfig() and kwargs["variants"] is None
    assert "report.md" in capsys.readouterr().out


def test_a_bad_variant_stops_before_any_work(tmp_path: Path, capsys) -> None:
    out = tmp_path / "t1"
    assert main(["experiment", "table1", "--variants", "n2", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "variants = 'n2'" in err and "n1, n5, n10" in err
    assert not out.exists()


def test_overrides_by_dotted_path_and_by_mapping() -> None:
    config = TrainConfig()
    changed = with_overrides(config, {"env.physics": {"friction": 0.5}, "ppo.log_std": -2.0})
    assert changed.env.physics.friction == 0.5 and changed.ppo.log_std == -2.0
    assert changed.env.physics.offset == config.env.physics.offset  # the mapping names one field
    assert with_overrides(config, {"env.physics.friction": 0.5}) == with_overrides(
        config, {"env.physics": {"friction": 0.5}}
    )
    with pytest.raises(ConfigError, match=r"'fricton' is not a field of SurfaceContactConfig"):
        with_overrides(config, {"env.physics": {"fricton": 0.5}})
