"""Where imported hands touch the object, against the benchmark tracker's and the truth.

For each sequence of a benchmark split, the ground truth's hand is rendered as MediaPipe's 21
keypoints with noise σ per coordinate and 5 % of the points dropped, as `hoic experiment
keypoints` does, and imported with each palm window given. Each motion (the truth, the native
input, the imports) is smoothed as the object's policy smooths its reference; reported per
object, mean over the sequences: the hand-size error (%), the palm's orientation error and its
jitter (°; the jitter is the RMS of the error less its 31-frame Savitzky–Golay smoothing), the
fingertip error (mm), the finger angles' mean signed and mean absolute error (°), and per finger
the signed distance of its phalanges to the object (mm, negative inside) over the frames where
the truth's phalanx is within 2 mm of it: the mean, and the spread (standard deviation) of its
difference from the truth's.

    python scripts/keypoint_contacts.py --data BENCHMARK [--split val] [--palm-windows 1,21]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import mujoco
import numpy as np

from hoic import constants as C
from hoic.config import HandConfig, SceneConfig
from hoic.data import load_sequence
from hoic.data.sequence import POSE_FIELDS, Sequence
from hoic.data.smoothing import smooth_values
from hoic.envs.reference import smooth_pose_tracks
from hoic.evaluate.metrics import fingertip_positions, ground_truth_of
from hoic.experiments.keypoints import synthetic_tracking
from hoic.experiments.table2 import sequences_of
from hoic.io_utils import write_text_atomic
from hoic.policy import Policy
from hoic.policy.bundled_policies import object_policy
from hoic.retarget.importer import ImportConfig, import_tracking
from hoic.retarget.layouts import MEDIAPIPE21
from hoic.rotations import quat_conjugate, quat_multiply, quat_to_rotvec
from hoic.scene.build import build_scene
from hoic.scene.state import motion_qpos

CONTACT = 0.002
"""A truth phalanx this close to the object (m) counts as touching it."""
FAR = 0.03
"""Distances are computed up to this (m)."""


def as_policy_sees_it(sequence: Sequence, policy: Policy) -> Sequence:
    """The sequence's pose tracks smoothed as the policy smooths its reference."""
    env = policy.env_config
    window = env.smoothing_window
    windows = (window, window, env.finger_smoothing_window or window, window, window)
    poses = [getattr(sequence, name) for name in POSE_FIELDS]
    smooth = smooth_pose_tracks(poses, windows, env.smoothing_order)
    return dataclasses.replace(sequence, **dict(zip(POSE_FIELDS, smooth, strict=True)))


def phalanx_distances(sequence: Sequence) -> np.ndarray:
    """Signed distance (m) of each phalanx capsule to the object per frame, (T, 15) in
    `constants.FINGER_BODIES` order, at most `FAR`."""
    scene = build_scene(sequence.object, SceneConfig(hand=HandConfig(scale=sequence.hand_scale)))
    model, data, index = scene.model, scene.data, scene.index
    hand, obj = motion_qpos(scene, *(getattr(sequence, name) for name in POSE_FIELDS))
    geoms = [model.geom(name).id for name in C.FINGER_BODIES]
    out = np.full((hand.shape[0], len(geoms)), FAR)
    for t in range(hand.shape[0]):
        data.qpos[index.hand_qpos], data.qpos[index.object_qpos] = hand[t], obj[t]
        mujoco.mj_kinematics(model, data)
        for column, geom in enumerate(geoms):
            for other in index.object_geoms:
                distance = mujoco.mj_geomDistance(model, data, geom, other, FAR, None)
                out[t, column] = min(out[t, column], distance)
    return out


def measures(motion: Sequence, truth: Sequence, truth_distance: np.ndarray) -> dict[str, object]:
    """The reported measures of one smoothed motion against the smoothed truth, whose
    `phalanx_distances` are `truth_distance`."""
    seen = motion.valid_mask
    turn = quat_to_rotvec(
        quat_multiply(quat_conjugate(truth.hand_root_quat), motion.hand_root_quat)
    )
    turn = turn[seen]
    jitter = turn - smooth_values(turn, 31, 2)
    tips = [
        fingertip_positions(s.object, {n: getattr(s, n) for n in POSE_FIELDS}, s.hand_scale)
        for s in (motion, truth)
    ]
    angles = np.degrees(motion.hand_joints - truth.hand_joints)[seen]
    distance = phalanx_distances(motion)
    touching = (truth_distance < CONTACT) & seen[:, None]
    fingers = {}
    for f, finger in enumerate(C.FINGERS):
        columns = slice(3 * f, 3 * f + 3)
        mask = touching[:, columns]
        d, d_truth = distance[:, columns][mask], truth_distance[:, columns][mask]
        fingers[finger] = {
            "mean_mm": float(1e3 * d.mean()) if d.size else float("nan"),
            "spread_mm": float(1e3 * np.std(d - d_truth)) if d.size else float("nan"),
        }
    return {
        "hand_scale_err_pct": 100.0 * (motion.hand_scale / truth.hand_scale - 1.0),
        "palm_err_deg": float(np.degrees(np.linalg.norm(turn, axis=1).mean())),
        "palm_jitter_deg": float(np.degrees(np.sqrt((jitter**2).sum(axis=1).mean()))),
        "tip_err_mm": float(1e3 * np.linalg.norm(tips[0] - tips[1], axis=-1)[seen].mean()),
        "angle_bias_deg": float(angles.mean()),
        "angle_err_deg": float(np.abs(angles).mean()),
        "fingers": fingers,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", required=True, help="benchmark folder (hoic data benchmark)")
    parser.add_argument("--split", default="val")
    parser.add_argument("--objects", default=",".join(C.BUILTIN_OBJECTS))
    parser.add_argument("--sigma-mm", type=float, default=5.0)
    parser.add_argument("--palm-windows", default="1,21", help="comma-separated palm windows")
    parser.add_argument("--json", help="write the results here")
    args = parser.parse_args()
    windows = [int(w) for w in args.palm_windows.split(",")]
    results: dict[str, dict[str, list[dict[str, object]]]] = {}
    for name in args.objects.split(","):
        policy = Policy.load(object_policy(name, None))
        for k, path in enumerate(sequences_of(name, Path(args.data), args.split)):
            sequence = load_sequence(path)
            truth = ground_truth_of(sequence)
            seed = 1000 * k + int(10 * args.sigma_mm)
            sigma = args.sigma_mm / 1e3
            tracking = synthetic_tracking(sequence, truth, "mediapipe21", sigma, 0.05, seed)
            smooth_truth = as_policy_sees_it(truth, policy)
            truth_distance = phalanx_distances(smooth_truth)
            motions = {"truth": truth, "native": sequence}
            for window in windows:
                config = ImportConfig(palm_window=window)
                imported = import_tracking(tracking, MEDIAPIPE21, name, config).sequence
                motions[f"imported, palm window {window}"] = imported
            for label, motion in motions.items():
                row = measures(as_policy_sees_it(motion, policy), smooth_truth, truth_distance)
                results.setdefault(name, {}).setdefault(label, []).append(row)
    for name, by_label in results.items():
        print(f"\n{name}")
        for label, rows in by_label.items():
            mean = {key: np.mean([r[key] for r in rows]) for key in rows[0] if key != "fingers"}
            fingers = " ".join(
                f"{finger} {np.nanmean([r['fingers'][finger]['mean_mm'] for r in rows]):+.2f}"
                f"±{np.nanmean([r['fingers'][finger]['spread_mm'] for r in rows]):.2f}"
                for finger in C.FINGERS
            )
            print(
                f"  {label:<24} scale {mean['hand_scale_err_pct']:+.2f} %, palm "
                f"{mean['palm_err_deg']:.2f}° (jitter {mean['palm_jitter_deg']:.2f}°), tips "
                f"{mean['tip_err_mm']:.2f} mm, angles {mean['angle_bias_deg']:+.2f}° bias / "
                f"{mean['angle_err_deg']:.2f}°; contact mm: {fingers}"
            )
    if args.json:
        write_text_atomic(args.json, json.dumps(results, indent=1) + "\n")


if __name__ == "__main__":
    main()
