"""Calibration of the tracker model on the bundled test set (or on given files).

Prints, per sequence and on average, what the audit measures for the tracker's output ("input")
and for the ground truth: mean penetration (mm), the Phys. ratio (%; the ground truth's also by
the unit-consistent criterion), and the fingertip 3-D error of the input against the ground truth
(mm), with the share of frames the tracker lost; then the lowest ground-truth Phys. ratio.

    python benchmarks/calibration.py [FILE ...] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from hoic.data import load_sequence
from hoic.data.bundled import bundled_sequences
from hoic.evaluate.metrics import fingertip_error
from hoic.physics.audit import audit_sequence

KEYS = (
    "penetration_mm_input",
    "penetration_mm_gt",
    "phys_ratio_input",
    "phys_ratio_gt",
    "phys_ratio_unit_gt",
    "fingertip_error_mm",
    "invalid_fraction",
)


def measure(path: Path) -> dict[str, float]:
    """The calibration figures of one sequence file with ground truth."""
    sequence = load_sequence(path)
    audit = audit_sequence(sequence)
    if audit.gt is None:
        raise SystemExit(f"{path} has no ground truth (gt_* fields)")
    return {
        "penetration_mm_input": audit.input.summary.penetration_mm_mean,
        "penetration_mm_gt": audit.gt.summary.penetration_mm_mean,
        "phys_ratio_input": audit.input.summary.phys_ratio,
        "phys_ratio_gt": audit.gt.summary.phys_ratio,
        "phys_ratio_unit_gt": audit.gt.summary.phys_ratio_unit_consistent,
        "fingertip_error_mm": float(np.mean(fingertip_error(sequence)) * 1000.0),
        "invalid_fraction": float(np.mean(~sequence.valid_mask)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("files", nargs="*", type=Path, help="default: the bundled test set")
    parser.add_argument("--json", type=Path, help="write the figures as JSON here")
    args = parser.parse_args()
    files = args.files or bundled_sequences()
    started = time.perf_counter()
    rows = {str(path): measure(path) for path in files}
    mean = {key: float(np.mean([row[key] for row in rows.values()])) for key in KEYS}
    header = f"{'sequence':<28}" + "".join(f"{key:>22}" for key in KEYS)
    print(header)
    for name, row in [*((Path(p).name, r) for p, r in rows.items()), ("mean", mean)]:
        print(f"{name:<28}" + "".join(f"{row[key]:>22.3f}" for key in KEYS))
    lowest = min(min(row["phys_ratio_gt"], row["phys_ratio_unit_gt"]) for row in rows.values())
    print(f"lowest ground-truth Phys. ratio (either criterion): {lowest:.1f} %")
    print(f"({len(rows)} sequences in {time.perf_counter() - started:.1f} s)")
    if args.json:
        payload = {"sequences": rows, "mean": mean, "lowest_phys_ratio_gt": lowest}
        args.json.write_text(json.dumps(payload, indent=1) + "\n")


if __name__ == "__main__":
    main()
