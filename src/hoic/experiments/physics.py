"""`hoic experiment physics`: which physics reward makes the fingers, not the compensation
wrench, carry the object.

Five configurations train at the same budget on the same kinematic clips of one object:

- ``paper``: the paper's surface-contact residual (edge forces unbounded above);
- ``paper_decay``: the same, with the compensation curriculum (its scale falls linearly from 1 to
  `PhysicsExperimentConfig.decay_floor` between `decay_start` and `decay_end`, as fractions of
  the run's iterations);
- ``grounded``: the grounded residual (each contact bounded by its simulated normal force);
- ``grounded_decay``: the grounded residual with the same curriculum;
- ``grounded_decay_weight``: the same, with the compensation action in units of the object's
  weight (`ActionConfig.weight_units`): the authors' 2.5 N per unit is 12 × the box's weight, so the
  exploration noise alone (σ = 0.1 unit) pushes the box with more than its weight.

Each policy then refines the object's bundled test sequences (ground truth held back for the
evaluation); the report gives, per configuration and beside the kinematic input, the Phys. ratio,
contact support, compensation share and tracking errors against ground truth, and the learning
curves (step reward, physics reward, compensation share, contact support, episode length).
Runs resume from their checkpoints, so an interrupted experiment continues where it stopped.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import logging
import math
import os
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from hoic.data import load_sequence
from hoic.data.bundled import bundled_sequences
from hoic.errors import ConfigError
from hoic.io_utils import write_text_atomic
from hoic.physics.surface_contact import PhysicsModel
from hoic.train import TrainConfig
from hoic.train.config import CompensationDecay

logger = logging.getLogger(__name__)

VARIANTS: dict[str, tuple[PhysicsModel, bool, bool]] = {
    "paper": (PhysicsModel.PAPER, False, False),
    "paper_decay": (PhysicsModel.PAPER, True, False),
    "grounded": (PhysicsModel.GROUNDED, False, False),
    "grounded_decay": (PhysicsModel.GROUNDED, True, False),
    "grounded_decay_weight": (PhysicsModel.GROUNDED, True, True),
}
"""Each configuration's physics model, whether its compensation decays, and whether its
compensation action is in units of the object's weight (`ActionConfig.weight_units`) instead of
the authors' 2.5 N and 0.125 N·m per unit."""

REPORTED = (
    "ape_px",
    "obj_iou",
    "phys_ratio",
    "contact_support",
    "comp_share",
    "tip_err_mm",
    "mpjpe_mm",
    "obj_pos_err_mm",
    "obj_rot_err_deg",
    "penetration_mm",
    "hand_accel",
    "object_accel",
)
"""The metrics of the report's table (keys of `hoic.evaluate.report.METRICS`)."""

CURVES = (
    ("reward", "mean step reward"),
    ("info/r_phys", "physics reward r_phys"),
    ("info/comp_share", "compensation share ‖f_c‖/(m‖g‖)"),
    ("info/contact_support", "contact support (0–1)"),
    ("episode_length", "episode length (steps)"),
)
"""Learning curves plotted from each run's ``progress.csv``: (column, label)."""


@dataclass(frozen=True)
class PhysicsExperimentConfig:
    """Settings of the physics experiment.

    Attributes:
        object_name: The object.
        budget: Transitions each configuration trains on.
        train_minutes: Minutes of kinematic training clips (the benchmark's train split,
            written into the experiment folder when no data folder is given).
        clip_seconds: Length of each training clip (s).
        decay_start: Where the compensation starts to decay, as a fraction of the iterations.
        decay_end: Where it reaches the floor, as a fraction of the iterations.
        decay_floor: The final compensation factor of the decaying configurations (0–1).
        workers: Rollout worker processes.
        seed: The training seed (the same for every configuration) and the data's seed.
        iou_scale: Size of the IoU masks relative to the camera image.
        compress_curriculum: Run the reward curriculum's whole schedule (the authors' 3,000
            iterations) within the budget's iterations, for every configuration.
    """

    object_name: str = "box"
    budget: int = 1_500_000
    train_minutes: float = 1.0
    clip_seconds: float = 10.0
    decay_start: float = 0.25
    decay_end: float = 0.75
    decay_floor: float = 0.0
    workers: int = 2
    seed: int = 1
    iou_scale: float = 0.5
    compress_curriculum: bool = True

    def __post_init__(self) -> None:
        if self.budget < 1:
            raise ConfigError(f"budget = {self.budget}; fix: give a positive number of samples")
        if not 0.0 <= self.decay_start <= self.decay_end <= 1.0:
            raise ConfigError(
                f"decay_start, decay_end = {self.decay_start}, {self.decay_end}; fix: use "
                "fractions with 0 ≤ start ≤ end ≤ 1"
            )


def variant_config(config: PhysicsExperimentConfig, variant: str) -> TrainConfig:
    """The training configuration of one variant (a key of `VARIANTS`)."""
    if variant not in VARIANTS:
        raise ConfigError(f"variant = {variant!r} is unknown; use one of {', '.join(VARIANTS)}")
    bound, decay, weight_scaled = VARIANTS[variant]
    base = TrainConfig(samples=config.budget, workers=config.workers, seed=config.seed)
    env = replace(base.env, physics=replace(base.env.physics, bound=bound))
    if weight_scaled:  # one unit: the object's weight (and that times its half diagonal)
        env = replace(
            env, action=replace(env.action, force_scale=1.0, torque_scale=1.0, weight_units=True)
        )
    iterations = base.iterations
    if config.compress_curriculum:
        # The authors' schedule reaches its end after 3,000 iterations (~150 M samples); a
        # budget of a few million samples would see only its start, where r_phys ≈ 1 for
        # every physics model. Compressed, the run ends where their schedule ends.
        full = env.curriculum
        factor = full.horizon / iterations
        env = replace(
            env,
            curriculum=replace(
                full,
                horizon=iterations,
                phys_rate=full.phys_rate * factor,
                hand_rate=full.hand_rate * factor,
            ),
        )
    decay_config = None
    if decay:
        decay_config = CompensationDecay(config.decay_start, config.decay_end, config.decay_floor)
    return replace(base, env=env, compensation_decay=decay_config)


def _training_data(config: PhysicsExperimentConfig, out: Path, data: Path | None) -> Path:
    if data is not None:
        return data
    from hoic.data.benchmark import plan_for_minutes, write_split

    folder = out / "data"
    plan = plan_for_minutes(config.object_name, "train", config.train_minutes, config.clip_seconds)
    write_split(plan, folder, seed=0)
    return folder


def _progress(run: Path) -> list[dict[str, float]]:
    path = run / "progress.csv"
    if not path.is_file():
        return []
    with open(path, newline="", encoding="utf-8") as f:
        return [{k: float(v) if v else math.nan for k, v in r.items()} for r in csv.DictReader(f)]


def _train(
    config: PhysicsExperimentConfig, variant: str, data: Path, run: Path, progress: bool
) -> None:
    from hoic.train.checkpoint import latest_checkpoint
    from hoic.train.trainer import train

    rows = _progress(run)
    done = rows[-1]["samples"] if rows else 0
    if done >= config.budget:
        logger.info("%s: trained already (%d samples)", variant, done)
        return
    resume = latest_checkpoint(run) is not None
    train_config = variant_config(config, variant)
    train(config.object_name, data, run, train_config, resume=resume, progress=progress)


def _evaluate(
    config: PhysicsExperimentConfig, policy_path: Path, out: Path
) -> dict[str, dict[str, float]]:
    """Refines every bundled test sequence; returns the mean metrics of the refinements and of
    the inputs, each a mean over the sequences."""
    from hoic.evaluate.metrics import MetricsConfig
    from hoic.evaluate.runner import EvaluationConfig, evaluate_refinement
    from hoic.policy import Policy
    from hoic.refine import refine_sequence

    policy = Policy.load(policy_path)
    evaluation = EvaluationConfig(video=False, metrics=MetricsConfig(iou_scale=config.iou_scale))
    per_sequence: dict[str, list[dict[str, Any]]] = {"input": [], "hoic": []}
    for path in bundled_sequences(config.object_name):
        source = load_sequence(path)
        refined = refine_sequence(policy, dataclasses.replace(source, gt={})).sequence
        folder = out / path.stem
        result = evaluate_refinement(source, refined, folder, evaluation)
        table = result.table.to_json()["metrics"]
        resets = {"input": 0.0, "hoic": float(refined.meta["refinement"]["resets"])}
        for column in per_sequence:
            values = {key: table.get(key, {}).get(column) for key in REPORTED}
            per_sequence[column].append({**values, "resets": resets[column]})
    return {column: _mean_of(rows) for column, rows in per_sequence.items()}


def _mean_of(rows: list[dict[str, Any]]) -> dict[str, float]:
    keys = rows[0].keys()
    out = {}
    for key in keys:
        values = [r[key] for r in rows if r[key] is not None]
        out[key] = float(np.mean(values)) if values else math.nan
    return out


def plot_curves(runs: dict[str, list[dict[str, float]]], path: Path) -> Path:
    """The learning curves of every configuration, one panel per `CURVES` entry."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(CURVES), figsize=(4 * len(CURVES), 3.4), layout="constrained")
    for ax, (key, label) in zip(axes, CURVES, strict=True):
        for variant, rows in runs.items():
            if rows:
                ax.plot([r["samples"] / 1e6 for r in rows], [r.get(key, math.nan) for r in rows])
                ax.lines[-1].set_label(variant)
        ax.set_xlabel("samples (M)")
        ax.set_title(label, fontsize=10)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)
    return path


def _report(
    config: PhysicsExperimentConfig,
    results: dict[str, dict[str, float]],
    runs: dict[str, list[dict[str, float]]],
    plot_name: str,
) -> str:
    from hoic.evaluate.report import MetricTable

    order = ("input", *VARIANTS)
    table = MetricTable.from_results(
        {c: {k: v for k, v in r.items() if k in REPORTED} for c, r in results.items()}, order
    )
    lines = [
        f"# Physics experiment: {config.object_name}",
        "",
        f"Budget {config.budget:,} samples per configuration; training data: "
        f"{config.train_minutes:g} min of {config.clip_seconds:g}-s kinematic clips; "
        f"evaluation: the bundled test sequences of the {config.object_name} (mean over them). "
        f"Decay: compensation factor 1 → {config.decay_floor:g} between {config.decay_start:.0%} "
        f"and {config.decay_end:.0%} of the iterations.",
        "",
        table.to_markdown(),
        "| run | samples | wall (min) | resets per test sequence |",
        "|:---|---:|---:|---:|",
    ]
    for variant, rows in runs.items():
        last = rows[-1] if rows else {}
        resets = results.get(variant, {}).get("resets", math.nan)
        lines.append(
            f"| {variant} | {last.get('samples', 0):,.0f} | {last.get('wall_s', 0) / 60:.1f} "
            f"| {resets:.1f} |"
        )
    lines += ["", f"![learning curves]({plot_name})", ""]
    return "\n".join(lines)


def run_physics_experiment(
    config: PhysicsExperimentConfig,
    out: str | os.PathLike[str],
    *,
    data: str | os.PathLike[str] | None = None,
    variants: tuple[str, ...] = tuple(VARIANTS),
    progress: bool = True,
) -> dict[str, Any]:
    """Trains, refines and evaluates every configuration; writes ``report.md``,
    ``results.json`` and ``curves.png`` into `out` and returns the results.

    Args:
        config: The experiment's settings.
        out: The experiment folder (runs, policies, evaluations, report); reused to resume.
        data: A folder of kinematic training clips (default: written from the benchmark).
        variants: The configurations to run (keys of `VARIANTS`).
        progress: Show progress bars.
    """
    from hoic.policy import export_policy

    for variant in variants:
        variant_config(config, variant)  # refuses unknown names before any work
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    train_data = _training_data(config, out, None if data is None else Path(data))
    results: dict[str, dict[str, float]] = {}
    runs: dict[str, list[dict[str, float]]] = {}
    for variant in variants:
        run = out / "runs" / variant
        _train(config, variant, train_data, run, progress)
        runs[variant] = _progress(run)
        policy = out / "policies" / variant
        summary = out / "evaluation" / variant / "summary.json"
        trained = runs[variant][-1]["iteration"] if runs[variant] else 0
        evaluated = _cached(summary, trained)
        if evaluated is None:
            export_policy(run, policy)
            evaluated = _evaluate(config, policy, out / "evaluation" / variant)
            cached = {"iteration": trained, "columns": _finite(evaluated)}
            write_text_atomic(summary, json.dumps(cached, indent=1))
        results["input"] = evaluated["input"]
        results[variant] = evaluated["hoic"]
    plot = plot_curves(runs, out / "curves.png")
    report = _report(config, results, runs, plot.name)
    write_text_atomic(out / "report.md", report)
    payload = {
        "config": dataclasses.asdict(config),
        "results": _finite(results),
        "runs": {v: rows[-1] if rows else {} for v, rows in runs.items()},
    }
    write_text_atomic(out / "results.json", json.dumps(payload, indent=1, default=_finite))
    return payload


def _cached(path: Path, iteration: float) -> dict[str, dict[str, float]] | None:
    """The evaluation a former call wrote for this run's last iteration, or None."""
    if not path.is_file():
        return None
    cached = json.loads(path.read_text(encoding="utf-8"))
    if cached.get("iteration") != iteration:
        return None
    return {
        column: {k: math.nan if v is None else v for k, v in values.items()}
        for column, values in cached["columns"].items()
    }


def _finite(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
