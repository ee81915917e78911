"""Draws the pictures of docs/benchmark.md from the bundled test set.

    MUJOCO_GL=egl python scripts/docs_figures.py [--out docs]

- trajectories.png: `hoic data plot` of a bundled banana test sequence;
- penetration.png: a frame of that sequence where the tracker pushes fingers 2–5 mm into the
  object, rendered close up from the index side with the object half transparent, for the ground
  truth (left) and the tracker's output (right).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from hoic.config import HandConfig, SceneConfig
from hoic.data import load_sequence
from hoic.data.bundled import bundled_sequences
from hoic.data.sequence import POSE_FIELDS
from hoic.evaluate.plots import plot_trajectories
from hoic.physics.audit import audit_sequence
from hoic.render.offscreen import SceneRenderer, orbit_camera, save_png
from hoic.rotations import quat_to_matrix
from hoic.scene import HandObjectState, build_scene, set_state


def _frame(poses: dict[str, np.ndarray], t: int) -> HandObjectState:
    return HandObjectState(
        poses["hand_root_pos"][t],
        poses["hand_root_quat"][t],
        poses["hand_joints"][t],
        poses["obj_pos"][t],
        poses["obj_quat"][t],
    )


def _side_camera(truth: dict[str, np.ndarray], t: int, target: np.ndarray) -> object:
    """A camera on the index side of the ground-truth palm, looking across it (and 20° down)
    at the object."""
    forward = quat_to_matrix(truth["hand_root_quat"][t])[:, 0]  # palm +x: index → little
    azimuth = float(np.degrees(np.arctan2(forward[1], forward[0])))
    return orbit_camera(target, 0.22, azimuth, -20.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs"))
    args = parser.parse_args()
    path = bundled_sequences("banana")[0]
    sequence = load_sequence(path)
    print(f"wrote {plot_trajectories(sequence, args.out / 'trajectories.png')}")

    audit = audit_sequence(sequence)
    depth = audit.input.penetration_mm
    typical = sequence.valid_mask & (depth > 2.0) & (depth < 5.0) & (audit.gt.penetration_mm < 0.5)
    t = int(np.argmax(np.where(typical, depth, 0.0)))
    print(
        f"deepest frame {t}: {audit.input.penetration_mm[t]:.1f} mm (input), "
        f"{audit.gt.penetration_mm[t]:.1f} mm (ground truth)"
    )
    poses = {name: np.asarray(getattr(sequence, name)) for name in POSE_FIELDS}
    panels = []
    for label, pose, scale in (
        ("ground truth", sequence.gt, sequence.gt_hand_scale),
        ("tracker output", poses, sequence.hand_scale),
    ):
        scene = build_scene(sequence.object, SceneConfig(hand=HandConfig(scale=scale)))
        scene.model.geom_rgba[scene.index.object_visual_geom, 3] = 0.45
        set_state(scene, _frame(pose, t))
        target = scene.data.xipos[scene.index.object_body]
        camera = _side_camera(sequence.gt, t, target)
        with SceneRenderer(scene) as renderer:
            image = Image.fromarray(renderer.render(camera))
        ImageDraw.Draw(image).text((12, 10), f"{label}, frame {t}", fill=(0, 0, 0))
        panels.append(image)
    combined = Image.new("RGB", (sum(p.width for p in panels), panels[0].height))
    for k, panel in enumerate(panels):
        combined.paste(panel, (k * panel.width, 0))
    print(f"wrote {save_png(np.asarray(combined), args.out / 'penetration.png')}")


if __name__ == "__main__":
    main()
