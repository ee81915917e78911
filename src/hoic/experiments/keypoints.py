"""``hoic experiment keypoints``: how well a tracker's 3-D keypoints come back as hoic's hand, and
what the refinement makes of them.

For every test sequence, the ground truth's hand is rendered as each layout's keypoints, given
Gaussian noise (σ per coordinate) and dropped points (a share of the points of every frame; the
frames the tracker lost stay lost), and imported (`hoic.retarget.importer.import_tracking`,
the hand size from bone lengths; given, for a layout without bones) with the tracker's object
poses relative to its hand, put on the true hand (`object_on_true_hand`). Reported per layout
and noise level, against the truth: the finger angles (°, mean absolute), the fingertips (mm)
and the palm position (mm), beside the native input's (the benchmark tracker's hoic-hand
output). Then the imports of one layout and noise level, in `KeypointsConfig.refine_draws`
independent noise draws, are refined with the shipped policies and evaluated
(`hoic.experiments.table2`); the draws' mean is compared with the native input's refinement.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hoic.constants import BUILTIN_OBJECTS
from hoic.data import load_sequence, save_sequence
from hoic.data.sequence import GT_HAND_SCALE_KEY, POSE_FIELDS, Sequence
from hoic.errors import ConfigError
from hoic.evaluate.metric_records import is_metric, metric
from hoic.experiments.table2 import Table2Config, run_table2, sequences_of
from hoic.io_utils import write_json_atomic, write_text_atomic
from hoic.retarget.files import Tracking
from hoic.retarget.importer import ImportConfig, export_tracking, import_tracking
from hoic.retarget.layouts import BUILTIN_LAYOUTS, TIPS6, load_layout
from hoic.retarget.objects import pose_matrices
from hoic.rotations import quat_conjugate, quat_multiply, quat_normalize, quat_to_matrix

FloatArray = NDArray[np.float64]

COMPARED = ("tip_err_mm", "obj_iou", "phys_ratio", "penetration_mm")
"""The refined Table 2 metrics the acceptance compares (and the resets)."""

DRAW_SEED_STRIDE = 100_000
"""Seed offset between the refined import's noise draws (draw 0 is the accuracy table's)."""


@dataclass(frozen=True)
class KeypointsConfig:
    """What `run_keypoints` measures.

    Attributes:
        objects: The objects.
        layouts: The keypoint layouts (built-in names).
        sigmas_mm: The noise levels, σ per coordinate (mm).
        drop: The share of keypoints dropped in every frame.
        refine_layout: The layout whose import is refined.
        refine_sigma_mm: The noise level whose import is refined (one of `sigmas_mm`).
        refine_draws: Independent noise draws of the refined import; the comparison uses the
            mean of their Table 2s. With two sequences an object, one draw's penetration moves
            by more than the 10 % the comparison allows.
        refine: Whether to refine and evaluate (Table 2) at all.
        frames: Use only the first `frames` frames of each sequence (None: all).
        seed: Seeds the noise.
        workers: Processes of the Table 2 evaluation.
    """

    objects: tuple[str, ...] = BUILTIN_OBJECTS
    layouts: tuple[str, ...] = ("mediapipe21", "openxr26", "tips6")
    sigmas_mm: tuple[float, ...] = (0.0, 2.0, 5.0, 10.0)
    drop: float = 0.05
    refine_layout: str = "mediapipe21"
    refine_sigma_mm: float = 5.0
    refine_draws: int = 3
    refine: bool = True
    frames: int | None = None
    seed: int = 0
    workers: int = 2

    def __post_init__(self) -> None:
        unknown = [name for name in self.layouts if name not in BUILTIN_LAYOUTS]
        if unknown:
            raise ConfigError(f"layouts {unknown}; fix: use {', '.join(BUILTIN_LAYOUTS)}")
        if self.refine and (
            self.refine_layout not in self.layouts or self.refine_sigma_mm not in self.sigmas_mm
        ):
            raise ConfigError(
                f"refine_layout = {self.refine_layout!r}, refine_sigma_mm = "
                f"{self.refine_sigma_mm}; fix: refine one of the layouts and noise levels"
            )
        if self.refine_draws < 1:
            raise ConfigError(f"refine_draws = {self.refine_draws}; fix: give at least 1")
        if not 0.0 <= self.drop < 1.0:
            raise ConfigError(f"drop = {self.drop}; fix: give a share in [0, 1)")


def hand_errors(motion: Sequence, truth: Sequence) -> dict[str, float]:
    """Finger angles (°, mean absolute), fingertips (mm, mean) and palm position (mm, mean) of
    a motion against its truth, each on its own hand size."""

    from hoic.evaluate.metrics import fingertip_positions

    def tips(sequence: Sequence) -> np.ndarray:
        poses = {name: getattr(sequence, name) for name in POSE_FIELDS}
        return fingertip_positions(sequence.object, poses, sequence.hand_scale)

    return {
        "joint_err_deg": float(np.degrees(np.abs(motion.hand_joints - truth.hand_joints).mean())),
        "tip_err_mm": float(1e3 * np.linalg.norm(tips(motion) - tips(truth), axis=-1).mean()),
        "root_err_mm": float(
            1e3 * np.linalg.norm(motion.hand_root_pos - truth.hand_root_pos, axis=-1).mean()
        ),
    }


def object_on_true_hand(sequence: Sequence, truth: Sequence) -> tuple[FloatArray, FloatArray]:
    """The tracker's object poses as seen from the tracker's hand root, put on the true hand
    root: positions (T, 3), m, and wxyz quaternions (T, 4), world frame.

    A tracker estimates hand and object from the same images, so the errors they share (its
    lag, its drift of the whole scene) do not change the object's pose in the hand. Pairing the
    truth's hand with the benchmark tracker's object as it is would pair two trackers: on the
    bundled test set the object's position in the hand frame is then 4.4–5.4 mm from the truth's
    against the benchmark tracker's own 2.4–2.9 mm, and the grasp the policy sees is looser
    than any tracker's. Here the object keeps the tracker's hand-relative errors (its sliding,
    the lag between hand and object); the synthetic keypoints add the hand's own.
    """
    tracker_root = quat_to_matrix(sequence.hand_root_quat)
    in_hand = np.einsum("tji,tj->ti", tracker_root, sequence.obj_pos - sequence.hand_root_pos)
    positions = truth.hand_root_pos + np.einsum(
        "tij,tj->ti", quat_to_matrix(truth.hand_root_quat), in_hand
    )
    relative = quat_multiply(quat_conjugate(sequence.hand_root_quat), sequence.obj_quat)
    return positions, quat_normalize(quat_multiply(truth.hand_root_quat, relative))


def synthetic_tracking(
    sequence: Sequence, truth: Sequence, layout_name: str, sigma: float, drop: float, seed: int
) -> Tracking:
    """The truth's hand as `layout_name`'s keypoints with noise σ (m) and dropped points, the
    tracker's object relative to its hand on the true hand (`object_on_true_hand`), and the
    tracker's lost frames lost."""
    tracking = export_tracking(truth, load_layout(layout_name))
    rng = np.random.default_rng(seed)
    points = tracking.keypoints + rng.normal(0.0, sigma, tracking.keypoints.shape)
    points[rng.random(points.shape[:2]) < drop] = np.nan
    points[~sequence.valid_mask] = np.nan
    matrices = pose_matrices(*object_on_true_hand(sequence, truth), "wxyz")
    return Tracking(tracking.times, points, None, matrices)


def imported_sequence(sequence: Sequence, tracking: Tracking, layout_name: str) -> Sequence:
    """The import of `tracking`, with `sequence`'s ground truth and camera (for evaluation)."""
    layout = load_layout(layout_name)
    # no bones to measure: the hand's size is given, as a glove's user would measure it
    scale = sequence.gt_hand_scale if layout is TIPS6 else None
    result = import_tracking(tracking, layout, sequence.object, ImportConfig(hand_scale=scale))
    imported = result.sequence
    return dataclasses.replace(
        imported,
        gt=dict(sequence.gt),
        camera_K=sequence.camera_K,
        camera_T_cw=sequence.camera_T_cw,
        image_size=sequence.image_size,
        meta={
            **imported.meta,
            GT_HAND_SCALE_KEY: sequence.gt_hand_scale,
            "fit_residual_mm": result.report["fit_residual_mm"],
        },
    )


def run_keypoints(
    config: KeypointsConfig,
    out: str | os.PathLike[str],
    *,
    data: str | os.PathLike[str] | None = None,
) -> dict[str, Any]:
    """Imports synthetic keypoints of every test sequence in every layout and noise level,
    measures the hand against the truth, refines one layout and noise level, and writes
    ``keypoints.md`` and ``results.json`` into `out` (each noise draw's refined imports in
    ``imported/LAYOUT_sigmaSmm/drawN/`` and their Table 2 in ``table2_imported/drawN/``, the
    native input's in ``table2_native/``).

    Args:
        config: Objects, layouts, noise levels, what to refine.
        out: The output folder (Table 2 evaluations of unchanged inputs are reused).
        data: A benchmark folder or a folder of test sequences (default: the bundled test set).
    """
    from hoic.evaluate.metrics import ground_truth_of

    out = Path(out)
    folder = None if data is None else Path(data)
    rows: dict[str, dict[str, list[dict[str, float]]]] = {}
    native: dict[str, list[dict[str, float]]] = {}
    refine_root = out / "imported" / f"{config.refine_layout}_sigma{config.refine_sigma_mm:g}mm"
    refine_folders = [refine_root / f"draw{d}" for d in range(config.refine_draws)]
    native_folder = out / "native"
    for name in config.objects:
        for k, path in enumerate(sequences_of(name, folder)):
            sequence = load_sequence(path)
            if config.frames is not None:
                sequence = sequence.slice_frames(0, min(config.frames, sequence.num_frames))
            truth = ground_truth_of(sequence)
            native.setdefault(name, []).append(hand_errors(sequence, truth))
            save_sequence(sequence, native_folder / path.name)
            for layout in config.layouts:
                for sigma in config.sigmas_mm:
                    seed = config.seed + 1000 * k + int(10 * sigma)
                    tracking = synthetic_tracking(
                        sequence, truth, layout, sigma / 1e3, config.drop, seed
                    )
                    imported = imported_sequence(sequence, tracking, layout)
                    key = f"{layout} σ={sigma:g}"
                    row = hand_errors(imported, truth)
                    row["fit_residual_mm"] = imported.meta["fit_residual_mm"]["mean"]
                    rows.setdefault(key, {}).setdefault(name, []).append(row)
                    if layout == config.refine_layout and sigma == config.refine_sigma_mm:
                        for draw, draw_folder in enumerate(refine_folders):
                            if draw:  # draw 0 is the import measured above
                                tracking = synthetic_tracking(
                                    sequence, truth, layout, sigma / 1e3, config.drop,
                                    seed + DRAW_SEED_STRIDE * draw,
                                )  # fmt: skip
                                imported = imported_sequence(sequence, tracking, layout)
                            save_sequence(imported, draw_folder / path.name)
    accuracy = {
        key: {name: _mean(values) for name, values in by_object.items()}
        for key, by_object in rows.items()
    }
    payload: dict[str, Any] = {
        "config": dataclasses.asdict(config),
        "accuracy": accuracy,
        "native": {name: _mean(values) for name, values in native.items()},
    }
    if config.refine:
        table = Table2Config(objects=config.objects, workers=config.workers)

        def hoic_column(result: dict[str, Any]) -> dict[str, dict[str, float]]:
            return {name: entry["columns"]["hoic"] for name, entry in result["objects"].items()}

        draws = [
            hoic_column(run_table2(table, out / "table2_imported" / folder.name, data=folder))
            for folder in refine_folders
        ]
        payload["table2"] = {
            "native": hoic_column(run_table2(table, out / "table2_native", data=native_folder)),
            "imported": {name: _mean([draw[name] for draw in draws]) for name in config.objects},
        }
        payload["table2_imported_draws"] = draws
        payload["within_10_percent"] = _within(payload["table2"])
    write_json_atomic(out / "results.json", payload)
    write_text_atomic(out / "keypoints.md", keypoints_markdown(payload))
    return payload


def _mean(rows: list[dict[str, float]]) -> dict[str, float]:
    return {key: float(np.mean([row[key] for row in rows])) for key in rows[0]}


def _within(table2: dict[str, dict[str, dict[str, float]]]) -> dict[str, dict[str, bool]]:
    """Per object and metric: whether the imports' refinement is at most 10 % worse than the
    native input's (in the metric's direction; the resets at most 10 % or 1 per sequence
    more)."""
    out: dict[str, dict[str, bool]] = {}
    for name, native in table2["native"].items():
        imported = table2["imported"][name]
        checks = {}
        for key in (*COMPARED, "resets"):
            a, b = imported.get(key, math.nan), native.get(key, math.nan)
            higher = is_metric(key) and metric(key).higher_is_better
            worse = b - a if higher else a - b
            slack = max(0.1 * abs(b), 1.0 if key == "resets" else 0.0)
            checks[key] = bool(math.isfinite(a) and math.isfinite(b) and worse <= slack)
        out[name] = checks
    return out


def keypoints_markdown(payload: dict[str, Any]) -> str:
    """The report: accuracy per layout and noise level, then the refined Table 2 side by side."""
    config = payload["config"]
    objects = config["objects"]
    lines = [
        "# Keypoint import",
        "",
        f"Ground-truth hands as keypoints with noise σ per coordinate and {config['drop']:.0%} "
        "of the points dropped, imported onto hoic's hand; errors against the truth, mean over "
        "each object's sequences: finger angles (°) / fingertips (mm) / palm position (mm).",
        "",
        "| layout, σ (mm) | " + " | ".join(objects) + " | fit residual (mm) |",
        "|---|" + "---:|" * (len(objects) + 1),
    ]

    def cells(by_object: dict[str, dict[str, float]]) -> str:
        return " | ".join(
            f"{v['joint_err_deg']:.2f} / {v['tip_err_mm']:.2f} / {v['root_err_mm']:.2f}"
            for v in (by_object[name] for name in objects)
        )

    lines.append(f"| native input (the benchmark tracker) | {cells(payload['native'])} | |")
    for key, by_object in payload["accuracy"].items():
        residual = np.mean([by_object[name]["fit_residual_mm"] for name in objects])
        lines.append(f"| {key} | {cells(by_object)} | {residual:.2f} |")
    if "table2" in payload:
        draws = payload["table2_imported_draws"]
        lines += [
            "",
            f"## Refined: {config['refine_layout']} at σ = {config['refine_sigma_mm']:g} mm "
            "against the native input",
            "",
            f"Imported: the mean of {len(draws)} noise draws, their range in brackets.",
            "",
            "| object | "
            + " | ".join(f"{k} native / imported" for k in (*COMPARED, "resets"))
            + " |",
            "|---|" + "---:|" * (len(COMPARED) + 1),
        ]
        for name in objects:
            a, b = payload["table2"]["native"][name], payload["table2"]["imported"][name]

            def spread(key: str, name: str = name) -> str:
                values = [draw[name].get(key, math.nan) for draw in draws]
                return f" [{min(values):.3g}–{max(values):.3g}]" if len(values) > 1 else ""

            cells = [
                f"{a.get(k, math.nan):.3g} / {b.get(k, math.nan):.3g}{spread(k)}"
                + ("" if payload["within_10_percent"][name][k] else " ✗")
                for k in (*COMPARED, "resets")
            ]
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
        lines += ["", "✗: more than 10 % worse (resets: more than 10 % and 1 per sequence more)."]
    return "\n".join(lines) + "\n"
