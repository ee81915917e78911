"""The synthetic benchmark on disk: ground truth simulated, corrupted by the tracker model, and
written as `hoic.sequence/1` files with an ``index.json`` per folder.

Training files carry only the tracker's output (no ``gt_*``); validation and test files keep the
ground truth for evaluation. Every sequence has its own seed, derived from the run's seed, the
object, the split and the sequence number, so the same seed gives the same files on the same
machine whatever the number of worker processes.
"""

from __future__ import annotations

import json
import logging
import math
import multiprocessing
import os
import zlib
from collections.abc import Iterable, Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hoic import __version__
from hoic.constants import BUILTIN_OBJECTS
from hoic.data.sequence import Sequence
from hoic.errors import ConfigError, SequenceError
from hoic.io_utils import write_text_atomic

logger = logging.getLogger(__name__)

SPLITS: tuple[str, ...] = ("train", "val", "test")
INDEX_FORMAT = "hoic.benchmark-index/1"


@dataclass(frozen=True)
class SplitPlan:
    """What to write for one object and split.

    Attributes:
        object: Object name.
        split: One of `SPLITS`.
        count: Number of sequences.
        duration: Length of each sequence (s).
    """

    object: str
    split: str
    count: int
    duration: float


DEFAULT_PLAN: tuple[SplitPlan, ...] = tuple(
    SplitPlan(name, split, count, 60.0)
    for name in BUILTIN_OBJECTS
    for split, count in (("train", 20), ("val", 5), ("test", 10))
)
"""The default benchmark: per built-in object, 20 min of training sequences, five validation and
ten test sequences, all 60 s long."""


@dataclass(frozen=True)
class _Job:
    object: str
    split: str
    number: int
    seed: int
    duration: float
    preset: str
    path: str
    resume: bool


def sequence_seed(seed: int, object_name: str, split: str, number: int) -> int:
    """The seed of one sequence, from the run's seed, object, split and number (0-based)."""
    key = [seed, zlib.crc32(object_name.encode()), SPLITS.index(split), number]
    return int(np.random.SeedSequence(key).generate_state(1, np.uint32)[0])


def _check(plan: SplitPlan, preset: str) -> None:
    from hoic.benchmark.tracker import PRESETS
    from hoic.paths import known_object_names

    known = known_object_names()
    if plan.object not in known:
        raise ConfigError(
            f"object = {plan.object!r} is not known ({', '.join(known)}); fix: use one of those "
            "names, or import a mesh with `hoic assets import`"
        )
    if plan.split not in SPLITS:
        raise ConfigError(f"split = {plan.split!r}; fix: use one of {', '.join(SPLITS)}")
    if plan.count < 1 or not math.isfinite(plan.duration) or plan.duration <= 0:
        raise ConfigError(
            f"{plan.object}/{plan.split}: {plan.count} sequences of {plan.duration} s; fix: ask "
            "for at least one sequence of positive length"
        )
    if preset not in PRESETS:
        raise ConfigError(f"preset = {preset!r}; fix: use one of {', '.join(PRESETS)}")


def _jobs(plan: SplitPlan, seed: int, preset: str, folder: Path, resume: bool) -> list[_Job]:
    return [
        _Job(
            plan.object,
            plan.split,
            k,
            sequence_seed(seed, plan.object, plan.split, k),
            plan.duration,
            preset,
            str(folder / f"{plan.object}_{plan.split}_{k:03d}.npz"),
            resume,
        )
        for k in range(plan.count)
    ]


def _entry(sequence: Sequence, job: _Job) -> dict[str, Any]:
    return {
        "file": Path(job.path).name,
        "frames": sequence.num_frames,
        "duration": sequence.duration,
        "seed": job.seed,
        "ground_truth": sequence.has_ground_truth,
        "invalid_frames": int(np.sum(~sequence.valid_mask)),
        "programs": len(sequence.meta["programs"]),
    }


def _written_before(job: _Job) -> Sequence | None:
    """The job's file when an earlier run already wrote it with the same settings."""
    from hoic.benchmark.synth import SynthConfig
    from hoic.data.io import load_sequence

    path = Path(job.path)
    if not (job.resume and path.is_file()):
        return None
    try:
        sequence = load_sequence(path)
    except SequenceError:
        return None
    meta = sequence.meta
    settings = json.loads(json.dumps(asdict(SynthConfig(duration=job.duration))))
    same = (
        meta.get("hoic_version") == __version__
        and meta.get("seed") == job.seed
        and meta.get("settings") == settings
        and meta.get("tracker", {}).get("preset") == job.preset
        and meta.get("tracker", {}).get("seed") == job.seed
        and sequence.has_ground_truth == (job.split != "train")
    )
    return sequence if same else None


def _run_job(job: _Job) -> dict[str, Any]:
    """Simulates, corrupts and writes one sequence, unless an earlier run wrote it with the same
    settings (files are written atomically, so an existing file is complete); returns its index
    entry."""
    from hoic.benchmark.synth import SynthConfig, generate_ground_truth
    from hoic.benchmark.tracker import TrackerConfig, corrupt, strip_ground_truth
    from hoic.data.io import save_sequence

    earlier = _written_before(job)
    if earlier is not None:
        logger.info("kept %s from an earlier run", job.path)
        return _entry(earlier, job)
    truth = generate_ground_truth(job.object, job.seed, SynthConfig(duration=job.duration))
    tracked = corrupt(truth, TrackerConfig.preset(job.preset), seed=job.seed)
    if job.split == "train":
        tracked = strip_ground_truth(tracked)
    save_sequence(tracked, job.path)
    return _entry(tracked, job)


def _map(jobs: list[_Job], workers: int) -> Iterator[dict[str, Any]]:
    if workers <= 1 or len(jobs) <= 1:
        yield from map(_run_job, jobs)
        return
    # Fresh interpreters: no simulator state or thread pools are inherited by a fork.
    context = multiprocessing.get_context("spawn")
    with context.Pool(min(workers, len(jobs))) as pool:
        yield from pool.imap(_run_job, jobs)


def _generate(jobs: list[_Job], workers: int | None, progress: bool) -> list[dict[str, Any]]:
    entries: list[dict[str, Any]] = []
    if not progress:
        return list(_map(jobs, workers or os.cpu_count() or 1))
    from tqdm import tqdm

    with tqdm(total=len(jobs), unit="seq", desc="simulating") as bar:
        for entry in _map(jobs, workers or os.cpu_count() or 1):
            entries.append(entry)
            bar.update()
    return entries


def _settings(seed: int, preset: str, duration: float | None = None) -> dict[str, Any]:
    from hoic.benchmark.synth import SynthConfig

    generator = asdict(SynthConfig())
    if duration is not None:
        generator["duration"] = duration
    return {"seed": seed, "preset": preset, "generator": generator}


def _write_index(
    plan: SplitPlan, folder: Path, entries: list[dict[str, Any]], seed: int, preset: str
) -> dict[str, Any]:
    index = {
        "format": INDEX_FORMAT,
        "object": plan.object,
        "split": plan.split,
        "ground_truth": plan.split != "train",
        "settings": _settings(seed, preset, plan.duration),
        "sequences": entries,
    }
    write_text_atomic(folder / "index.json", json.dumps(index, indent=1) + "\n")
    return index


def write_split(
    plan: SplitPlan,
    out_dir: str | os.PathLike[str],
    *,
    seed: int = 0,
    preset: str = "default",
    workers: int | None = None,
    progress: bool = False,
    resume: bool = True,
) -> dict[str, Any]:
    """Writes one object's split into `out_dir`, with its ``index.json``.

    Args:
        plan: What to write.
        out_dir: Destination folder (created).
        seed: Seed of the run; the sequences' own seeds derive from it (`sequence_seed`).
        preset: Tracker preset (see `hoic.benchmark.tracker.PRESETS`).
        workers: Worker processes; all CPU cores when None.
        progress: Show a progress bar on stderr.
        resume: Keep files that an earlier, interrupted or finished, run wrote with the same
            seed and settings (the same seed gives the same file); False regenerates them.

    Returns:
        The index (files, frames, seeds, settings), also written to ``out_dir/index.json``.

    Raises:
        ConfigError: The plan or the preset is invalid.
        GenerationError: A sequence could not be generated.
    """
    _check(plan, preset)
    folder = Path(out_dir)
    entries = _generate(_jobs(plan, seed, preset, folder, resume), workers, progress)
    return _write_index(plan, folder, entries, seed, preset)


def write_benchmark(
    out_dir: str | os.PathLike[str],
    *,
    seed: int = 0,
    preset: str = "default",
    workers: int | None = None,
    progress: bool = False,
    plans: Iterable[SplitPlan] = DEFAULT_PLAN,
    resume: bool = True,
) -> dict[str, Any]:
    """Writes a whole benchmark (by default `DEFAULT_PLAN`), one folder per object and split
    (``out_dir/<object>/<split>/``, each with its ``index.json``) and a top-level index.

    Args:
        out_dir: Destination folder (created).
        seed: Seed of the run.
        preset: Tracker preset.
        workers: Worker processes; all CPU cores when None.
        progress: Show a progress bar on stderr.
        plans: What to write.
        resume: Keep files an earlier run wrote with the same settings (see `write_split`).

    Returns:
        The top-level index, also written to ``out_dir/index.json``.

    Raises:
        ConfigError: A plan or the preset is invalid.
        GenerationError: A sequence could not be generated.
    """
    plans = list(plans)
    for plan in plans:
        _check(plan, preset)
    root = Path(out_dir)
    folders = [root / plan.object / plan.split for plan in plans]
    per_plan = [
        _jobs(plan, seed, preset, folder, resume)
        for plan, folder in zip(plans, folders, strict=True)
    ]
    entries = _generate([job for jobs in per_plan for job in jobs], workers, progress)
    splits = []
    for plan, folder, jobs in zip(plans, folders, per_plan, strict=True):
        mine, entries = entries[: len(jobs)], entries[len(jobs) :]
        _write_index(plan, folder, mine, seed, preset)
        splits.append(
            {
                "object": plan.object,
                "split": plan.split,
                "folder": folder.relative_to(root).as_posix(),
                "sequences": len(mine),
                "frames": sum(e["frames"] for e in mine),
            }
        )
    top = {"format": INDEX_FORMAT, "settings": _settings(seed, preset), "splits": splits}
    write_text_atomic(root / "index.json", json.dumps(top, indent=1) + "\n")
    logger.info("wrote %d sequences to %s", sum(s["sequences"] for s in splits), root)
    return top


def plan_for_minutes(
    object_name: str, split: str, minutes: float, duration: float = 60.0
) -> SplitPlan:
    """The plan for `minutes` of sequences of `duration` seconds (rounded up to whole ones)."""
    if not (math.isfinite(minutes) and minutes > 0):
        raise ConfigError(f"minutes = {minutes}; fix: ask for a positive number of minutes")
    return SplitPlan(
        object_name, split, max(1, math.ceil(round(minutes * 60.0 / duration, 6))), duration
    )
