"""The shared runner of the training experiments: named variants of the default training
configuration, each trained at the same budget, refining the same test sequences.

An `Ablation` names its variants by their switches: dotted `TrainConfig` field paths and the
values they take (``{"env.physics.model": ContactModel.NONE}``); everything else is the default
`TrainConfig`. `run_ablation` trains every variant on the same kinematic clips (resuming from its
checkpoints, skipping a run that has its budget), exports its policy, refines the object's test
sequences with it (their ground truth held back for the evaluation), evaluates them against the
ground truth, and writes ``report.md``, ``results.json`` and ``curves.png`` (learning curves from
each run's ``progress.csv``). Evaluations are cached per trained iteration, so a rerun only
evaluates the runs that trained further.

Folder layout of an experiment: ``data/`` (training clips, unless given), ``runs/VARIANT/``,
``policies/VARIANT.{json,safetensors}``, ``evaluation/VARIANT/SEQUENCE/`` (table, per-frame
plots) and ``evaluation/VARIANT/summary.json`` (the cache).
"""

from __future__ import annotations

import csv
import dataclasses
import enum
import json
import logging
import math
import multiprocessing
import os
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np
from tqdm import tqdm

from hoic.config_io import with_overrides
from hoic.errors import ConfigError
from hoic.evaluate.metric_records import COMPENSATION_METRICS, PAPER_METRICS, SEQUENCE_METRICS
from hoic.io_utils import atomic_path, write_json_atomic, write_text_atomic
from hoic.train import PPOConfig, TrainConfig

if TYPE_CHECKING:
    from hoic.evaluate.report import MetricTable
    from hoic.evaluate.runner import EvaluationConfig

logger = logging.getLogger(__name__)

ConfigT = TypeVar("ConfigT")

Progress = list[dict[str, float]]
"""The rows of a run's ``progress.csv`` (one per iteration; NaN where a cell is empty)."""

Columns = dict[str, dict[str, float]]
"""Evaluation results: method (``input``, ``hoic``, ...) → metric key → value (NaN: missing)."""

REPORTED = (*SEQUENCE_METRICS, *COMPENSATION_METRICS)
"""Every metric of an evaluation (keys of `hoic.evaluate.metric_records.METRICS`)."""

ABLATION_METRICS = (*PAPER_METRICS, *COMPENSATION_METRICS)
"""The rows of the ablations (Table 1, Fig. 5): the paper's Table 2 metrics and the compensation
metrics of design.md."""

CURVES = (
    ("reward", "mean step reward"),
    ("info/r_phys", "physics reward r_phys"),
    ("info/comp_share", "compensation share ‖f_c‖/(m‖g‖)"),
    ("info/contact_support", "contact support (0–1)"),
    ("episode_length", "episode length (steps)"),
)
"""Learning curves of ``curves.png``: (``progress.csv`` column, label)."""


@dataclass(frozen=True)
class AblationConfig:
    """Settings shared by every variant of a training experiment.

    Attributes:
        object_name: The object.
        budget: Transitions (samples) each variant trains on.
        train_minutes: Minutes of kinematic training clips (the benchmark's train split,
            written into the experiment folder when no data folder is given).
        clip_seconds: Length of each training clip (s).
        workers: Rollout worker processes.
        seed: The training seed (the same for every variant).
        iou_scale: Size of the IoU masks relative to the camera image (0–1).
        compress_curriculum: Run the reward curriculum's whole schedule (the authors' 3,000
            iterations) within the budget's iterations, for every variant.
    """

    object_name: str = "box"
    budget: int = 1_500_000
    train_minutes: float = 1.0
    clip_seconds: float = 10.0
    workers: int = 2
    seed: int = 1
    iou_scale: float = 0.5
    compress_curriculum: bool = True

    def __post_init__(self) -> None:
        if self.budget < 1:
            raise ConfigError(f"budget = {self.budget}; fix: give a positive number of samples")
        if not 0.0 < self.iou_scale <= 1.0:
            raise ConfigError(f"iou_scale = {self.iou_scale}; fix: use a scale in (0, 1]")


@dataclass(frozen=True)
class Section:
    """An experiment's own part of the report.

    Attributes:
        markdown: Text appended to ``report.md``.
        data: Entries added to ``results.json``.
    """

    markdown: str
    data: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Ablation:
    """A training experiment.

    Attributes:
        name: The command's name (``hoic experiment NAME``).
        title: The report's title.
        description: What the variants test (Markdown, the report's first paragraph).
        variants: Each variant's switches: dotted `TrainConfig` field path → value. The
            switches are the only difference between variants (and from the default).
        metrics: The rows of the report's table (keys of `REPORTED`).
        section: Builds the experiment's own report part from the runs' progress rows; it may
            write files into the experiment folder (its second argument).
    """

    name: str
    title: str
    description: str
    variants: Mapping[str, Mapping[str, Any]]
    metrics: tuple[str, ...] = REPORTED
    section: Callable[[Mapping[str, Progress], Path], Section] | None = None

    def check_variants(self, variants: tuple[str, ...]) -> None:
        """Raises a `ConfigError` unless `variants` names some of this experiment's variants."""
        unknown = [v for v in variants if v not in self.variants]
        if unknown or not variants:
            raise ConfigError(
                f"variants = {','.join(variants)!r}: {', '.join(unknown) or 'none given'} "
                f"not a variant of the {self.name} experiment; fix: use some of "
                f"{', '.join(self.variants)}"
            )


def compressed_curriculum(config: TrainConfig) -> TrainConfig:
    """`config` with the authors' reward schedule (3,000 iterations, ~150 M samples) run within
    its own iterations: a budget of a few million samples would otherwise see only the start,
    where r_phys ≈ 1 whatever the physics."""
    full = config.env.curriculum
    iterations = config.iterations
    factor = full.horizon / iterations
    curriculum = replace(
        full,
        horizon=iterations,
        phys_rate=full.phys_rate * factor,
        hand_rate=full.hand_rate * factor,
    )
    return replace(config, env=replace(config.env, curriculum=curriculum))


EXPERIMENT_PPO = PPOConfig(epochs=5, minibatches=1)
"""The PPO schedule of the training experiments: the authors' five full-batch epochs, with
which their documented results were measured (the trainer's default became one pass in ten
minibatches later, `docs/train.md`); it also lets their earlier run folders resume."""


def variant_config(ablation: Ablation, config: AblationConfig, variant: str) -> TrainConfig:
    """The training configuration of one variant: the default `TrainConfig` with
    `EXPERIMENT_PPO`, at the budget, workers and seed of `config`, with the variant's
    switches."""
    ablation.check_variants((variant,))
    base = TrainConfig(
        samples=config.budget, workers=config.workers, seed=config.seed, ppo=EXPERIMENT_PPO
    )
    train = with_overrides(base, ablation.variants[variant])
    return compressed_curriculum(train) if config.compress_curriculum else train


def training_data(config: AblationConfig, out: Path, data: Path | None) -> Path:
    """`data`, or the benchmark's train clips written into ``out/data`` (once)."""
    if data is not None:
        return data
    from hoic.benchmark.splits import plan_for_minutes, write_split

    folder = out / "data"
    plan = plan_for_minutes(config.object_name, "train", config.train_minutes, config.clip_seconds)
    write_split(plan, folder, seed=0)
    return folder


def read_progress(run: Path) -> Progress:
    """The rows of ``run/progress.csv`` (none before the first iteration)."""
    path = run / "progress.csv"
    if not path.is_file():
        return []
    with open(path, newline="", encoding="utf-8") as f:
        return [{k: float(v) if v else math.nan for k, v in r.items()} for r in csv.DictReader(f)]


def check_run_config(run: Path, object_name: str, train_config: TrainConfig) -> None:
    """Checks that a trained run is the variant's: the same object and the same `TrainConfig`
    but for `samples`. A variant shared by two experiments (the default) can so be trained once
    and its run folder copied into the other experiment.

    Raises:
        ConfigError: ``run/config.json`` is missing, unreadable, or another configuration's.
    """
    from hoic.config_io import config_from_dict

    path = run / "config.json"
    try:
        stored = json.loads(path.read_text(encoding="utf-8"))
        config = config_from_dict(TrainConfig, stored["config"])
    except (OSError, ValueError, KeyError, TypeError, ConfigError) as error:
        raise ConfigError(
            f"{path}: no hoic run config ({error}); fix: delete {run} to train the variant anew"
        ) from None
    if (
        stored.get("object") != object_name
        or replace(config, samples=train_config.samples) != train_config
    ):
        raise ConfigError(
            f"{run} was trained with another configuration than this variant's (see "
            f"{path}); fix: delete {run} to train the variant anew"
        )


def _train(
    train_config: TrainConfig, object_name: str, data: Path, run: Path, progress: bool
) -> None:
    from hoic.train.checkpoint import latest_checkpoint
    from hoic.train.trainer import train

    rows = read_progress(run)
    done = rows[-1]["samples"] if rows else 0
    if done >= train_config.samples:
        check_run_config(run, object_name, train_config)
        logger.info("%s: trained already (%d samples)", run.name, done)
        return
    resume = latest_checkpoint(run) is not None
    train(object_name, data, run, train_config, resume=resume, progress=progress)


def evaluate_policy(
    policy_path: Path,
    sequences: list[Path],
    out: Path,
    evaluation: EvaluationConfig,
    workers: int = 1,
) -> dict[str, Columns]:
    """Refines each test sequence with a policy (its ground truth held back) and evaluates the
    refinement against it into ``out/SEQUENCE/``.

    Args:
        policy_path: An exported policy (`hoic.policy.Policy.load`).
        sequences: Test sequence files (with ground truth).
        out: The evaluation folder.
        evaluation: The evaluation settings (baselines, IoU resolution).
        workers: Worker processes, each evaluating one sequence at a time (1: in this process).

    Returns:
        Per sequence (file stem), the metrics of each evaluated column plus ``resets`` (how
        often the simulation was put back on the input; 0 for the kinematic columns).
    """
    jobs = [(policy_path, path, out / path.stem) for path in sequences]
    results = evaluate_jobs(jobs, evaluation, workers)
    return {path.stem: columns for path, columns in zip(sequences, results, strict=True)}


def evaluate_jobs(
    jobs: list[tuple[Path, Path, Path]], evaluation: EvaluationConfig, workers: int = 1
) -> Iterator[Columns]:
    """Refines and evaluates each (policy, test sequence, output folder) job as
    `evaluate_policy` does, in parallel; yields each job's columns in order, as it finishes,
    with a progress bar on stderr.

    Args:
        jobs: The jobs; policies may differ between them.
        evaluation: The evaluation settings.
        workers: Worker processes, each evaluating one job at a time (1: in this process).
    """
    workers = max(1, min(workers, len(jobs)))
    with tqdm(total=len(jobs), desc="refine and evaluate", unit="sequence") as progress:
        if workers == 1:
            for job in jobs:
                yield _evaluate_sequence(*job, evaluation)
                progress.update()
            return
        # fresh interpreters: each worker makes its own OpenGL context
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(workers, mp_context=context) as pool:
            arguments = (*zip(*jobs, strict=True), [evaluation] * len(jobs))
            for columns in pool.map(_evaluate_sequence, *arguments):
                yield columns
                progress.update()


def _evaluate_sequence(
    policy_path: Path, path: Path, out: Path, evaluation: EvaluationConfig
) -> Columns:
    from hoic.data import load_sequence
    from hoic.evaluate.runner import evaluate_refinement
    from hoic.policy import Policy
    from hoic.refine import refine_sequence

    source = load_sequence(path)
    refined = refine_sequence(Policy.load(policy_path), replace(source, gt={})).sequence
    result = evaluate_refinement(source, refined, out, evaluation)
    table = result.table.to_json()["metrics"]
    columns: Columns = {}
    for column, sequence in result.sequences.items():
        values = {key: _nan(table[key][column]) for key in REPORTED if key in table}
        resets = sequence.meta.get("refinement", {}).get("resets", 0)
        columns[column] = {**values, "resets": float(resets)}
    return columns


def mean_columns(per_sequence: Mapping[str, Columns]) -> Columns:
    """The mean of each column's values over the sequences (ignoring missing ones)."""
    first = next(iter(per_sequence.values()))
    means: Columns = {}
    for column, metrics in first.items():
        means[column] = {}
        for key in metrics:
            values = [
                s[column][key] for s in per_sequence.values() if math.isfinite(s[column][key])
            ]
            means[column][key] = float(np.mean(values)) if values else math.nan
    return means


def read_cached(path: Path, key: Mapping[str, Any]) -> dict[str, Any] | None:
    """The evaluation a former call wrote with the same `key` (missing values as NaN), or None.

    Args:
        path: The ``summary.json`` of `write_cached`.
        key: What the evaluation depends on (a run's iteration, a policy file's hash).
    """
    if not path.is_file():
        return None
    cached = json.loads(path.read_text(encoding="utf-8"))
    if any(cached.get(k) != v for k, v in key.items()):
        return None
    return _nan(cached)


def write_cached(
    path: Path, key: Mapping[str, Any], per_sequence: Mapping[str, Columns]
) -> dict[str, Any]:
    """Writes an evaluation under `key`: ``{**key, "columns": means, "sequences": ...}``, and
    returns it."""
    summary = {**key, "columns": mean_columns(per_sequence), "sequences": dict(per_sequence)}
    write_json_atomic(path, summary)
    return summary


def metric_table(
    results: Mapping[str, Mapping[str, float]], order: tuple[str, ...], metrics: tuple[str, ...]
) -> MetricTable:
    """The table of `results` (columns in `order`) with only the rows of `metrics`."""
    from hoic.evaluate.report import MetricTable

    table = MetricTable.from_results(
        {c: {k: v for k, v in r.items() if k in metrics} for c, r in results.items()}, order
    )
    rows = tuple(m for m in table.rows if m.key in metrics)
    return replace(table, rows=rows, values={m.key: table.values[m.key] for m in rows})


def plot_curves(
    runs: Mapping[str, Progress],
    path: Path,
    curves: tuple[tuple[str, str], ...] = CURVES,
) -> Path:
    """Learning curves over samples: one panel per (column, label) of `curves`, one line per run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(curves), figsize=(4 * len(curves), 3.4), layout="constrained")
    for ax, (key, label) in zip(np.atleast_1d(axes), curves, strict=True):
        for variant, rows in runs.items():
            if rows:
                ax.plot([r["samples"] / 1e6 for r in rows], [r.get(key, math.nan) for r in rows])
                ax.lines[-1].set_label(variant)
        ax.set_xlabel("samples (M)")
        ax.set_title(label, fontsize=10)
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].legend(fontsize=8)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return path


def describe_switches(switches: Mapping[str, Any]) -> str:
    """``path = value`` of each switch (``default`` when there are none)."""
    return "; ".join(f"`{p} = {_plain(v)}`" for p, v in switches.items()) or "default"


def report(
    ablation: Ablation,
    config: AblationConfig,
    results: Mapping[str, Mapping[str, float]],
    runs: Mapping[str, Progress],
    section: Section | None = None,
) -> str:
    """The Markdown report: setup (budget, data, defaults), the metric table (input and each
    variant), each run's switches, samples, wall time and resets, the section and the curves."""
    decay = TrainConfig().compensation_decay
    default_decay = (
        "always on"
        if decay is None
        else f"1 → {decay.floor:g} between {decay.start:.0%} and {decay.end:.0%} of the iterations"
    )
    curriculum = (
        "the authors' 3,000-iteration reward curriculum compressed into each run's iterations"
        if config.compress_curriculum
        else "the authors' reward curriculum"
    )
    table = metric_table(results, ("input", *ablation.variants), ablation.metrics)
    lines = [
        f"# {ablation.title}: {config.object_name}",
        "",
        ablation.description,
        "",
        f"Budget {config.budget:,} samples per run; every run is the default training "
        f"configuration (compensation {default_decay}; {curriculum}) except its switches. "
        f"Training data: {config.train_minutes:g} min of {config.clip_seconds:g}-s kinematic "
        f"clips; evaluation: the bundled test sequences of the {config.object_name} (mean over "
        "them), refined without their ground truth.",
        "",
        table.to_markdown(),
        "| run | switches | samples | wall (min) | resets per test sequence |",
        "|:---|:---|---:|---:|---:|",
    ]
    for variant, rows in runs.items():
        last = rows[-1] if rows else {}
        resets = results.get(variant, {}).get("resets", math.nan)
        lines.append(
            f"| {variant} | {describe_switches(ablation.variants[variant])} "
            f"| {last.get('samples', 0):,.0f} | {last.get('wall_s', 0) / 60:.1f} | {resets:.1f} |"
        )
    lines.append("")
    if section is not None:
        lines += [section.markdown, ""]
    lines += ["![learning curves](curves.png)", ""]
    return "\n".join(lines)


def run_ablation(
    ablation: Ablation,
    config: AblationConfig,
    out: str | os.PathLike[str],
    *,
    data: str | os.PathLike[str] | None = None,
    variants: tuple[str, ...] | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Trains, refines and evaluates every variant; writes ``report.md``, ``results.json`` and
    ``curves.png`` into `out` and returns the results.

    Args:
        ablation: The experiment.
        config: The shared settings.
        out: The experiment folder (runs, policies, evaluations, report); reused to resume.
        data: A folder of kinematic training clips (default: written from the benchmark).
        variants: The variants to run (default: all).
        progress: Show progress bars.

    Raises:
        ConfigError: An unknown variant (before any work).
    """
    from hoic.data.bundled import bundled_sequences
    from hoic.evaluate.metrics import MetricsConfig
    from hoic.evaluate.runner import EvaluationConfig
    from hoic.train.export import export_policy

    chosen = tuple(ablation.variants) if variants is None else variants
    ablation.check_variants(chosen)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    train_data = training_data(config, out, None if data is None else Path(data))
    sequences = bundled_sequences(config.object_name)
    evaluation = EvaluationConfig(video=False, metrics=MetricsConfig(iou_scale=config.iou_scale))
    results: dict[str, dict[str, float]] = {}
    runs: dict[str, Progress] = {}
    per_sequence: dict[str, Any] = {}
    for variant in chosen:
        run = out / "runs" / variant
        train_config = variant_config(ablation, config, variant)
        _train(train_config, config.object_name, train_data, run, progress)
        runs[variant] = read_progress(run)
        key = {"iteration": runs[variant][-1]["iteration"] if runs[variant] else 0}
        summary_path = out / "evaluation" / variant / "summary.json"
        summary = read_cached(summary_path, key)
        if summary is None:
            policy = out / "policies" / variant
            export_policy(run, policy)
            evaluated = evaluate_policy(policy, sequences, summary_path.parent, evaluation)
            summary = write_cached(summary_path, key, evaluated)
        results["input"] = summary["columns"]["input"]
        results[variant] = summary["columns"]["hoic"]
        per_sequence[variant] = summary.get("sequences", {})
    section = ablation.section(runs, out) if ablation.section else None
    plot_curves(runs, out / "curves.png")
    write_text_atomic(out / "report.md", report(ablation, config, results, runs, section))
    payload = {
        "experiment": ablation.name,
        "config": dataclasses.asdict(config),
        "variants": {v: {p: _plain(s) for p, s in ablation.variants[v].items()} for v in chosen},
        "results": results,
        "sequences": per_sequence,
        "runs": {v: rows[-1] if rows else {} for v, rows in runs.items()},
        **(section.data if section else {}),
    }
    write_json_atomic(out / "results.json", payload)
    return payload


def _plain(value: Any) -> Any:
    return value.value if isinstance(value, enum.Enum) else value


def _nan(value: Any) -> Any:
    """The inverse of `hoic.io_utils.json_safe` for metric values: None as NaN."""
    if isinstance(value, dict):
        return {k: _nan(v) for k, v in value.items()}
    return math.nan if value is None else value
