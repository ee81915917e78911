"""`hoic experiment ceiling`: how closely anything could follow the ground truth in each
candidate physics of the refinement.

A policy can only be as accurate as its simulator lets a perfect controller be. For every
candidate physics (servo gains, lead targets, friction cone, impratio, condim, friction,
substeps) and every ground-truth sequence of a benchmark split, two oracles drive the
refinement's hand, with no compensation and the refinement's default termination (each
termination puts the simulation back on the truth and counts as a reset, as in refinement):

- ``pd``: PD targets on the true poses (a zero action: the residual-free targets of the
  candidate's action, with or without lead);
- ``replay``: the ground truth's own servo targets (`gt_servo_targets`, stored by the
  generator), held over each policy step — the targets that made the motion, including the
  squeeze that holds the object, which the poses alone do not carry.

The hand starts on the truth's hand size (the oracle knows it) but the simulator keeps the
refinement's nominal friction and object mass: the perturbed values that made the truth stay
unknown to the refinement. Reported per object and candidate: fingertip error (mm, mean of the
5 tips), object position (mm) and rotation (°) errors, resets per minute, and the simulator's
cost per step (µs per substep, measured around `mj_step`), beside the tracker input's errors.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import math
import multiprocessing
import os
import time
from collections.abc import Iterator, Mapping
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from hoic import __version__
from hoic.config import ContactConfig, FrictionCone, PDGains
from hoic.config_io import config_to_dict, with_overrides
from hoic.constants import BUILTIN_OBJECTS
from hoic.envs import EnvConfig
from hoic.envs.action import lead_gains, pd_scales
from hoic.errors import ConfigError, SequenceError
from hoic.evaluate.metric_records import Metric, metric
from hoic.experiments.table2 import sequences_of, sha256_of
from hoic.io_utils import write_json_atomic, write_text_atomic

if TYPE_CHECKING:
    from hoic.data.sequence import Sequence
    from hoic.envs.reference import Reference
    from hoic.refine.control import Actor

logger = logging.getLogger(__name__)

GROUND_TRUTH_GAINS: dict[str, Any] = {
    "scene.hand.slide_gains": PDGains(3000.0, 120.0, 200.0),
    "scene.hand.wrist_gains": PDGains(30.0, 1.5, 20.0),
    "scene.hand.finger_gains": PDGains(2.0, 0.08, 1.5),
}
"""The servos of the benchmark's simulated hand (`hoic.benchmark.synth.config.GroundTruthModel`)."""


def _contacts(condim: int, friction: float, torsional: float = 0.0015) -> dict[str, Any]:
    contact = ContactConfig(condim=condim, friction=(friction, torsional, 0.0001))
    return {"scene.hand.contact": contact, "scene.object_contact": contact}


ELLIPTIC: dict[str, Any] = {"scene.cone": FrictionCone.ELLIPTIC, "scene.impratio": 10.0}
LEAD: dict[str, Any] = {"action.lead_targets": True}
GROUND_TRUTH_WORLD: dict[str, Any] = {**GROUND_TRUTH_GAINS, **ELLIPTIC, **_contacts(4, 1.0)}
"""The benchmark world's servos and contact model at the refinement's friction (μ = 1)."""


@dataclass(frozen=True)
class Candidate:
    """One candidate physics of the refinement.

    Attributes:
        description: What it changes, for the report.
        switches: Dotted `EnvConfig` field paths and their values on top of the default env
            (compensation off).
    """

    description: str
    switches: Mapping[str, Any] = field(default_factory=dict)


CANDIDATES: dict[str, Candidate] = {
    "authors": Candidate("the authors' servos (50 / 5 / 1 N·m/rad), pyramidal cone, condim 3"),
    "authors_lead": Candidate("authors + lead targets", LEAD),
    "gt_gains": Candidate(
        "the ground truth's servos (3000 / 30 / 2), pyramidal, condim 3", GROUND_TRUTH_GAINS
    ),
    "gt_gains_lead": Candidate("gt_gains + lead targets", {**GROUND_TRUTH_GAINS, **LEAD}),
    "gt_world": Candidate(
        "gt_gains + lead, elliptic cone, impratio 10, condim 4 (torsional 1.5 mm), μ 1",
        {**GROUND_TRUTH_WORLD, **LEAD},
    ),
    "gt_world_mu07": Candidate(
        "gt_world with μ 0.7 (inside the audit's 4-edge μ = 1 pyramid)",
        {**GROUND_TRUTH_WORLD, **_contacts(4, 0.7), **LEAD},
    ),
    "gt_world_impratio1": Candidate(
        "gt_world with impratio 1", {**GROUND_TRUTH_WORLD, "scene.impratio": 1.0, **LEAD}
    ),
    "gt_world_condim3": Candidate(
        "gt_world with condim 3 (no torsional friction)",
        {**GROUND_TRUTH_WORLD, **_contacts(3, 1.0), **LEAD},
    ),
    "gt_world_300hz": Candidate(
        "gt_world at 300 Hz (10 substeps)", {**GROUND_TRUTH_WORLD, **LEAD, "substeps": 10}
    ),
    **{
        f"gt_world_mu07_grip{round(100 * grip):02d}": Candidate(
            f"gt_world_mu07 with the grip prior: fingers on the object pressed in by {grip} rad",
            {**GROUND_TRUTH_WORLD, **_contacts(4, 0.7), **LEAD, "action.grip": grip},
        )
        for grip in (0.05, 0.1, 0.15, 0.3)
    },
    "stiff": Candidate(
        "gt_world with stiffer wrist (100 / 5) and fingers (10 / 0.2)",
        {
            **GROUND_TRUTH_WORLD,
            **LEAD,
            "scene.hand.wrist_gains": PDGains(100.0, 5.0, 50.0),
            "scene.hand.finger_gains": PDGains(10.0, 0.2, 5.0),
        },
    ),
}
"""The candidates `hoic experiment ceiling` compares, by name."""

MODES: dict[str, str] = {
    "pd": "PD targets on the true poses",
    "replay": "the ground truth's own servo targets",
}
"""The oracles, by name."""

SIMULATOR_COST = Metric("sim_us_per_step", "Simulator", "µs/substep", False, 1, per_sequence=False)
"""The ceiling's own measure: the simulator's wall time per substep."""

METRICS: tuple[Metric, ...] = (
    *map(metric, ("tip_err_mm", "obj_pos_err_mm", "obj_rot_err_deg", "resets_per_min")),
    SIMULATOR_COST,
)
"""The reported metrics."""


@dataclass(frozen=True)
class CeilingConfig:
    """What `run_ceiling` measures.

    Attributes:
        objects: The objects.
        split: The benchmark split whose sequences are tracked (``val`` by default: settings
            are chosen on validation sequences).
        seconds: Track only the first `seconds` of each sequence (None: all of it).
        candidates: Names of `CANDIDATES` to compare.
        modes: Names of `MODES` to run.
        workers: Processes, one (candidate, mode, sequence) job each.
    """

    objects: tuple[str, ...] = BUILTIN_OBJECTS
    split: str = "val"
    seconds: float | None = None
    candidates: tuple[str, ...] = tuple(CANDIDATES)
    modes: tuple[str, ...] = tuple(MODES)
    workers: int = 2

    def __post_init__(self) -> None:
        for label, names, known in (
            ("candidates", self.candidates, CANDIDATES),
            ("modes", self.modes, MODES),
        ):
            unknown = [n for n in names if n not in known] or ([] if names else ["none given"])
            if unknown:
                raise ConfigError(
                    f"CeilingConfig.{label} = {','.join(names)!r}: {unknown[0]!r} is not one; "
                    f"fix: use some of {', '.join(known)}"
                )
        if self.seconds is not None and not (math.isfinite(self.seconds) and self.seconds > 0):
            raise ConfigError(
                f"CeilingConfig.seconds = {self.seconds!r} is invalid; use a positive duration"
            )
        if self.workers < 1:
            raise ConfigError(f"CeilingConfig.workers = {self.workers} is invalid; use ≥ 1")


def candidate_config(name: str, base: EnvConfig | None = None) -> EnvConfig:
    """The env of a candidate: `base` (default `EnvConfig()`) with compensation off and the
    candidate's switches."""
    base = base or EnvConfig()
    base = replace(base, action=replace(base.action, compensation=False))
    return with_overrides(base, CANDIDATES[name].switches)


def _wrap(angle: NDArray[np.float64]) -> NDArray[np.float64]:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def _replay_actor(targets: NDArray[np.float64], reference: Reference, config: EnvConfig) -> Actor:
    """The action that puts each policy step's PD targets on the recorded servo targets of the
    frame it ends on (`config.action`'s scales are wide enough never to clip)."""
    scale = pd_scales(config.action)
    lead = lead_gains(config.action, config.scene.hand)
    offset = 1 if config.action.lead_targets else 0
    last = reference.num_frames - 1
    step = {"t": 0}

    def act(observation: NDArray[np.float32]) -> NDArray[np.float32]:
        t = step["t"]
        step["t"] = t + 1
        f = min(t + offset, last)
        base = reference.hand_qpos[f] + lead * reference.hand_qvel[f]
        residual = targets[min(t + 1, last)] - base
        residual[3:6] = _wrap(residual[3:6])  # yaw and roll turn freely: nearest equal angle
        return (residual / scale).astype(np.float32)

    return act


_REPLAY_ACTION = {
    "root_position_scale": 1.0,
    "root_rotation_scale": math.pi,
    "finger_range_factor": 4.0,
}
"""Residual scales of the replay oracle: the recorded targets always lie within them."""


def track_ground_truth(sequence: Sequence, config: EnvConfig, mode: str) -> dict[str, float]:
    """Runs one oracle on one sequence's ground truth and returns its metrics (`METRICS` keys).

    Args:
        sequence: A benchmark sequence (`hoic.data.Sequence` with ``gt_*`` fields).
        config: The refinement's env (a `candidate_config`).
        mode: A `MODES` name.

    Raises:
        ConfigError: An unknown mode.
        SequenceError: The sequence has no ground truth, or ``replay`` and no servo targets.
    """
    from hoic.envs.reference import build_reference
    from hoic.evaluate.metrics import ground_truth_of
    from hoic.refine.control import ControlLoop
    from hoic.refine.offline import assemble_output

    if mode not in MODES:
        raise ConfigError(f"mode = {mode!r} is not an oracle; fix: use one of {', '.join(MODES)}")
    truth = ground_truth_of(sequence)
    if mode == "replay":
        targets = sequence.gt.get("servo_targets")
        if targets is None:
            raise SequenceError(
                "gt_servo_targets",
                "is missing",
                "replay needs a benchmark written by this version (hoic data benchmark)",
            )
        config = replace(config, action=replace(config.action, **_REPLAY_ACTION))
    loop = ControlLoop(truth.object, config, truth.hand_scale, None)
    reference = build_reference(loop.scene, truth)
    if mode == "replay":
        loop.actor = _replay_actor(np.asarray(targets, dtype=np.float64), reference, config)
    profile: dict[str, float] = {}
    loop.env.profile = profile
    frames = [loop.start(reference)]
    frames.extend(loop.advance(reference) for _ in range(1, truth.num_frames))
    simulated = assemble_output(frames, truth, {"method": f"ceiling_{mode}"}).sequence
    steps = (truth.num_frames - 1) * config.substeps
    return {
        **pose_errors(simulated, truth),
        "resets_per_min": 60.0 * loop.resets / truth.duration,
        "sim_us_per_step": 1e6 * profile.get("simulation", math.nan) / steps,
    }


def pose_errors(motion: Sequence, truth: Sequence) -> dict[str, float]:
    """Mean fingertip (mm), object position (mm) and rotation (°) errors of a motion against
    its truth, each on its own hand size."""
    from hoic.data.sequence import POSE_FIELDS
    from hoic.evaluate.metrics import fingertip_positions, object_errors

    def tips(sequence: Sequence) -> NDArray[np.float64]:
        poses = {name: getattr(sequence, name) for name in POSE_FIELDS}
        return fingertip_positions(sequence.object, poses, sequence.hand_scale)

    tip = 1000.0 * np.linalg.norm(tips(motion) - tips(truth), axis=-1).mean()
    position, angle = object_errors(motion, truth)
    return {
        "tip_err_mm": float(tip),
        "obj_pos_err_mm": float(1000.0 * position.mean()),
        "obj_rot_err_deg": float(np.degrees(angle).mean()),
    }


def _load(path: Path, seconds: float | None) -> Sequence:
    from hoic.data import load_sequence

    sequence = load_sequence(path)
    if seconds is not None:
        sequence = sequence.slice_frames(
            0, min(sequence.num_frames, round(seconds * sequence.fps) + 1)
        )
    return sequence


def _run_job(job: tuple[str, str, Path, float | None]) -> dict[str, float]:
    candidate, mode, path, seconds = job
    tic = time.perf_counter()
    result = track_ground_truth(_load(path, seconds), candidate_config(candidate), mode)
    logger.info("%s %s %s: %.1f s", candidate, mode, path.stem, time.perf_counter() - tic)
    return result


def _input_errors(path: Path, seconds: float | None) -> dict[str, float]:
    from hoic.evaluate.metrics import ground_truth_of

    sequence = _load(path, seconds)
    return pose_errors(sequence, ground_truth_of(sequence))


def _job_key(candidate: str, mode: str, path: Path, seconds: float | None) -> str:
    env = json.dumps(config_to_dict(candidate_config(candidate)), sort_keys=True)
    text = f"{__version__}|{mode}|{sha256_of([path])}|{seconds}|{env}"
    return hashlib.sha256(text.encode()).hexdigest()


def _mean(rows: list[dict[str, float]]) -> dict[str, float]:
    return {key: float(np.mean([row[key] for row in rows])) for key in rows[0]}


def _results(workers: int, jobs: list[Any]) -> Iterator[dict[str, float]]:
    """Each job's result, in order, as it finishes."""
    if workers == 1 or len(jobs) <= 1:
        yield from map(_run_job, jobs)
        return
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(min(workers, len(jobs)), mp_context=context) as pool:
        yield from pool.map(_run_job, jobs)


def run_ceiling(
    config: CeilingConfig, out: str | os.PathLike[str], data: str | os.PathLike[str]
) -> dict[str, Any]:
    """Runs every (candidate, mode) oracle on every sequence of the split; writes
    ``ceiling.md`` and ``results.json`` into `out` and returns the results. Each job's result
    is cached in ``out/cache/`` under a hash of the hoic version, the env, the mode, the
    sequence file and `seconds`, so an interrupted run resumes (delete the cache after
    changing the simulation's code within a version).

    Args:
        config: What to measure.
        out: The output folder.
        data: A benchmark folder (``hoic data benchmark --out DIR``).

    Returns:
        ``{"config", "candidates": {NAME: description}, "objects": {OBJECT: {"input": metrics,
        "sequences": [names], CANDIDATE: {MODE: metrics}}}}``, each metric the mean over the
        object's sequences.
    """
    out, data = Path(out), Path(data)
    paths = {name: sequences_of(name, data, config.split) for name in config.objects}
    jobs, keys = [], []
    results: dict[tuple[str, str, str], dict[str, float]] = {}
    for object_paths in paths.values():
        for candidate in config.candidates:
            for mode in config.modes:
                for path in object_paths:
                    key = _job_key(candidate, mode, path, config.seconds)
                    cached = out / "cache" / f"{key}.json"
                    if cached.is_file():
                        results[(candidate, mode, str(path))] = json.loads(cached.read_text())
                    else:
                        jobs.append((candidate, mode, path, config.seconds))
                        keys.append(cached)
    for job, cached, result in zip(jobs, keys, _results(config.workers, jobs), strict=True):
        write_json_atomic(cached, result, indent=None)
        results[(job[0], job[1], str(job[2]))] = result
    objects: dict[str, Any] = {}
    for name, object_paths in paths.items():
        entry: dict[str, Any] = {
            "sequences": [p.stem for p in object_paths],
            "input": _mean([_input_errors(p, config.seconds) for p in object_paths]),
        }
        for candidate in config.candidates:
            entry[candidate] = {
                mode: _mean([results[(candidate, mode, str(p))] for p in object_paths])
                for mode in config.modes
            }
        objects[name] = entry
    payload = {
        "config": dataclasses.asdict(config),
        "candidates": {c: CANDIDATES[c].description for c in config.candidates},
        "objects": objects,
    }
    write_text_atomic(out / "ceiling.md", ceiling_markdown(payload))
    write_json_atomic(out / "results.json", payload)
    return payload


def ceiling_markdown(payload: Mapping[str, Any]) -> str:
    """The report of `run_ceiling`: the candidates, then one table per object."""
    config = payload["config"]
    span = "whole sequences" if config["seconds"] is None else f"first {config['seconds']} s"
    lines = [
        "# Ceiling: oracle tracking of the ground truth per candidate physics",
        "",
        f"Split `{config['split']}`, {span}; means over each object's sequences. Modes: "
        + "; ".join(f"`{m}`: {MODES[m]}" for m in config["modes"])
        + ". The `input` row is the tracker's.",
        "",
        "| candidate | what |",
        "|---|---|",
        *(f"| `{name}` | {text} |" for name, text in payload["candidates"].items()),
    ]
    head = "| candidate | mode | " + " | ".join(m.heading for m in METRICS) + " |"
    rule = "|---|---|" + "---:|" * len(METRICS)
    for name, entry in payload["objects"].items():
        lines += ["", f"## {name} ({len(entry['sequences'])} sequences)", "", head, rule]
        cells = " | ".join(
            f"{entry['input'][m.key]:.{m.decimals}f}" if m.key in entry["input"] else ""
            for m in METRICS
        )
        lines.append(f"| input | tracker | {cells} |")
        for candidate in payload["candidates"]:
            for mode, metrics in entry[candidate].items():
                cells = " | ".join(f"{metrics[m.key]:.{m.decimals}f}" for m in METRICS)
                lines.append(f"| `{candidate}` | {mode} | {cells} |")
    return "\n".join(lines) + "\n"
