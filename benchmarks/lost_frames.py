"""Accuracy on the frames a tracker lost, before and after bridging them.

Refines each sequence with its object's shipped policy twice: with lost frames bridged (the
policy's settings, `EnvConfig.bridge_frames`) and with lost frames used as they are
(``bridge_frames=None``, how hoic refined before). Prints, per object and over all files, the
errors against the ground truth over the lost and over the valid frames for the tracker's input
and both refinements, and the resets per minute inside and outside the lost frames.

    python benchmarks/lost_frames.py [FILE ...] [--workers N] [--json OUT]

The default files are the bundled test set; the benchmark's test split is
``runs/benchmark/*/test/*.npz`` (`hoic data benchmark`).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from hoic.data import load_sequence
from hoic.data.bundled import bundled_sequences
from hoic.evaluate.metrics import MetricsConfig, evaluate_sequences, ground_truth_of
from hoic.policy import Policy
from hoic.policy.bundled_policies import bundled_policy_path
from hoic.refine import refine_sequence

METHODS = ("input", "before", "after")
"""The tracker's input, the refinement with lost frames used as they are, and with them bridged."""
METRICS = ("tip_err_mm", "obj_pos_err_mm", "obj_rot_err_deg", "phys_ratio", "penetration_mm")


def measure(path: Path) -> dict[str, object]:
    """The figures of one sequence file with ground truth and lost frames."""
    sequence = load_sequence(path)
    if not sequence.has_ground_truth:
        raise SystemExit(f"{path} has no ground truth (gt_* fields)")
    policy = Policy.load(bundled_policy_path(sequence.object))
    as_is = dataclasses.replace(policy.env_config, bridge_frames=None)
    refined = {
        "before": refine_sequence(dataclasses.replace(policy, env_config=as_is), sequence),
        "after": refine_sequence(policy, sequence),
    }
    kinematic = dataclasses.replace(sequence, gt={})
    motions = {"input": kinematic, **{k: r.sequence for k, r in refined.items()}}
    evaluations = evaluate_sequences(
        motions, ground_truth_of(sequence), MetricsConfig(render_iou=False)
    )
    lost = ~sequence.valid_mask
    row: dict[str, object] = {"object": sequence.object, "lost_frames": int(lost.sum())}
    for subset, mask in (("lost", lost), ("valid", ~lost)):
        for method, evaluation in evaluations.items():
            summary = evaluation.summary_over(mask)
            row.update({f"{subset}.{method}.{key}": summary[key] for key in METRICS})
    minutes = sequence.duration / 60.0
    for method, result in refined.items():
        resets = np.zeros(sequence.num_frames, dtype=bool)
        resets[result.reset_frames] = True
        row[f"lost.{method}.resets_per_min"] = float(resets[lost].sum()) / minutes
        row[f"valid.{method}.resets_per_min"] = float(resets[~lost].sum()) / minutes
    return row


def _mean(rows: list[dict[str, object]]) -> dict[str, float]:
    keys = [k for k, v in rows[0].items() if isinstance(v, int | float)]
    return {k: float(np.nanmean([float(row[k]) for row in rows])) for k in keys}  # type: ignore[arg-type]


def _print(name: str, means: dict[str, float]) -> None:
    print(f"\n{name} ({means['lost_frames']:.0f} lost frames per sequence on average)")
    print(f"{'':10s}{'metric':18s}" + "".join(f"{m:>10s}" for m in METHODS))
    for subset in ("lost", "valid"):
        for key in (*METRICS, "resets_per_min"):
            cells = [means.get(f"{subset}.{m}.{key}", float("nan")) for m in METHODS]
            print(f"{subset:10s}{key:18s}" + "".join(f"{c:10.2f}" for c in cells))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("files", nargs="*", type=Path, help="default: the bundled test set")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--json", type=Path, help="write the figures as JSON here")
    args = parser.parse_args()
    files = args.files or bundled_sequences()
    started = time.perf_counter()
    with ProcessPoolExecutor(max(1, args.workers)) as pool:
        rows = dict(zip(map(str, files), pool.map(measure, files), strict=True))
    by_object: dict[str, list[dict[str, object]]] = defaultdict(list)
    for row in rows.values():
        by_object[str(row["object"])].append(row)
    objects = {name: _mean(group) for name, group in sorted(by_object.items())}
    overall = _mean(list(rows.values()))
    for name, means in objects.items():
        _print(name, means)
    _print("all", overall)
    elapsed = time.perf_counter() - started
    print(f"\n{len(files)} sequences in {elapsed:.0f} s")
    if args.json:
        document = {"objects": objects, "all": overall, "sequences": rows, "seconds": elapsed}
        args.json.write_text(json.dumps(document, indent=2) + "\n")


if __name__ == "__main__":
    main()
