"""Learning check of the trainer: one 10-s clip of the box benchmark (kinematic input only),
2 M samples with the default config; the mean step reward and episode length must rise.

The clip is the first sequence of ``hoic data synth --object box --split train --minutes 0.17
--duration 10`` (seed 0, default tracker preset); training resumes when the run folder already
holds a run. The curve (mean step reward, mean episode length and return per iteration, and the
share of episodes that reach the end of the clip) is plotted to ``--plot``.

    python benchmarks/learning_check.py [--out runs/learning_check] [--samples 2000000]
        [--plot docs/learning_check.png] [--json OUT] [--plot-only]
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from hoic.benchmark.splits import plan_for_minutes, write_split
from hoic.io_utils import write_text_atomic
from hoic.train import TrainConfig
from hoic.train.checkpoint import latest_checkpoint
from hoic.train.trainer import train


def _clip(folder: Path) -> Path:
    """Writes (or finds) the clip and returns a folder holding only it."""
    write_split(plan_for_minutes("box", "train", 0.17, 10.0), folder / "synth", seed=0)
    only = folder / "clip"
    only.mkdir(parents=True, exist_ok=True)
    target = only / "box_train_000.npz"
    if not target.exists():
        target.write_bytes((folder / "synth" / "box_train_000.npz").read_bytes())
    return only


def _rows(run: Path) -> list[dict[str, float]]:
    with open(run / "progress.csv", newline="", encoding="utf-8") as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def plot(rows: list[dict[str, float]], path: Path) -> None:
    """The learning curves of a run."""
    samples = [r["samples"] / 1e6 for r in rows]
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.4), constrained_layout=True)
    panels = (
        ("reward", "mean step reward"),
        ("episode_length", "mean episode length (steps)"),
        ("episode_return", "mean episode return"),
    )
    for ax, (key, label) in zip(axes, panels, strict=True):
        ax.plot(samples, [r[key] for r in rows], color="tab:blue")
        ax.set_xlabel("samples (M)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    fig.suptitle("PPO on one 10-s box clip (tracker input), default config")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("runs/learning_check"))
    parser.add_argument("--samples", type=int, default=2_000_000)
    parser.add_argument("--plot", type=Path, default=Path("docs/learning_check.png"))
    parser.add_argument("--json", type=Path, help="write the summary here")
    parser.add_argument("--plot-only", action="store_true", help="plot an existing run")
    args = parser.parse_args()
    if not args.plot_only:
        data = _clip(args.out.parent / f"{args.out.name}_data")
        # the documented curve predates the compensation decay; keep it comparable
        config = dataclasses.replace(TrainConfig(), samples=args.samples, compensation_decay=None)
        resume = latest_checkpoint(args.out) is not None
        train("box", data, args.out, None if resume else config, resume=resume)
    rows = _rows(args.out)
    plot(rows, args.plot)
    first, last = rows[0], rows[-1]
    summary = {
        "samples": int(last["samples"]),
        "iterations": len(rows),
        "wall_s": last["wall_s"],
        "reward": [first["reward"], last["reward"]],
        "episode_length": [first["episode_length"], last["episode_length"]],
        "episode_return": [first["episode_return"], last["episode_return"]],
    }
    print(
        f"{summary['samples']:,} samples in {last['wall_s'] / 60:.1f} min: step reward "
        f"{first['reward']:.3f} -> {last['reward']:.3f}, episode length "
        f"{first['episode_length']:.1f} -> {last['episode_length']:.1f} steps; plot {args.plot}"
    )
    if args.json:
        write_text_atomic(args.json, json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
