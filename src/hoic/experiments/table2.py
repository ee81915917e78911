"""`hoic experiment table2`: the paper's Table 2 on the bundled test set, without training.

For each object, its policy (the one shipped with hoic, or ``DIR/OBJECT.{json,safetensors}``)
refines every test sequence of the object with its deterministic mean action, the ground truth
held back; each refinement is evaluated against the ground truth beside the kinematic input and
the two baselines (``smoothing``: the input smoothed and pushed out of the object; ``pd_only``:
PD tracking of the input in the simulator, without a policy). The report is the mean over the
sequences per object and column: the paper's Table 2 metrics (APE, object IoU, Phys. ratio,
penetration, hand and object smoothness as mean accelerations), the fingertip error against the
ground truth, and the contact support and compensation share of design.md; beside them the
paper's own figures for its method (its recordings and tracker: for scale, not a comparison).

Evaluations are cached per object on the SHA-256 of the policy files, of the test sequences and
on the IoU resolution, so a rerun with the same inputs only rewrites the report.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hoic.errors import ConfigError
from hoic.experiments.ablation import (
    evaluate_policy,
    finite,
    metric_table,
    read_cached,
    write_cached,
)
from hoic.io_utils import write_text_atomic
from hoic.policy.bundled_policies import object_policy

OBJECTS = ("box", "bottle", "banana")
"""The objects of the paper's Table 2 (and of the bundled test set)."""

COLUMNS = ("input", "smoothing", "pd_only", "hoic", "paper")
"""The table's columns: the evaluated methods, then the paper's figures."""

METRICS = (
    "ape_px",
    "obj_iou",
    "phys_ratio",
    "penetration_mm",
    "hand_accel",
    "object_accel",
    "tip_err_mm",
    "comp_share",
    "contact_support",
)
"""The table's rows (keys of `hoic.evaluate.report.METRICS`)."""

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
        workers: Worker processes, each evaluating one test sequence at a time.
    """

    objects: tuple[str, ...] = OBJECTS
    iou_scale: float = 0.5
    workers: int = 2

    def __post_init__(self) -> None:
        if not self.objects or len(set(self.objects)) != len(self.objects):
            raise ConfigError(
                f"objects = {','.join(self.objects)!r}; fix: name each object once, e.g. "
                f"{','.join(OBJECTS)}"
            )
        if not 0.0 < self.iou_scale <= 1.0:
            raise ConfigError(f"iou_scale = {self.iou_scale}; fix: use a scale in (0, 1]")


def sequences_of(object_name: str, folder: Path | None) -> list[Path]:
    """The test sequences of an object: ``folder/OBJECT_*.npz``, or the bundled ones.

    Raises:
        ConfigError: `folder` holds none of the object's.
        AssetError: The installation has no bundled sequences of the object.
    """
    if folder is None:
        from hoic.data.bundled import bundled_sequences

        return bundled_sequences(object_name)
    paths = sorted(folder.glob(f"{object_name}_*.npz"))
    if not paths:
        raise ConfigError(
            f"sequences = {str(folder)!r} holds no {object_name}_*.npz; fix: put the "
            f"{object_name} test sequences there (e.g. hoic data synth --split test)"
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


def _check_objects(objects: tuple[str, ...]) -> None:
    from hoic.paths import known_object_names

    known = known_object_names()
    for name in objects:
        if name not in known:
            raise ConfigError(
                f"objects = {name!r} is not an object; fix: use objects of `hoic assets list` "
                f"({', '.join(known)})"
            )


def table2_markdown(objects: Mapping[str, Mapping[str, Any]]) -> str:
    """The report of `run_table2`'s results: one table per object."""
    lines = [
        "# Table 2: the test sequences refined by each object's policy",
        "",
        "Mean over each object's test sequences, refined without their ground truth. Columns: "
        "`input` (the kinematic tracker), `smoothing` (the input smoothed and pushed out of the "
        "object), `pd_only` (PD tracking of the input in the simulator, no policy), `hoic`; "
        "`paper`: the HOIC paper's Table 2 for its method, on its own recordings and tracker "
        "(IoU as a fraction, smoothness as m/s²; for scale).",
        "",
    ]
    for name, entry in objects.items():
        policy = entry["policy"]
        samples = policy["samples"]
        sequences = [s["name"] for s in entry["sequences"]]
        resets = entry["columns"]["hoic"]["resets"]
        paper = {"paper": entry["paper"]} if entry["paper"] else {}
        table = metric_table({**entry["columns"], **paper}, COLUMNS, METRICS)
        lines += [
            f"## {name}",
            "",
            f"Policy: {policy['source']}, {'?' if samples is None else f'{samples:,}'} samples, "
            f"commit {policy['commit'] or 'unknown'}. Test sequences: {', '.join(sequences)}; "
            f"hoic resets to the input per sequence: {resets:.1f}.",
            "",
            table.to_markdown(),
        ]
    return "\n".join(lines)


def run_table2(
    config: Table2Config,
    out: str | os.PathLike[str],
    *,
    policies: str | os.PathLike[str] | None = None,
    sequences: str | os.PathLike[str] | None = None,
) -> dict[str, Any]:
    """Refines and evaluates every test sequence of each object with its policy; writes
    ``table2.md``, ``results.json`` and per sequence ``OBJECT/SEQUENCE/`` (table, per-frame
    plots) into `out`, and returns the results.

    Args:
        config: The objects and the IoU resolution.
        out: The output folder (reused: evaluations of unchanged inputs are not repeated).
        policies: A folder of ``OBJECT.json`` + ``OBJECT.safetensors`` (default: the policies
            shipped with hoic).
        sequences: A folder of ``OBJECT_*.npz`` test sequences with ground truth (default: the
            bundled test set).

    Returns:
        ``{"config": ..., "objects": {OBJECT: {"columns": {COLUMN: {METRIC: mean}},
        "sequences": [{"name": ..., "columns": ...}], "policy": {...}, "paper": {...}}}}``.

    Raises:
        ConfigError: An unknown object, or a folder without an object's policy or sequences
            (before any work).
    """
    from hoic.evaluate.metrics import MetricsConfig
    from hoic.evaluate.runner import EvaluationConfig

    _check_objects(config.objects)
    policy_folder = None if policies is None else Path(policies)
    sequence_folder = None if sequences is None else Path(sequences)
    inputs = {
        name: (object_policy(name, policy_folder), sequences_of(name, sequence_folder))
        for name in config.objects
    }
    out = Path(out)
    evaluation = EvaluationConfig(
        baselines=True, video=False, metrics=MetricsConfig(iou_scale=config.iou_scale)
    )
    objects: dict[str, Any] = {}
    for name, (policy, paths) in inputs.items():
        files = [policy.with_suffix(".json"), policy.with_suffix(".safetensors")]
        key = {
            "policy_sha256": sha256_of(files),
            "sequences_sha256": sha256_of(paths),
            "iou_scale": config.iou_scale,
        }
        summary_path = out / name / "summary.json"
        summary = read_cached(summary_path, key)
        if summary is None:
            evaluated = evaluate_policy(policy, paths, out / name, evaluation, config.workers)
            summary = write_cached(summary_path, key, evaluated)
        training = json.loads(files[0].read_text(encoding="utf-8")).get("training", {})
        objects[name] = {
            "columns": summary["columns"],
            "sequences": [{"name": s, "columns": c} for s, c in summary["sequences"].items()],
            "policy": {
                "source": "bundled" if policy_folder is None else f"{policy_folder.name}/{name}",
                "sha256": key["policy_sha256"],
                "samples": training.get("samples"),
                "iterations": training.get("iterations"),
                "commit": training.get("git_commit"),
            },
            "paper": PAPER_TABLE2.get(name, {}),
        }
    write_text_atomic(out / "table2.md", table2_markdown(objects))
    payload = {"config": dataclasses.asdict(config), "objects": objects}
    write_text_atomic(out / "results.json", json.dumps(finite(payload), indent=1))
    return payload
