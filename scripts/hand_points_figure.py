"""Draws hoic's hand points with their MediaPipe (21) and OpenXR (26) indices: docs/hand_points.png.

python scripts/hand_points_figure.py [--out docs/hand_points.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from hoic import constants as C
from hoic.io_utils import atomic_path
from hoic.retarget.ik import ik_model, point_offsets
from hoic.retarget.layouts import MEDIAPIPE21, OPENXR26

_LABEL_OFFSETS = {  # points (pt) for the crowded labels at the palm's base
    "thumb_cmc": (-70, -14),
    "index_metacarpal": (-86, 8),
    "middle_metacarpal": (-30, 26),
    "ring_metacarpal": (10, 22),
    "little_metacarpal": (26, 4),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/hand_points.png"))
    args = parser.parse_args()
    points = dict(
        zip(C.HAND_POINTS, 1e3 * point_offsets(ik_model(1.0), C.HAND_POINTS), strict=True)
    )
    figure, axes = plt.subplots(figsize=(7.5, 9.0))
    for finger in C.FINGERS:
        base = "wrist" if finger == "thumb" else f"{finger}_metacarpal"
        chain = [base, *(p for p in C.HAND_POINTS if p.startswith(f"{finger}_") and p != base)]
        xy = [points[p][:2] for p in ["wrist", *chain] if p in points]
        axes.plot([p[0] for p in xy], [p[1] for p in xy], color="0.6", lw=6, alpha=0.5, zorder=1)
    for name, (x, y, _) in points.items():
        mediapipe = MEDIAPIPE21.index(name)
        openxr = OPENXR26.index(name)
        tags = [f"MP {mediapipe}" if mediapipe is not None else "", f"XR {openxr}"]
        axes.scatter([x], [y], s=30, color="C3", zorder=2)
        label = f"{name}\n{' · '.join(t for t in tags if t)}"
        offset = _LABEL_OFFSETS.get(name, (6, -4))
        arrow = {"arrowstyle": "-", "lw": 0.5, "color": "0.4"} if name in _LABEL_OFFSETS else None
        axes.annotate(
            label, (x, y), xytext=offset, textcoords="offset points", fontsize=6.5,
            arrowprops=arrow,
        )  # fmt: skip
    axes.set_aspect("equal")
    axes.set_xlabel("palm x (mm): index side → little finger side")
    axes.set_ylabel("palm y (mm): towards the fingers")
    axes.set_title("hoic's hand points at the zero pose, seen from the back of the right hand")
    figure.tight_layout()
    with atomic_path(args.out) as tmp:
        figure.savefig(tmp, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
