"""`hoic experiment table2`: the paper's Table 2 on a test set, without training.

For each object, its policy (the one shipped with hoic, or ``DIR/OBJECT.{json,safetensors}``)
refines every test sequence of the object with its deterministic mean action, the ground truth
held back; each refinement is evaluated against the ground truth beside the kinematic input and
the two baselines (``smoothing``: the input smoothed and pushed out of the object; ``pd_only``:
PD tracking of the input in the simulator, without a policy). The test set is the bundled one
(two sequences per object, for the demo) or a benchmark's test split (``hoic data benchmark``:
ten per object). The report gives, per object and column, the mean over the sequences, their
standard deviation and the worst sequence, for the paper's Table 2 metrics (APE, object IoU,
Phys. ratio, penetration, hand and object smoothness as mean accelerations), the fingertip error
against the ground truth, and the contact support and compensation share of design.md; beside
them the paper's own figures for its method (its recordings and tracker: for scale, not a
comparison).

Sequences of all objects are evaluated in one pool of worker processes. Each evaluation is
cached in its sequence's folder on the SHA-256 of the policy files and of the sequence file and
on the IoU resolution, so an interrupted run resumes and a rerun with the same inputs only
rewrites the report.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hoic.constants import BUILTIN_OBJECTS
from hoic.data.io import sequence_files
from hoic.errors import ConfigError
from hoic.evaluate.metric_records import COMPENSATION_METRICS, PAPER_METRICS, is_metric, metric
from hoic.evaluate.report import MISSING
from hoic.experiments.ablation import Columns, evaluate_jobs, mean_columns, read_cached
from hoic.io_utils import write_json_atomic, write_text_atomic
from hoic.policy.bundled_policies import object_policy

"""The objects of the paper's Table 2 (and of the bundled test set)."""

COLUMNS = ("input", "smoothing", "pd_only", "hoic", "paper")
"""The table's columns: the evaluated methods, then the paper's figures."""

METRICS = (*PAPER_METRICS, "tip_err_mm", *COMPENSATION_METRICS)
"""The table's rows (keys of `hoic.evaluate.metric_records.METRICS`): the paper's, the
fingertip error against ground truth, and who carries the object."""

PAPER_TABLE2: dict[str, dict[str, float]] = {
    "box": {
        "ape_px": 13.09,
        "obj_iou": 0.7814,
        "phys_ratio": 91.06,
        "penetration_mm": 1.57,
        "hand_accel": 0.7028,
        "object_accel": 0.7072,
    },
    "bottle": {
        "ape_px": 11.88,
        "obj_iou": 0.8112,
        "phys_ratio": 98.74,
        "penetration_mm": 0.225,
        "hand_accel": 1.117,
        "object_accel": 1.101,
    },
    "banana": {
        "ape_px": 10.27,
        "obj_iou": 0.7353,
        "phys_ratio": 95.30,
        "penetration_mm": 0.870,
        "hand_accel": 0.5682,
        "object_accel": 0.5038,
    },
}
"""The paper's Table 2, column "Ours", in hoic's units: IoU as a fraction (the paper gives %)
and the smoothness as m/s² (the paper gives cm/s²)."""


@dataclass(frozen=True)
class Table2Config:
    """Settings of the Table 2 evaluation.

    Attributes:
        objects: The objects, each with a policy and test sequences.
        iou_scale: Size of the IoU masks relative to the camera image (0–1).
        workers: Worker processes, each evaluating one test sequence at a time (sequences of
            all objects share them).
        split: The split of a benchmark folder to evaluate: ``test`` for the reported table,
            ``val`` while choosing settings.
    """

    objects: tuple[str, ...] = BUILTIN_OBJECTS
    iou_scale: float = 0.5
    workers: int = 2
    split: str = "test"

    def __post_init__(self) -> None:
        if not self.objects or len(set(self.objects)) != len(self.objects):
            raise ConfigError(
                f"objects = {','.join(self.objects)!r}; fix: name each object once, e.g. "
                f"{','.join(BUILTIN_OBJECTS)}"
            )
        if not 0.0 < self.iou_scale <= 1.0:
            raise ConfigError(f"iou_scale = {self.iou_scale}; fix: use a scale in (0, 1]")


def sequences_of(object_name: str, folder: Path | None, split: str = "test") -> list[Path]:
    """The sequences of an object: those of a benchmark's split
    (``folder/OBJECT/SPLIT/OBJECT_*.npz``, as `hoic data benchmark` writes them), else
    ``folder/OBJECT_*.npz``, or the bundled test set when `folder` is None.

    Raises:
        ConfigError: `folder` holds none of the object's.
        AssetError: The installation has no bundled sequences of the object.
    """
    if folder is None:
        from hoic.data.bundled import bundled_sequences

        return bundled_sequences(object_name)
    split_folder = folder / object_name / split
    source = split_folder if split_folder.is_dir() else folder
    paths = sequence_files(source, f"{object_name}_*.npz")
    if not paths:
        raise ConfigError(
            f"data = {str(folder)!r} holds no {object_name}_*.npz, nor {object_name}/{split}/; "
            f"fix: pass a benchmark folder (hoic data benchmark --out DIR) or a folder of "
            f"{object_name} sequences with ground truth"
        )
    return paths


def sha256_of(paths: list[Path]) -> str:
    """The SHA-256 of the files' contents, in order."""
    digest = hashlib.sha256()
    for path in paths:
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                digest.update(block)
    return digest.hexdigest()


def _policy_sha256(policy: Path) -> str:
    """The SHA-256 of an exported policy's two files."""
    return sha256_of([policy.with_suffix(".json"), policy.with_suffix(".safetensors")])


def _check_objects(objects: tuple[str, ...]) -> None:
    from hoic.paths import known_object_names

    known = known_object_names()
    for name in objects:
        if name not in known:
            raise ConfigError(
                f"objects = {name!r} is not an object; fix: use objects of `hoic assets list` "
                f"({', '.join(known)})"
            )


def spread(per_sequence: Mapping[str, Columns]) -> dict[str, Any]:
    """The statistics of each column's values over the sequences (missing values ignored).

    Args:
        per_sequence: Sequence name → column → metric → value (NaN where missing).

    Returns:
        ``{"columns": means, "std": standard deviations (sample, n − 1; 0 for one sequence),
        "worst": the worst sequence's value, "worst_sequence": its name}``, each
        ``{COLUMN: {METRIC: ...}}``; worst is the highest value of a metric where lower is
        better (``resets`` among them) and the lowest of the others.
    """
    out: dict[str, Any] = {"columns": mean_columns(per_sequence)}
    out.update(std={}, worst={}, worst_sequence={})
    for column, metrics in out["columns"].items():
        for part in ("std", "worst", "worst_sequence"):
            out[part][column] = {}
        for key in metrics:
            named = [
                (name, s[column][key])
                for name, s in per_sequence.items()
                if math.isfinite(s[column][key])
            ]
            if not named:
                out["std"][column][key] = out["worst"][column][key] = math.nan
                out["worst_sequence"][column][key] = None
                continue
            values = np.array([v for _, v in named])
            higher_is_better = is_metric(key) and metric(key).higher_is_better  # resets: no
            worst = int((np.argmin if higher_is_better else np.argmax)(values))
            out["std"][column][key] = float(values.std(ddof=1)) if len(values) > 1 else 0.0
            out["worst"][column][key] = named[worst][1]
            out["worst_sequence"][column][key] = named[worst][0]
    return out


def _cell(entry: Mapping[str, Any], column: str, key: str, decimals: int) -> str:
    if column == "paper":
        value = entry["paper"].get(key, math.nan)
        return f"{value:.{decimals}f}" if math.isfinite(value) else MISSING
    mean = entry["columns"][column].get(key, math.nan)
    if not math.isfinite(mean):
        return MISSING
    if len(entry["sequences"]) == 1:
        return f"{mean:.{decimals}f}"
    std, worst = entry["std"][column][key], entry["worst"][column][key]
    return f"{mean:.{decimals}f} ± {std:.{decimals}f} ({worst:.{decimals}f})"


def _object_table(entry: Mapping[str, Any]) -> str:
    columns = [c for c in COLUMNS if c in entry["columns"] or (c == "paper" and entry["paper"])]
    lines = ["| metric | " + " | ".join(columns) + " |", "|:---|" + "---:|" * len(columns)]
    for row in map(metric, METRICS):
        cells = [_cell(entry, column, row.key, row.decimals) for column in columns]
        if all(cell == MISSING for cell in cells):
            continue
        lines.append(f"| {row.heading} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def table2_markdown(objects: Mapping[str, Mapping[str, Any]]) -> str:
    """The report of `run_table2`'s results: one table per object."""
    lines = [
        "# Table 2: the test sequences refined by each object's policy",
        "",
        "Each cell: mean ± standard deviation over the object's test sequences (the worst "
        "sequence in brackets), refined without their ground truth. Columns: `input` (the "
        "kinematic tracker), `smoothing` (the input smoothed and pushed out of the object), "
        "`pd_only` (PD tracking of the input in the simulator, no policy), `hoic`; `paper`: the "
        "HOIC paper's Table 2 for its method, on its own recordings and tracker (IoU as a "
        "fraction, smoothness as m/s²; for scale). ↓ lower is better, ↑ higher is better; — not "
        "available.",
        "",
    ]
    for name, entry in objects.items():
        policy = entry["policy"]
        samples = policy["samples"]
        sequences = [s["name"] for s in entry["sequences"]]
        resets = entry["columns"]["hoic"]["resets"]
        worst_resets = entry["worst"]["hoic"]["resets"]
        lines += [
            f"## {name}",
            "",
            f"Policy: {policy['source']}, {'?' if samples is None else f'{samples:,}'} samples, "
            f"commit {policy['commit'] or 'unknown'}. Test sequences ({len(sequences)}): "
            f"{', '.join(sequences)}; hoic resets to the input per sequence: {resets:.1f} "
            f"(worst {worst_resets:.0f}, {entry['worst_sequence']['hoic']['resets']}).",
            "",
            _object_table(entry),
        ]
    return "\n".join(lines)


def _evaluations(
    inputs: Mapping[str, tuple[Path, list[Path]]], out: Path, iou_scale: float, workers: int
) -> dict[str, dict[str, Columns]]:
    """Per object, per sequence (file stem), the evaluated columns: cached ones read back, the
    others evaluated in one pool and cached as they finish."""
    from hoic.evaluate.metrics import MetricsConfig
    from hoic.evaluate.runner import EvaluationConfig

    evaluation = EvaluationConfig(
        baselines=True, video=False, metrics=MetricsConfig(iou_scale=iou_scale)
    )
    results: dict[str, dict[str, Columns]] = {name: {} for name in inputs}
    missing: list[tuple[str, Path, Path, dict[str, Any]]] = []
    for name, (policy, paths) in inputs.items():
        policy_sha = _policy_sha256(policy)
        for path in paths:
            key = {
                "policy_sha256": policy_sha,
                "sequence_sha256": sha256_of([path]),
                "iou_scale": iou_scale,
            }
            cached = read_cached(out / name / path.stem / "columns.json", key)
            results[name][path.stem] = {} if cached is None else cached["columns"]
            if cached is None:
                missing.append((name, policy, path, key))
    if not missing:
        return results
    jobs = [(policy, path, out / name / path.stem) for name, policy, path, _ in missing]
    for (name, _, path, key), columns in zip(
        missing, evaluate_jobs(jobs, evaluation, workers), strict=True
    ):
        payload = {**key, "columns": columns}
        write_json_atomic(out / name / path.stem / "columns.json", payload)
        results[name][path.stem] = columns
    return results


def run_table2(
    config: Table2Config,
    out: str | os.PathLike[str],
    *,
    policies: str | os.PathLike[str] | None = None,
    data: str | os.PathLike[str] | None = None,
) -> dict[str, Any]:
    """Refines and evaluates every test sequence of each object with its policy; writes
    ``table2.md``, ``results.json`` and per sequence ``OBJECT/SEQUENCE/`` (table, per-frame
    plots, the cached columns) into `out`, and returns the results.

    Args:
        config: The objects, the IoU resolution and the worker processes.
        out: The output folder (reused: evaluations of unchanged inputs are not repeated).
        policies: A folder of ``OBJECT.json`` + ``OBJECT.safetensors`` (default: the policies
            shipped with hoic).
        data: A benchmark folder (its ``OBJECT/test/`` splits) or a folder of ``OBJECT_*.npz``
            test sequences with ground truth (default: the bundled test set).

    Returns:
        ``{"config": ..., "objects": {OBJECT: {"columns": {COLUMN: {METRIC: mean}}, "std": ...,
        "worst": ..., "worst_sequence": ..., "sequences": [{"name": ..., "columns": ...}],
        "policy": {...}, "paper": {...}}}}`` (see `spread`).

    Raises:
        ConfigError: An unknown object, or a folder without an object's policy or sequences
            (before any work).
    """
    _check_objects(config.objects)
    policy_folder = None if policies is None else Path(policies)
    data_folder = None if data is None else Path(data)
    inputs = {
        name: (object_policy(name, policy_folder), sequences_of(name, data_folder, config.split))
        for name in config.objects
    }
    out = Path(out)
    evaluated = _evaluations(inputs, out, config.iou_scale, config.workers)
    objects: dict[str, Any] = {}
    for name, (policy, _) in inputs.items():
        meta = json.loads(policy.with_suffix(".json").read_text(encoding="utf-8"))
        training = meta.get("training", {})
        objects[name] = {
            **spread(evaluated[name]),
            "sequences": [{"name": s, "columns": c} for s, c in evaluated[name].items()],
            "policy": {
                "source": "bundled" if policy_folder is None else f"{policy_folder.name}/{name}",
                "sha256": _policy_sha256(policy),
                "samples": training.get("samples"),
                "iterations": training.get("iterations"),
                "commit": training.get("git_commit"),
            },
            "paper": PAPER_TABLE2.get(name, {}),
        }
    write_text_atomic(out / "table2.md", table2_markdown(objects))
    payload = {"config": dataclasses.asdict(config), "objects": objects}
    write_json_atomic(out / "results.json", payload)
    return payload
