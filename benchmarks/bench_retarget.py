"""Retargeting speed: keypoints → hoic's hand by inverse kinematics, frames per second on one core.

The keypoints are those of the first bundled box test sequence's ground truth (its first
`--frames` frames) in each built-in layout, with Gaussian noise (σ per coordinate) and 5 % of
the points dropped; each layout is fitted frame by frame with warm starts (`HandFitter`), as
`hoic data import` does, after the hand size is known. Side by side, the same fit with mink's
own `FrameTask` per keypoint (position only) instead of hoic's `KeypointTask`: the baseline that
`KeypointTask` replaces. Noisy keypoints are then fitted as the import fits them after smoothing:
the palm's orientation smoothed and the fingers refitted (`hoic.retarget.palm`); ``frames_per_s``
counts both passes, ``first_pass_frames_per_s`` the first alone (the one compared with
`FrameTask`). The headline ``frames_per_s`` is the 21-keypoint layout at σ = 5 mm.

    python benchmarks/bench_retarget.py [--frames 600] [--sigma-mm 5] [--json OUT]
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core: small matrices gain nothing from more
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import time

import mink
import numpy as np

from hoic.data import load_sequence
from hoic.data.bundled import bundled_sequences
from hoic.evaluate.metrics import ground_truth_of
from hoic.io_utils import write_json_atomic
from hoic.retarget.ik import HandFitter
from hoic.retarget.importer import ImportConfig
from hoic.retarget.layouts import MEDIAPIPE21, OPENXR26, TIPS6, KeypointLayout
from hoic.retarget.palm import steady_palm_fits
from hoic.retarget.points import hand_keypoints


class _FrameTaskFitter(HandFitter):
    """`HandFitter` with one mink `FrameTask` per keypoint (position only): the baseline."""

    def __init__(self, layout: KeypointLayout, hand_scale: float) -> None:
        super().__init__(layout, hand_scale)
        self._frames = [
            mink.FrameTask(site, "site", position_cost=1.0, orientation_cost=0.0)
            for site in layout.sites
        ]

    def _keypoint_tasks(self, present: np.ndarray) -> list[mink.Task]:
        for task, point, seen in zip(self._frames, self._targets, present, strict=True):
            task.set_position_cost(1.0 if seen else 0.0)
            task.set_target(mink.SE3.from_translation(point))
        return list(self._frames)


def _keypoints(layout: KeypointLayout, frames: int, sigma: float) -> tuple[np.ndarray, float]:
    truth = ground_truth_of(load_sequence(bundled_sequences("box")[0])).slice_frames(0, frames)
    points = hand_keypoints(
        layout, truth.hand_scale, truth.hand_root_pos, truth.hand_root_quat, truth.hand_joints
    )
    rng = np.random.default_rng(0)
    points = points + rng.normal(0.0, sigma, points.shape)
    points[rng.random(points.shape[:2]) < 0.05] = np.nan
    return points, truth.hand_scale


def _rates(
    fitter: HandFitter, points: np.ndarray, scale: float, steady: bool
) -> tuple[float, float]:
    """Frames per second of the first pass, and of both passes where `steady` (else the
    first's again); `scale` is the hand's size the fitter was made for."""
    fits = [fitter.fit(points[0])]  # the start, then warm frames only
    tic = time.perf_counter()
    fits += [fitter.fit(frame) for frame in points[1:]]
    first = time.perf_counter() - tic
    if not steady:
        return (len(points) - 1) / first, (len(points) - 1) / first
    tic = time.perf_counter()
    window = ImportConfig().palm_window
    steady_palm_fits(points, None, fits, fitter.layout, scale, window, fitter.config)
    both = first + (time.perf_counter() - tic) * (len(points) - 1) / len(points)
    return (len(points) - 1) / first, (len(points) - 1) / both


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=600)
    parser.add_argument("--sigma-mm", type=float, default=5.0)
    parser.add_argument("--json", help="write the results here")
    args = parser.parse_args()
    sigma = args.sigma_mm / 1000.0
    results: dict[str, dict[str, float]] = {}
    print(
        f"{'layout':<12} {'σ (mm)':>7} {'frames/s':>9} {'first pass':>11} "
        f"{'FrameTask first pass':>21} {'ratio':>6}"
    )
    for layout in (MEDIAPIPE21, OPENXR26, TIPS6):
        for noise in sorted({0.0, sigma}):
            points, scale = _keypoints(layout, args.frames, noise)
            first, ours = _rates(HandFitter(layout, scale), points, scale, noise > 0)
            baseline, _ = _rates(_FrameTaskFitter(layout, scale), points, scale, False)
            key = f"{layout.name}_sigma{1000 * noise:g}mm"
            results[key] = {
                "frames_per_s": ours,
                "first_pass_frames_per_s": first,
                "frame_task_frames_per_s": baseline,
            }
            print(
                f"{layout.name:<12} {1000 * noise:>7.1f} {ours:>9.0f} {first:>11.0f} "
                f"{baseline:>21.0f} {first / baseline:>6.2f}"
            )
    headline = results[f"mediapipe21_sigma{args.sigma_mm:g}mm"]["frames_per_s"]
    print(f"frames_per_s (21 keypoints, σ = {args.sigma_mm:g} mm): {headline:.0f}")
    if args.json:
        document = {"frames_per_s": headline, "frames": args.frames, "layouts": results}
        write_json_atomic(args.json, document, indent=1)


if __name__ == "__main__":
    main()
