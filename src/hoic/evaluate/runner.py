"""`hoic evaluate`: a refinement against its kinematic input and the baselines, as the paper's
Table 2 (rows = metrics, columns = input / smoothing / PD only / hoic), with per-frame plots and a
side-by-side video."""

from __future__ import annotations

import dataclasses
import logging
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from hoic.data.sequence import Sequence
from hoic.errors import SequenceError
from hoic.evaluate.baselines import SmoothingConfig, smooth_and_push_out
from hoic.evaluate.metrics import (
    MetricsConfig,
    SequenceEvaluation,
    evaluate_sequence,
    evaluate_sequences,
    ground_truth_of,
)
from hoic.evaluate.report import MetricTable, plot_frames, write_csv, write_json, write_markdown
from hoic.evaluate.support import contact_support_curve, force_bookkeeping
from hoic.scene import Scene, build_scene

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class EvaluationConfig:
    """Settings of `evaluate_refinement`.

    Attributes:
        baselines: Also evaluate the smoothing and PD-only baselines of the input.
        metrics: The metric settings (IoU rendering and its resolution, the audit).
        smoothing: The smoothing baseline's settings.
        video: Write ``compare.mp4``: the input and the refinement side by side.
        progress: Say each stage on stderr, with progress bars for the PD baseline and the
            video (the metrics' rendering takes minutes on a long sequence).
    """

    baselines: bool = False
    metrics: MetricsConfig = field(default_factory=MetricsConfig)
    smoothing: SmoothingConfig = field(default_factory=SmoothingConfig)
    video: bool = True
    progress: bool = False


@dataclass(frozen=True)
class EvaluationResult:
    """What `evaluate_refinement` computed and wrote.

    Attributes:
        table: The metrics by column.
        evaluations: Per-frame and summary metrics of each column.
        sequences: The evaluated sequence of each column (the baselines' outputs included).
        files: The files written.
    """

    table: MetricTable
    evaluations: dict[str, SequenceEvaluation]
    sequences: dict[str, Sequence]
    files: list[Path]


def _check_pair(source: Sequence, refined: Sequence) -> None:
    checks = (
        ("object", source.object, refined.object),
        ("frames", source.num_frames, refined.num_frames),
        ("fps", source.fps, refined.fps),
    )
    for name, expected, got in checks:
        if expected != got:
            raise SequenceError(
                f"refined {name}",
                f"is {got!r}, the input's is {expected!r}",
                "pass the refinement of this input (hoic refine --input IN.npz)",
            )


def _per_frame_curves(
    evaluations: dict[str, SequenceEvaluation], sequences: dict[str, Sequence], scene: Scene
) -> dict[str, dict[str, NDArray[np.float64]]]:
    curves: dict[str, dict[str, NDArray[np.float64]]] = {
        "fingertip error (mm)": {},
        "object position error (mm)": {},
        "residual force ‖f_res‖ (N)": {},
        "penetration (mm)": {},
        "hand–object contacts": {},
    }
    for column, evaluation in evaluations.items():
        frames = evaluation.frames
        curves["fingertip error (mm)"][column] = frames.tip_err_mm
        curves["object position error (mm)"][column] = frames.obj_pos_err_mm
        curves["residual force ‖f_res‖ (N)"][column] = frames.residual_force_n
        curves["penetration (mm)"][column] = frames.penetration_mm
        curves["hand–object contacts"][column] = frames.num_contacts.astype(np.float64)
    compensation = {
        column: np.linalg.norm(sequence.extras["compensation_force"], axis=1)
        for column, sequence in sequences.items()
        if "compensation_force" in sequence.extras
    }
    if compensation:
        curves["compensation force ‖f_c‖ (N)"] = compensation
    support = {column: contact_support_curve(s, scene) for column, s in sequences.items()}
    curves["contact support (0–1)"] = {c: v for c, v in support.items() if v is not None}
    return {name: values for name, values in curves.items() if values}


def evaluate_refinement(
    source: Sequence,
    refined: Sequence,
    out_dir: str | os.PathLike[str],
    config: EvaluationConfig | None = None,
) -> EvaluationResult:
    """Evaluates a refinement against its kinematic input (and the baselines) and writes the
    report: ``table.md``, ``table.csv``, ``metrics.json``, ``frames.png`` and, with
    `config.video`, ``compare.mp4`` (input and refinement side by side, the truth as a ghost,
    `hoic.render.video.COMPARE_VIDEO`). Where the input lost
    frames, ``table.md`` and ``metrics.json`` (keys ``valid_frames``, ``lost_frames``) also
    give the metrics over its valid and over its lost frames.

    Metrics against ground truth use the input's ``gt_*`` fields; without them they are
    missing (the physics metrics remain).

    Args:
        source: The kinematic input (with its ground truth where it has one).
        refined: Its refinement (`hoic refine`'s output).
        out_dir: The report folder (created).
        config: Settings.

    Raises:
        SequenceError: The refinement is not of this input (object, frames, rate).
    """
    config = config or EvaluationConfig()
    _check_pair(source, refined)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    truth = ground_truth_of(source) if source.has_ground_truth else None
    kinematic = dataclasses.replace(source, gt={})
    sequences = {"input": kinematic}
    if config.baselines:
        from hoic.refine import pd_tracking

        _stage(config, "the baselines (smoothing, PD tracking)")
        sequences["smoothing"] = smooth_and_push_out(kinematic, config.smoothing)
        sequences["pd_only"] = pd_tracking(kinematic, progress=config.progress).sequence
    sequences["hoic"] = refined
    logger.info("evaluating %s", ", ".join(sequences))
    _stage(config, f"metrics of {', '.join(sequences)} (IoU silhouettes, physics audit)")
    if truth is None:
        evaluations = {c: evaluate_sequence(s, None, config.metrics) for c, s in sequences.items()}
    else:
        evaluations = evaluate_sequences(sequences, truth, config.metrics)
    scene = build_scene(source.object)
    results = {column: dict(e.summary) for column, e in evaluations.items()}
    for column, sequence in sequences.items():  # NaN for the kinematic columns
        results[column].update(force_bookkeeping(sequence, scene))
    table = MetricTable.from_results(results)
    subsets, sections = _frame_subsets(source, evaluations)
    files = [
        write_markdown(table, out / "table.md", sections),
        write_csv(table, out / "table.csv"),
        write_json(table, out / "metrics.json", subsets),
        plot_frames(
            _per_frame_curves(evaluations, sequences, scene),
            source.fps,
            out / "frames.png",
            title=f"{source.object}: per-frame metrics",
        ),
    ]
    if config.video:
        from hoic.render.video import COMPARE_VIDEO, render_comparison

        _stage(config, "compare.mp4")
        files.append(
            render_comparison(
                [kinematic, refined],
                out / "compare.mp4",
                ["input", "hoic"],
                config=COMPARE_VIDEO,
                progress=config.progress,
                truth=truth,
            )
        )
    return EvaluationResult(table, evaluations, sequences, files)


def _frame_subsets(
    source: Sequence, evaluations: dict[str, SequenceEvaluation]
) -> tuple[dict[str, MetricTable], dict[str, MetricTable]]:
    """The metrics over the input's valid and over its lost frames, when it lost some: by JSON
    key (``valid_frames``, ``lost_frames``) and by Markdown heading."""
    valid = source.valid_mask
    if valid.all():
        return {}, {}
    subsets, sections = {}, {}
    for key, mask, what in (("valid_frames", valid, "valid"), ("lost_frames", ~valid, "lost")):
        summaries = {column: e.summary_over(mask) for column, e in evaluations.items()}
        subsets[key] = sections[f"The {int(mask.sum())} {what} frames of {valid.size}"] = (
            MetricTable.from_results(summaries)
        )
    return subsets, sections


def _stage(config: EvaluationConfig, what: str) -> None:
    if config.progress:
        print(f"evaluate: {what}", file=sys.stderr, flush=True)
