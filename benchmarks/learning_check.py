"""Learning check of the trainer: one 10-s clip of the box benchmark (kinematic input only),
2 M samples with the default config; the mean step reward and episode length must rise.

The clip is the first sequence of ``hoic data synth --object box --split train --minutes 0.17
--duration 10`` (seed 0, default tracker preset); training resumes when the run folder already
holds a run. The curve (mean step reward, mean episode length and return per iteration, and the
share of episodes that reach the end of the clip) is plotted to ``--plot``.

    python benchmarks/learning_check.py [--out runs/learning_check] [--samples 2000000]
        [--plot docs/learning_check.png] [--json OUT] [--plot-only] [--seed 1]
        [--precision auto|float32|bfloat16] [--epochs N] [--minibatches N] [--portable]
    python benchmarks/learning_check.py --compare RUN... --plot OUT.png [--json OUT]

``--portable`` runs on the portable path (`portable.PORTABLE_ENV`: no AMX, no AVX-512).
``--compare`` plots the curves of finished runs against wall-clock minutes of the training
loop and samples, and reports each run's values at the wall time of the shortest run.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from hoic.benchmark.splits import plan_for_minutes, write_split
from hoic.io_utils import write_json_atomic
from hoic.train import Precision, TrainConfig
from hoic.train.checkpoint import latest_checkpoint
from hoic.train.trainer import train
from portable import is_portable, run_portable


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


def _at_wall(rows: list[dict[str, float]], wall_s: float, key: str) -> float:
    """The mean of `key` over the iterations that end within the last 10 % of `wall_s`."""
    window = [r[key] for r in rows if 0.9 * wall_s <= r["wall_s"] <= wall_s]
    return sum(window) / len(window)


def compare(runs: list[Path], path: Path) -> dict[str, dict[str, float]]:
    """Plots runs against wall time and samples; returns each run's values at the shortest
    run's wall time (mean over its last 10 %) and at its end."""
    curves = {str(run): _rows(run) for run in runs}
    wall = min(rows[-1]["wall_s"] for rows in curves.values())
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), constrained_layout=True)
    summary = {}
    for name, rows in curves.items():
        for column, x_key, scale in ((0, "wall_s", 60.0), (1, "samples", 1e6)):
            x = [r[x_key] / scale for r in rows]
            axes[0, column].plot(x, [r["reward"] for r in rows], label=Path(name).name)
            axes[1, column].plot(x, [r["episode_length"] for r in rows], label=Path(name).name)
        summary[name] = {
            "wall_s": rows[-1]["wall_s"],
            "samples": rows[-1]["samples"],
            "reward_at_equal_wall": _at_wall(rows, wall, "reward"),
            "episode_length_at_equal_wall": _at_wall(rows, wall, "episode_length"),
            "reward_end": rows[-1]["reward"],
            "episode_length_end": rows[-1]["episode_length"],
        }
    for column, label in ((0, "training loop (min)"), (1, "samples (M)")):
        axes[1, column].set_xlabel(label)
        axes[0, column].set_ylabel("mean step reward")
        axes[1, column].set_ylabel("mean episode length (steps)")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(f"PPO on one 10-s box clip; values compared at {wall / 60:.1f} min")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("runs/learning_check"))
    parser.add_argument("--samples", type=int, default=2_000_000)
    parser.add_argument("--plot", type=Path, default=Path("docs/learning_check.png"))
    parser.add_argument("--json", type=Path, help="write the summary here")
    parser.add_argument("--plot-only", action="store_true", help="plot an existing run")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--precision", choices=[p.value for p in Precision], default="auto")
    parser.add_argument("--epochs", type=int, help="PPO epochs (default: the config's)")
    parser.add_argument("--minibatches", type=int, help="PPO minibatches per epoch")
    parser.add_argument("--portable", action="store_true", help="no AMX, no AVX-512")
    parser.add_argument("--compare", type=Path, nargs="+", help="plot these finished runs")
    args = parser.parse_args()
    if args.compare:
        summary = compare(args.compare, args.plot)
        for name, values in summary.items():
            print(
                f"{name}: at equal wall time step reward {values['reward_at_equal_wall']:.3f}, "
                f"episode length {values['episode_length_at_equal_wall']:.1f}; at its end "
                f"({values['samples']:,.0f} samples, {values['wall_s'] / 60:.1f} min) "
                f"{values['reward_end']:.3f}, {values['episode_length_end']:.1f}"
            )
        if args.json:
            write_json_atomic(args.json, summary, indent=2)
        return
    if args.portable:
        run_portable()
    if not args.plot_only:
        data = _clip(args.out.parent / f"{args.out.name}_data")
        ppo = TrainConfig().ppo
        ppo = dataclasses.replace(
            ppo,
            precision=Precision(args.precision),
            epochs=args.epochs or ppo.epochs,
            minibatches=args.minibatches or ppo.minibatches,
        )
        # the documented curve predates the compensation decay; keep it comparable
        config = dataclasses.replace(
            TrainConfig(),
            samples=args.samples,
            seed=args.seed,
            ppo=ppo,
            compensation_decay=None,
        )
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
        "portable": is_portable(),
    }
    print(
        f"{summary['samples']:,} samples in {last['wall_s'] / 60:.1f} min: step reward "
        f"{first['reward']:.3f} -> {last['reward']:.3f}, episode length "
        f"{first['episode_length']:.1f} -> {last['episode_length']:.1f} steps; plot {args.plot}"
    )
    if args.json:
        write_json_atomic(args.json, summary, indent=2)


if __name__ == "__main__":
    main()
