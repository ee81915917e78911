"""Exports the trained policies into the package's data and writes their model card.

    python scripts/bundle_policies.py --runs RUNS --benchmark BENCH [--table2 T2/results.json]

RUNS holds one `hoic train` run folder per object (RUNS/box, RUNS/bottle, RUNS/banana), trained on
the splits of the benchmark folder BENCH (its ``index.json`` describes them). The policies go to
``src/hoic/policy/bundled/OBJECT.{safetensors,json}`` (each at most 10 MB) and the model card to
``src/hoic/policy/bundled/MODEL_CARD.md``, with the figures of `hoic experiment table2` when its
``results.json`` is given.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
from pathlib import Path
from typing import Any

from hoic.io_utils import write_text_atomic
from hoic.policy import Policy, export_policy

BUNDLED = Path(__file__).resolve().parents[1] / "src" / "hoic" / "policy" / "bundled"
MAX_BYTES = 10 * 1024 * 1024
OBJECTS = ("box", "bottle", "banana")
CARD_METRICS = (
    ("phys_ratio", "Phys. ratio (%) ↑", "{:.1f}"),
    ("penetration_mm", "Penetration (mm) ↓", "{:.2f}"),
    ("hand_accel", "Hand acceleration (m/s²) ↓", "{:.2f}"),
    ("object_accel", "Object acceleration (m/s²) ↓", "{:.2f}"),
    ("tip_err_mm", "Fingertip error (mm) ↓", "{:.2f}"),
    ("obj_iou", "Object IoU ↑", "{:.3f}"),
    ("ape_px", "APE (px) ↓", "{:.2f}"),
    ("contact_support", "Contact support ↑", "{:.3f}"),
    ("comp_share", "Compensation share ↓", "{:.3f}"),
)


def _cpu() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            model = next((line.split(":", 1)[1].strip() for line in f if "model name" in line), "")
    except OSError:
        model = platform.processor()
    return f"{os.cpu_count()} × {model or platform.machine()} (CPU only)"


def _split(benchmark: Path, object_name: str) -> dict[str, Any]:
    index = json.loads((benchmark / "index.json").read_text(encoding="utf-8"))
    for split in index["splits"]:
        if split["object"] == object_name and split["split"] == "train":
            return {**split, "fps": index["settings"]["generator"]["fps"]}
    raise SystemExit(f"{benchmark}/index.json has no train split of {object_name!r}")


def _format(value: float | None, spec: str) -> str:
    return "—" if value is None else spec.format(value)


def _training_rows(policies: dict[str, Policy], benchmark: Path) -> list[str]:
    rows = [
        "| object | training data | samples | iterations | trained as | wall time (h) | commit |",
        "|:---|:---|---:|---:|:---|---:|:---|",
    ]
    for name, policy in policies.items():
        split = _split(benchmark, name)
        minutes = split["frames"] / split["fps"] / 60
        training = policy.meta["training"]
        rows.append(
            f"| {name} | {split['sequences']} train sequences, {minutes:.0f} min "
            f"| {training['samples']:,} | {training['iterations']} | {_history(policy)} "
            f"| {training['wall_s'] / 3600:.2f} | {(training.get('git_commit') or '—')[:10]} |"
        )
    return rows


def _history(policy: Policy) -> str:
    """How the run got its samples. Each run's reward curriculum is compressed into its first
    budget, so a run with more iterations than the curriculum's horizon was trained further
    with ``hoic train --resume --samples N`` (which keeps the compensation decay's iterations)."""
    training = policy.meta["training"]
    horizon = policy.env_config.curriculum.horizon
    if training["iterations"] <= horizon:
        return "one run"
    first = training["samples"] * horizon // training["iterations"]
    return f"{first:,} samples, then `--resume --samples {training['samples']}`"


def _test_set(table2: dict[str, Any]) -> str:
    counts = sorted({len(result["sequences"]) for result in table2["objects"].values()})
    return f"{'/'.join(map(str, counts))} test sequences of each object"


def _figure_rows(table2: dict[str, Any]) -> list[str]:
    objects = table2["objects"]
    header = ["| metric |"]
    rule = ["|:---|"]
    for name in objects:
        header.append(f" {name} input | {name} hoic |")
        rule.append("---:|---:|")
    rows = ["".join(header), "".join(rule)]
    for key, label, spec in CARD_METRICS:
        cells = [f"| {label} |"]
        for result in objects.values():
            columns = result["columns"]
            cells.append(
                f" {_format(columns['input'].get(key), spec)} "
                f"| {_format(columns['hoic'].get(key), spec)} |"
            )
        rows.append("".join(cells))
    cells = ["| resets to the input per sequence |"]
    for result in objects.values():
        cells.append(f" 0 | {result['columns']['hoic'].get('resets', math.nan):.1f} |")
    rows.append("".join(cells))
    return rows


def model_card(policies: dict[str, Policy], benchmark: Path, table2: dict[str, Any] | None) -> str:
    """The model card of the bundled policies (Markdown)."""
    env = next(iter(policies.values())).env_config

    def schedule(name: str) -> str:  # one value per object
        return ", ".join(
            f"{getattr(p.env_config.curriculum, name)} ({o})" for o, p in policies.items()
        )

    meta = next(iter(policies.values())).meta
    lines = [
        "# Bundled policies: model card",
        "",
        "One imitation policy per object, trained with `hoic train` (PPO) in MuJoCo to drive the "
        "26-DoF capsule hand (PD targets) and a compensation wrench on the object so that the "
        "simulation follows a kinematic hand–object tracking sequence. `hoic refine`, "
        "`hoic demo` and `hoic experiment table2` use them.",
        "",
        "**Inputs:** `hoic.sequence/1` tracking of the named object at 30 fps. **Output:** the "
        "simulated motion. Each policy is trained for one object mesh; other objects need a "
        "policy of their own. Training never saw ground truth.",
        "",
        "## Training",
        "",
        f"Machine: {_cpu()}. Data: the default synthetic benchmark (`hoic data benchmark`, "
        "seed 0) as the commit in the table wrote it, its train split of each object (60-s "
        "sequences of several tracked hand sizes, the tracker's noise and biases; no ground "
        "truth is read).",
        "",
        *_training_rows(policies, benchmark),
        "",
        "Configuration (the `TrainConfig` defaults unless named; the full env configuration is "
        "in each `OBJECT.json`):",
        "",
        f"- physics reward: `{env.physics.model.name.lower()}` contact model, "
        f"`{env.physics.bound.name.lower()}` bound, reward form `{env.reward.form.name.lower()}`;",
        f"- compensation: on, scale {env.action.force_scale} N and {env.action.torque_scale} N·m "
        f"per unit, decaying linearly to {env.curriculum.compensation_floor:g} between "
        f"iterations {schedule('compensation_start')} and {schedule('compensation_end')};",
        "- reward curriculum: the authors' schedule compressed into each run (horizon "
        f"{schedule('horizon')} iterations);",
        f"- policy: MLP {meta['hidden']}, log σ {meta['log_std']}, {env.future_frames} future "
        f"frames observed, {env.policy_frequency:g} Hz, {env.substeps} substeps.",
        "",
    ]
    if table2 is not None:
        lines += [
            "## Figures",
            "",
            f"`hoic experiment table2`: {_test_set(table2)}, refined vs the kinematic input, "
            "against ground truth (mean over the sequences).",
            "",
            *_figure_rows(table2),
            "",
        ]
    lines += [
        "## Reproduce",
        "",
        "```",
        "hoic data benchmark --out BENCH",
        "hoic train --object box --data BENCH/box/train --out RUN --config CONFIG.json",
        "hoic policy export RUN --out box",
        "hoic experiment table2 --data BENCH --out DIR",
        "```",
        "",
        "`CONFIG.json` sets `envs_per_worker` to 10 (20 hand sizes in the split), the samples, "
        "and the compressed reward curriculum (`env.curriculum.horizon`, `phys_rate`, "
        '`hand_rate`) given in each policy\'s JSON. A policy trained further ("trained as" '
        "above) continues that run with `hoic train --resume --samples N --out RUN ...`.",
        "",
    ]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=Path, required=True, help="folder of RUNS/OBJECT runs")
    parser.add_argument("--benchmark", type=Path, required=True, help="the benchmark folder")
    parser.add_argument("--table2", type=Path, help="results.json of hoic experiment table2")
    parser.add_argument("--objects", default=",".join(OBJECTS), help="comma-separated objects")
    parser.add_argument("--skip-export", action="store_true", help="only rewrite the card")
    args = parser.parse_args()
    policies = {}
    for name in args.objects.split(","):
        if not args.skip_export:
            tensors, _ = export_policy(args.runs / name, BUNDLED / name)
            size = tensors.stat().st_size
            if size > MAX_BYTES:
                raise SystemExit(f"{tensors}: {size / 2**20:.1f} MB > 10 MB; use a smaller network")
        policies[name] = Policy.load(BUNDLED / name)
    table2 = None
    if args.table2 is not None:
        table2 = json.loads(args.table2.read_text(encoding="utf-8"))
    write_text_atomic(BUNDLED / "MODEL_CARD.md", model_card(policies, args.benchmark, table2))
    print(f"wrote {', '.join(policies)} and MODEL_CARD.md into {BUNDLED}")


if __name__ == "__main__":
    main()
