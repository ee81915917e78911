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
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hoic.envs import EnvConfig
from hoic.io_utils import write_text_atomic
from hoic.policy import Policy
from hoic.train.export import export_policy

BUNDLED = Path(__file__).resolve().parents[1] / "src" / "hoic" / "policy" / "bundled"
MAX_BYTES = 10 * 1024 * 1024
OBJECTS = ("box", "bottle", "banana")
CARD_METRICS = (
    ("phys_ratio", "Phys. ratio (%) ↑", "{:.1f}"),
    ("penetration_mm", "Penetration (mm) ↓", "{:.2f}"),
    ("hand_accel", "Hand acceleration (m/s²) ↓", "{:.2f}"),
    ("object_accel", "Object acceleration (m/s²) ↓", "{:.2f}"),
    ("tip_err_mm", "Fingertip error (mm) ↓", "{:.2f}"),
    ("obj_pos_err_mm", "Object position error (mm) ↓", "{:.2f}"),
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


def _design(env: EnvConfig, schedule: Callable[[str], str], trained_closed: bool) -> list[str]:
    """The env settings that make the policies' design, as Markdown list items."""
    hand, scene, action, reward = env.scene.hand, env.scene, env.action, env.reward
    gains = ", ".join(
        f"{part} {g.kp:g} / {g.kd:g}"
        for part, g in (
            ("root", hand.slide_gains),
            ("wrist", hand.wrist_gains),
            ("fingers", hand.finger_gains),
        )
    )
    contact = hand.contact
    if action.compensation:
        wrench = (
            f"on, scale {action.force_scale} N and {action.torque_scale} N·m per unit, decaying "
            f"linearly to {env.curriculum.compensation_floor:g} between iterations "
            f"{schedule('compensation_start')} and {schedule('compensation_end')}"
        )
    else:
        wrench = "none (26-dimensional action: the fingers alone carry the object)"
    fingers = env.finger_window
    targets = "one frame ahead plus the damping lead" if action.lead_targets else "frame"
    curriculum = env.curriculum
    hand_kernels = (
        f"finger angles {curriculum.k_pose0:g} /rad, hand points {curriculum.k_joint0:g} /m, "
        f"orientations {curriculum.k_orient0:g} /rad"
    )
    if curriculum.hand_rate > 0:
        hand_kernels += f" decaying at {curriculum.hand_rate:g} per iteration"
    if action.compensation:
        physics = (
            f"- physics reward: `{env.physics.model.name.lower()}` contact model, "
            f"`{env.physics.bound.name.lower()}` bound, reward form `{reward.form.name.lower()}`;"
        )
    else:
        physics = "- physics reward: none needed (no wrench to explain: r_phys ≡ 1);"
    return [
        f"- servos (kp / kd): {gains}; {scene.cone.name.lower()} friction cones, impratio "
        f"{scene.impratio:g}, condim {contact.condim}, friction {contact.friction[0]:g}; "
        f"{env.policy_frequency * env.substeps:g} Hz ({env.substeps} substeps);",
        f"- PD targets: the reference {targets}, grip prior {action.grip:g} rad, residuals "
        f"±{action.root_position_scale:g} m, "
        f"±{action.root_rotation_scale:g} rad (root) and {action.finger_range_factor:g} × the "
        "finger half-ranges;",
        f"- compensation wrench: {wrench};",
        f"- starts and restarts: {_starts(env, trained_closed)};",
        f"- reference: the input smoothed over {env.smoothing_window} frames (finger angles over "
        f"{fingers}), lost frames bridged over {env.bridge_frames}; a stream waits "
        f"{env.input_delay} frames for it;",
        physics,
        f"- kernels: {hand_kernels}, object {reward.k_opos:g} /m and {reward.k_orot:g} /rad, "
        f"object in the hand weighted {reward.w_orel:g};",
        *(
            [
                f"- training terminations tightened to {curriculum.termination_factor:g} × "
                f"over {curriculum.termination_end} iterations (refinement keeps the defaults);"
            ]
            if curriculum.termination_end > 0
            else []
        ),
    ]


def _recorded(object_name: str, field: str) -> bool:
    """Whether the bundled policy file of `object_name` records the env setting `field` (one
    that it does not record takes its default when loaded)."""
    meta = json.loads((BUNDLED / f"{object_name}.json").read_text(encoding="utf-8"))
    return field in meta["env"]


def _starts(env: EnvConfig, trained_closed: bool) -> str:
    """How an episode, or a refinement put back on its input, starts (`trained_closed`: the
    policy file records `close_start`, so its training started that way too)."""
    if not env.push_out_start:
        return "on the reference pose as it is"
    closed = fitted = ""
    if env.close_start:
        closed = ", fingers near the object but off it closed onto it (`close_start`" + (
            ")" if trained_closed else "; added after training, which started without it)"
        )
    if env.fit_object_start:
        fitted = (
            ", and where that pose still drops the object, the object fitted onto the hand "
            "(`fit_object_start`; added after training)"
        )
    return f"fingers sunk into the object lifted out to 0.5 mm (`push_out_start`){closed}{fitted}"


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
        "26-DoF capsule hand (residuals on its PD targets) so that the simulation follows a "
        "kinematic hand–object tracking sequence. `hoic refine`, `hoic demo` and "
        "`hoic experiment table2` use them.",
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
        "Configuration (`hoic train --preset fidelity`, docs/fidelity.md; the full env "
        "configuration is in each `OBJECT.json`):",
        "",
        *_design(env, schedule, all(_recorded(o, "close_start") for o in policies)),
        f"- policy: MLP {meta['hidden']}, log σ {meta['log_std']}, {env.future_frames} future "
        f"frames observed, {env.policy_frequency:g} Hz.",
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
        "hoic train --object box --data BENCH/box/train --preset fidelity --out RUN",
        "hoic policy export RUN --out box",
        "hoic experiment table2 --data BENCH --out DIR",
        "```",
        "",
        "The preset (`hoic/train/presets/fidelity.json`) sets the design above, 1.5 M samples "
        "and `envs_per_worker` 10 (20 hand sizes in the split). A policy trained further "
        '("trained as" above) continues its run with `hoic train --resume --samples N --out '
        "RUN ...`.",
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
