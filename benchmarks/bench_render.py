"""Speed of comparison videos: frames per second of `hoic.render.video.render_comparison`.

Renders the first frames of a bundled test sequence into an H.264 mp4, end to end (scene
building, rendering, labels and encoding included), as one panel (the input) and as two panels
side by side (the input and its ground truth). Each is run `--repeats` times, alternating, and
the fastest run is reported (this filters out preemption on a shared machine).

    MUJOCO_GL=egl python benchmarks/bench_render.py [--frames 300] [--width 640 --height 480]
        [--repeats 2] [--json OUT]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import tempfile
import time
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300, help="frames per video")
    parser.add_argument("--width", type=int, default=640, help="panel width (px)")
    parser.add_argument("--height", type=int, default=480, help="panel height (px)")
    parser.add_argument("--repeats", type=int, default=2, help="runs of each video")
    parser.add_argument("--json", help="also write the results to this JSON file")
    args = parser.parse_args()

    os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is first imported
    from hoic.data import load_sequence
    from hoic.data.bundled import bundled_sequences
    from hoic.data.sequence import POSE_FIELDS
    from hoic.render.video import RenderConfig, render_comparison

    path = bundled_sequences("box")[0]
    sequence = load_sequence(path)
    truth = dataclasses.replace(sequence, **{name: sequence.gt[name] for name in POSE_FIELDS})
    config = RenderConfig(width=args.width, height=args.height)
    frames = (0, min(args.frames, sequence.num_frames))
    count = frames[1] - frames[0]
    cases = {"fps_single": [sequence], "fps_side_by_side": [sequence, truth]}
    best = dict.fromkeys(cases, 0.0)
    with tempfile.TemporaryDirectory() as folder:
        for _ in range(args.repeats):
            for name, sequences in cases.items():
                tic = time.perf_counter()
                render_comparison(sequences, Path(folder) / f"{name}.mp4", None, frames, config)
                best[name] = max(best[name], count / (time.perf_counter() - tic))
    print(f"{path.name}, {count} frames, panels of {args.width} × {args.height} px")
    print(f"one panel:          {best['fps_single']:6.1f} frames/s")
    print(f"two side by side:   {best['fps_side_by_side']:6.1f} frames/s")
    if args.json:
        result = {**best, "width": args.width, "height": args.height}
        with open(args.json, "w", encoding="utf-8") as file:
            json.dump(result, file, indent=2)


if __name__ == "__main__":
    main()
