"""The main job behind `make demo`: each bundled object's test sequence refined by its bundled
policy and evaluated against the kinematic input and the baselines.

Per object, into ``OUT/OBJECT/``: ``refined.npz`` (the refinement, `hoic.sequence/1`),
``table.md``, ``table.csv`` and ``metrics.json`` (the `hoic evaluate` outputs, Table 2 of the
paper: input / smoothing / PD only / hoic), ``frames.png`` (per-frame plots), ``compare.mp4``
(input and refinement side by side) and ``targets.md`` (the acceptance targets, `hoic.evaluate.
targets`). ``OUT/summary.md`` and ``OUT/summary.json`` gather every object. The objects run in
parallel worker processes.
"""

from __future__ import annotations

import dataclasses
import logging
import multiprocessing
import os
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from hoic.constants import BUILTIN_OBJECTS
from hoic.io_utils import write_json_atomic, write_text_atomic

logger = logging.getLogger(__name__)

"""The objects of the demo, each with a bundled policy and bundled test sequences."""

WARM_UP_FRAMES = 30
"""Frames of the short run that compiles the kernels before the worker processes start."""


@dataclass(frozen=True)
class DemoConfig:
    """Settings of `run_demo`.

    Attributes:
        objects: The objects to refine (each needs a bundled policy and test sequence).
        workers: Worker processes, each refining one object at a time (at most the number of
            objects). The rendering leaves a core partly idle, so one per object is fastest on
            2 cores.
        frames: Refine only the first `frames` frames of each sequence; all when None.
        video: Write ``compare.mp4``.
        iou_scale: Resolution of the IoU masks relative to the camera (as `hoic evaluate`).
        policies: A folder of ``OBJECT.safetensors`` + ``OBJECT.json`` policies to use instead
            of the bundled ones, or None.
        progress: Show a progress bar (stderr) as the objects finish.
    """

    objects: tuple[str, ...] = BUILTIN_OBJECTS
    workers: int = 3
    frames: int | None = None
    video: bool = True
    iou_scale: float = 0.5
    policies: Path | None = None
    progress: bool = False


@dataclass(frozen=True)
class ObjectDemo:
    """What the demo did for one object.

    Attributes:
        object_name: The object.
        sequence: The bundled test sequence's file name.
        table: The evaluation table (Markdown).
        metrics: ``{metric: {column: value}}`` (``metrics.json``'s ``metrics``).
        targets: The acceptance targets (Markdown).
        targets_met: How many targets are met, of how many.
        resets: Times the refinement was put back on the input.
        seconds: Wall time of this object (s).
        files: The files written.
    """

    object_name: str
    sequence: str
    table: str
    metrics: dict[str, dict[str, float | None]]
    targets: str
    targets_met: tuple[int, int]
    resets: int
    seconds: float
    files: list[Path]


def demo_object(object_name: str, out_dir: Path, config: DemoConfig) -> ObjectDemo:
    """Refines and evaluates one object's first bundled test sequence (see the module doc).

    Raises:
        AssetError: No bundled policy or test sequence for the object.
        ConfigError: `config.policies` holds no policy of the object.
    """
    from hoic.data import load_sequence, save_sequence
    from hoic.data.bundled import bundled_sequences
    from hoic.evaluate.metrics import MetricsConfig
    from hoic.evaluate.runner import EvaluationConfig, evaluate_refinement
    from hoic.evaluate.targets import check_targets, format_checks
    from hoic.policy import Policy
    from hoic.policy.bundled_policies import object_policy
    from hoic.refine import refine_sequence

    start = time.perf_counter()
    policy = Policy.load(object_policy(object_name, config.policies))
    path = bundled_sequences(object_name)[0]
    source = load_sequence(path)
    if config.frames is not None:
        source = source.slice_frames(0, config.frames)
    folder = out_dir / object_name
    refined = refine_sequence(policy, dataclasses.replace(source, gt={}))  # truth held back
    files = [save_sequence(refined.sequence, folder / "refined.npz")]
    evaluation = EvaluationConfig(
        baselines=True, video=config.video, metrics=MetricsConfig(iou_scale=config.iou_scale)
    )
    result = evaluate_refinement(source, refined.sequence, folder, evaluation)
    files += result.files
    metrics = result.table.to_json()["metrics"]
    minutes = source.num_frames / source.fps / 60.0
    resets = {"resets_per_min": {"hoic": refined.num_resets / minutes, "input": 0.0}}
    checks = check_targets({**metrics, **resets})
    targets = format_checks(checks)
    write_text_atomic(folder / "targets.md", targets + "\n")
    files.append(folder / "targets.md")
    return ObjectDemo(
        object_name=object_name,
        sequence=path.name,
        table=result.table.to_markdown(),
        metrics=metrics,
        targets=targets,
        targets_met=(sum(c.met for c in checks), len(checks)),
        resets=refined.num_resets,
        seconds=time.perf_counter() - start,
        files=files,
    )


def run_demo(out_dir: str | os.PathLike[str], config: DemoConfig | None = None) -> list[ObjectDemo]:
    """Runs the demo for every object and writes ``summary.md`` and ``summary.json``.

    Args:
        out_dir: The output folder (created).
        config: Settings; `DemoConfig()` when None.

    Returns:
        One result per object, in `config.objects` order.
    """
    config = config or DemoConfig()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    workers = max(1, min(config.workers, len(config.objects)))
    progress = tqdm(
        total=len(config.objects), desc="demo", unit="object", disable=not config.progress
    )
    if workers == 1:
        results = []
        for name in config.objects:
            results.append(demo_object(name, out, config))
            progress.update()
    else:  # fresh interpreters: each worker makes its own OpenGL context
        # A short run first fills numba's on-disk cache, which the workers then load instead
        # of each compiling the simulation and audit kernels (about 30 s each on a fresh clone).
        progress.set_postfix_str("compiling the kernels")
        with tempfile.TemporaryDirectory() as scratch:
            warm_up = dataclasses.replace(config, frames=WARM_UP_FRAMES, video=False)
            demo_object(config.objects[0], Path(scratch), warm_up)
        progress.set_postfix_str(f"{len(config.objects)} objects in {workers} processes")
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(workers, mp_context=context) as pool:
            futures = [pool.submit(demo_object, name, out, config) for name in config.objects]
            for future in as_completed(futures):
                progress.set_postfix_str(f"{future.result().object_name} done")
                progress.update()
            results = [f.result() for f in futures]
    progress.close()
    write_text_atomic(out / "summary.md", format_summary(results))
    summary = {
        r.object_name: {
            "sequence": r.sequence,
            "metrics": r.metrics,
            "targets_met": list(r.targets_met),
            "resets": r.resets,
            "seconds": r.seconds,
        }
        for r in results
    }
    write_json_atomic(out / "summary.json", summary)
    return results


def format_summary(results: list[ObjectDemo]) -> str:
    """Every object's table and targets as Markdown."""
    parts = []
    for r in results:
        met, total = r.targets_met
        parts += [
            f"## {r.object_name} ({r.sequence}: {r.resets} resets to the input, {r.seconds:.0f} s)",
            "",
            r.table,
            "",
            f"Targets met: {met} of {total}",
            "",
            r.targets,
            "",
        ]
    return "\n".join(parts)
