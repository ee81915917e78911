"""The `hoic` command. Each sub-command builds its inputs and calls one library function.

Library modules are imported inside the command functions, so that `hoic --help` is fast and
``MUJOCO_GL`` is set before mujoco is first imported.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path

from hoic import __version__
from hoic.cli_args import check_output, check_suffix, positive_float, positive_int
from hoic.cli_stream import add_stream_commands
from hoic.constants import BUILTIN_OBJECTS
from hoic.data.validate import MAX_FRAMES
from hoic.errors import HoicError


def _assets_hand(args: argparse.Namespace) -> None:
    from hoic.assets.hand import build_hand_spec
    from hoic.io_utils import write_text_atomic

    spec = build_hand_spec()
    spec.compile()
    write_text_atomic(args.out, spec.to_xml())
    print(f"wrote {args.out} (26-DoF hand, MJCF)")


def _assets_import(args: argparse.Namespace) -> None:
    from hoic.assets.importer import FRAGMENT_SHARE, import_mesh

    result = import_mesh(
        args.mesh,
        name=args.name,
        mass=args.mass,
        scale=args.scale,
        units=args.units,
        max_faces=args.max_faces,
    )
    asset = result.asset
    extents_mm = " × ".join(f"{1000 * e:.1f}" for e in asset.extents)
    cache = "cache hit" if result.cache_hit else "decomposed with CoACD"
    parts = len(asset.convex_parts)
    print(
        f"imported {asset.name!r}: {extents_mm} mm, {asset.mass:g} kg, "
        f"{parts} convex part{'' if parts == 1 else 's'} ({cache}) -> {result.object_dir}"
    )
    if result.repair.dropped_components:
        print(
            f"repair: dropped {result.repair.describe()}, open pieces under "
            f"{FRAGMENT_SHARE:.0%} of the largest component's faces; kept "
            f"{len(asset.visual_faces):,} faces"
        )


def _assets_list(args: argparse.Namespace) -> None:
    from hoic.assets.catalog import format_object_table, list_objects

    print(format_object_table(list_objects()))


def _data_validate(args: argparse.Namespace) -> None:
    from hoic.data import load_sequence, summarize

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sequence = load_sequence(args.file, max_frames=args.max_frames)
    for warning in caught:
        print(f"warning: {warning.message}", file=sys.stderr)
    print(summarize(sequence))


def _generation_options(args: argparse.Namespace) -> dict[str, object]:
    return {
        "seed": args.seed,
        "preset": args.preset,
        "workers": args.workers,
        "progress": True,
        "resume": not args.overwrite,
    }


def _data_synth(args: argparse.Namespace) -> None:
    from hoic.benchmark.splits import plan_for_minutes, write_split

    plan = plan_for_minutes(args.object, args.split, args.minutes, args.duration)
    index = write_split(plan, args.out, **_generation_options(args))
    frames = sum(entry["frames"] for entry in index["sequences"])
    count = len(index["sequences"])
    print(f"wrote {count} sequences ({frames} frames) and index.json to {args.out}")


def _data_benchmark(args: argparse.Namespace) -> None:
    import time

    from hoic.benchmark.splits import write_benchmark

    started = time.perf_counter()
    index = write_benchmark(args.out, **_generation_options(args))
    for split in index["splits"]:
        print(f"{split['folder']}: {split['sequences']} sequences, {split['frames']} frames")
    print(f"wrote {args.out}/index.json in {time.perf_counter() - started:.0f} s")


def _data_bundled(args: argparse.Namespace) -> None:
    from hoic.data.bundled import bundled_sequences

    for path in bundled_sequences():
        print(path)


def _data_plot(args: argparse.Namespace) -> None:
    from hoic.data import load_sequence
    from hoic.evaluate.plots import plot_trajectories

    check_suffix(args.out, ".png")
    path = plot_trajectories(load_sequence(args.file), args.out)
    print(f"wrote {path}")


def _data_import(args: argparse.Namespace) -> None:
    from hoic.data import save_sequence
    from hoic.io_utils import write_json_atomic
    from hoic.retarget.files import read_tracking
    from hoic.retarget.importer import ImportConfig, import_tracking
    from hoic.retarget.layouts import load_layout

    check_suffix(args.out, ".npz")
    check_output(args.out, [args.input], args.overwrite, lambda _: False)
    config = ImportConfig(
        units=args.units,
        object_units=args.object_units,
        hand_scale=args.hand_scale,
        mirror=args.mirror,
        smoothing_window=args.smoothing_window,
        palm_window=args.palm_window,
    )
    tracking = read_tracking(args.input, args.quat_order)
    result = import_tracking(tracking, load_layout(args.layout), args.object, config)
    path = save_sequence(result.sequence, args.out)
    report = result.report
    fit = report["fit_residual_mm"]
    print(
        f"wrote {path}: {report['frames']} frames at {report['fps']:g} Hz from "
        f"{report['frames_in']}, hand scale {report['hand_scale']:.3f} "
        f"({report['hand_scale_from']}), fit residual {fit['mean']:.2f} mm mean, "
        f"{fit['p95']:.2f} mm p95, {report['lost_frames']} lost frames"
        + (", mirrored from a left hand" if report["mirrored"] else "")
    )
    if args.report is not None:
        write_json_atomic(args.report, report)


def _data_export(args: argparse.Namespace) -> None:
    from hoic.data import load_sequence
    from hoic.retarget.files import write_tracking
    from hoic.retarget.importer import export_tracking
    from hoic.retarget.layouts import load_layout

    check_output(args.out, [args.input], args.overwrite, lambda _: False)
    tracking = export_tracking(load_sequence(args.input), load_layout(args.layout), args.units)
    path = write_tracking(args.out, tracking, args.quat_order)
    print(f"wrote {path}: {tracking.num_frames} frames, {tracking.keypoints.shape[1]} keypoints")


def _scene(args: argparse.Namespace) -> None:
    from hoic.render.offscreen import render_png
    from hoic.scene import build_scene

    check_suffix(args.png, ".png", "--png")
    path = render_png(build_scene(args.object), args.png)
    print(f"wrote {path}")


def _demo(args: argparse.Namespace) -> None:
    import time

    from hoic.demo import DemoConfig, format_summary, run_demo

    start = time.perf_counter()
    config = DemoConfig(
        objects=tuple(args.objects.split(",")),
        workers=args.workers,
        frames=args.frames,
        video=not args.no_video,
        policies=args.policies,
        progress=True,
    )
    results = run_demo(args.out, config)
    print(format_summary(results))
    for result in results:
        print(f"{result.object_name}: wrote {', '.join(p.name for p in result.files)}")
    print(f"wrote {args.out}/summary.md and summary.json in {time.perf_counter() - start:.0f} s")


def _audit(args: argparse.Namespace) -> None:
    from hoic.evaluate.support import force_bookkeeping
    from hoic.physics.audit import audit_file, format_audit_table

    def refinement_numbers(sequence):  # who carries the object, for refined outputs only
        if "compensation_force" not in sequence.extras:
            return {}
        return force_bookkeeping(sequence)

    audit, numbers = audit_file(
        args.file, json_path=args.json, plot_path=args.plot, extra=refinement_numbers
    )
    print(format_audit_table(audit))
    labels = {"comp_share": "compensation share", "contact_support": "contact support"}
    for key, label in labels.items():
        if key in numbers:
            print(f"{label + ' (refinement)':<34}  {numbers[key]:>12.3f}")
    for path in (args.json, args.plot):
        if path is not None:
            print(f"wrote {path}")


def _refine(args: argparse.Namespace) -> None:
    from hoic.data import is_refined_sequence, load_sequence, save_sequence
    from hoic.errors import ConfigError

    if args.pd_only and args.as_object is not None:
        raise ConfigError(
            f"--as-object {args.as_object}: PD tracking uses no policy and simulates any "
            "object as it is; pass --as-object only with --policy"
        )
    check_output(args.out, [args.input], args.overwrite, is_refined_sequence)
    # a bad input is reported before the slow imports
    sequence = load_sequence(args.input, max_frames=args.max_frames)
    from hoic.policy import Policy
    from hoic.policy.bundled_policies import resolve_policy
    from hoic.refine import pd_tracking, refine_sequence

    if args.pd_only:
        refined = pd_tracking(sequence, progress=True)
    else:
        policy = Policy.load(resolve_policy(args.policy))
        refined = refine_sequence(policy, sequence, progress=True, as_object=args.as_object)
    path = save_sequence(refined.sequence, args.out)
    record = refined.sequence.meta["refinement"]
    bridged = record["bridged"]
    lost = f", {bridged} lost frames bridged" if bridged else ""
    resets = f"{refined.num_resets} resets to the input"
    stand_in = f", with the policy of {record['as_object']!r}" if "as_object" in record else ""
    print(f"wrote {path} ({sequence.num_frames} frames, {resets}{lost}{stand_in})")


def _evaluate(args: argparse.Namespace) -> None:
    from dataclasses import replace

    from hoic.data import load_sequence
    from hoic.evaluate.runner import EvaluationConfig, evaluate_refinement

    config = EvaluationConfig(baselines=args.baselines, video=not args.no_video, progress=True)
    config = replace(config, metrics=replace(config.metrics, iou_scale=args.iou_scale))
    result = evaluate_refinement(
        load_sequence(args.input, max_frames=args.max_frames),
        load_sequence(args.refined, max_frames=args.max_frames),
        args.out,
        config,
    )
    print(result.table.to_markdown())
    for path in result.files:
        print(f"wrote {path}")


def _render(args: argparse.Namespace) -> None:
    from hoic.render.video import (
        Layout,
        RenderConfig,
        View,
        parse_frame_range,
        render_comparison,
        render_strip,
    )

    config = RenderConfig(
        width=args.width, height=args.height, view=View(args.view), layout=Layout(args.layout)
    )
    out = args.out.with_suffix(".png") if args.png and not args.out.is_dir() else args.out
    check_suffix(out, ".png" if args.png else ".mp4")
    frames = parse_frame_range(args.frames) if args.frames else None
    sequences = [args.input, *args.compare]
    if args.png:
        path = render_strip(sequences, out, args.labels, frames, args.count, config)
    else:
        path = render_comparison(sequences, args.out, args.labels, frames, config, progress=True)
    print(f"wrote {path}")


_VIEW_ERRORS = {
    "tip_err_mm": "fingertip error (mm)",
    "obj_pos_err_mm": "object position error (mm)",
    "obj_rot_err_deg": "object rotation error (deg)",
    "penetration_mm": "penetration (mm)",
}
"""The per-frame metrics (`hoic.evaluate.metrics.FrameMetrics`) that `hoic view` lists."""


def _view(args: argparse.Namespace) -> None:
    import dataclasses
    import time

    import numpy as np

    from hoic.data import load_sequence
    from hoic.data.sequence import POSE_FIELDS
    from hoic.evaluate.metrics import MetricsConfig, evaluate_sequence, ground_truth_of
    from hoic.render.view import Viewer

    # every file is read and checked before the server starts
    sequences = {path: load_sequence(path) for path in dict.fromkeys(args.files)}
    truths = {
        path: ground_truth_of(s)
        for path, s in sequences.items()
        if all(name in s.gt for name in POSE_FIELDS)
    }
    stems = [path.stem for path in sequences]
    with Viewer(args.host, args.port) as viewer:
        for path, sequence in sequences.items():
            # a refinement carries no truth: its input's, where one of the files is its input
            truth = truths.get(path) or next(
                (
                    t
                    for t in truths.values()
                    if t.object == sequence.object and t.num_frames == sequence.num_frames
                ),
                None,
            )
            frames = evaluate_sequence(sequence, truth, MetricsConfig(render_iou=False)).frames
            errors = {
                label: getattr(frames, key)
                for key, label in _VIEW_ERRORS.items()
                if np.isfinite(getattr(frames, key)).any()
            }
            name = path.stem if stems.count(path.stem) == 1 else str(path)
            viewer.add_sequence(name, dataclasses.replace(sequence, gt={}), truth, errors)
        count = f"{len(sequences)} sequence{'' if len(sequences) == 1 else 's'}"
        try:
            print(f"viewing {count} at {viewer.url} (Ctrl-C stops)", flush=True)
            while True:
                # Timed: Python runs a signal's handler in the main thread when it next runs
                # bytecode, and a SIGINT that lands on one of the server's threads would never
                # end an untimed wait.
                time.sleep(0.2)
        except KeyboardInterrupt:
            print("stopped")


def _train(args: argparse.Namespace) -> None:
    from dataclasses import replace

    from hoic.train import Backend, TrainConfig
    from hoic.train.trainer import preset_config, read_config_file, stored_run_config, train

    config = read_config_file(args.config) if args.config else None
    if args.preset:
        config = preset_config(args.preset)
    given = (args.samples, args.workers, args.backend)
    if not args.resume or any(value is not None for value in given):
        if config is None:  # a resumed run changes its own config, a new one the defaults
            config = stored_run_config(args.out)[1] if args.resume else TrainConfig()
        if args.samples is not None:
            config = replace(config, samples=args.samples)
        if args.workers is not None:
            config = replace(config, workers=args.workers)
        if args.backend:
            config = replace(config, backend=Backend(args.backend), ray_address=args.address)

    def announce(run: Path) -> None:
        print(f"run folder: {run}; progress.csv and TensorBoard logs: tensorboard --logdir {run}")

    if args.resume:
        from hoic.train.checkpoint import latest_checkpoint

        last = latest_checkpoint(args.out)
        if last is not None:
            print(f"resuming from {last} (a later, unfinished iteration is collected anew)")
    result = train(args.object, args.data, args.out, config, resume=args.resume, on_start=announce)
    if result.interrupted is None:
        print(
            f"done: {result.iterations} iterations, {result.samples:,} samples; "
            f"checkpoint {result.checkpoint}"
        )
        return
    print(
        f"interrupted by {result.interrupted.name} after {result.iterations} iterations "
        f"({result.samples:,} samples); checkpoint {result.checkpoint}; continue with: hoic "
        f"train --object {args.object} --data {args.data} --out {args.out} --resume",
        file=sys.stderr,
    )
    raise SystemExit(128 + int(result.interrupted))


def _policy_export(args: argparse.Namespace) -> None:
    from hoic.train.export import export_policy

    tensors, meta = export_policy(args.run, args.out)
    print(f"wrote {tensors} and {meta}")


def _policy_info(args: argparse.Namespace) -> None:
    from hoic.policy import describe_policy

    print(describe_policy(args.policy))


def _experiment_ablation(args: argparse.Namespace) -> None:
    import importlib

    from hoic.experiments.ablation import AblationConfig, run_ablation

    module = importlib.import_module(f"hoic.experiments.{args.experiment_command}")
    config = AblationConfig(object_name=args.object, budget=args.budget, workers=args.workers)
    variants = tuple(args.variants.split(",")) if args.variants else None
    run_ablation(module.ABLATION, config, args.out, data=args.data, variants=variants)
    print(f"wrote {args.out / 'report.md'} (its figures beside it) and results.json")


def _experiment_table2(args: argparse.Namespace) -> None:
    from hoic.experiments.table2 import Table2Config, run_table2, table2_markdown

    config = Table2Config(
        objects=tuple(args.objects.split(",")),
        iou_scale=args.iou_scale,
        workers=args.workers,
        split=args.split,
    )
    results = run_table2(config, args.out, policies=args.policies, data=args.data)
    print(table2_markdown(results["objects"]))
    print(f"wrote {args.out / 'table2.md'}, {args.out / 'results.json'}")


def _experiment_ceiling(args: argparse.Namespace) -> None:
    from hoic.experiments.ceiling import CANDIDATES, MODES, CeilingConfig, run_ceiling

    config = CeilingConfig(
        objects=tuple(args.objects.split(",")),
        split=args.split,
        seconds=args.seconds,
        candidates=tuple(args.candidates.split(",")) if args.candidates else tuple(CANDIDATES),
        modes=tuple(args.modes.split(",")) if args.modes else tuple(MODES),
        workers=args.workers,
    )
    run_ceiling(config, args.out, args.data)
    print((args.out / "ceiling.md").read_text(encoding="utf-8"))
    print(f"wrote {args.out / 'ceiling.md'}, {args.out / 'results.json'}")


def _experiment_keypoints(args: argparse.Namespace) -> None:
    from hoic.experiments.keypoints import KeypointsConfig, run_keypoints

    config = KeypointsConfig(
        objects=tuple(args.objects.split(",")),
        refine=not args.no_refine,
        refine_draws=args.draws,
        frames=args.frames,
        workers=args.workers,
    )
    run_keypoints(config, args.out, data=args.data)
    print((args.out / "keypoints.md").read_text(encoding="utf-8"))
    print(f"wrote {args.out / 'keypoints.md'}, {args.out / 'results.json'}")


def _keypoint_file_options(parser: argparse.ArgumentParser, source: str, out: str) -> None:
    """The options shared by `data import` and `data export`."""
    layouts = "mediapipe21, openpose21, mano21, openxr26, tips6, or a layout .json"
    parser.add_argument("input", type=Path, help=source)
    parser.add_argument("--layout", required=True, help=f"keypoint layout: {layouts}")
    parser.add_argument("--out", required=True, type=Path, help=out)
    parser.add_argument("--units", default="m", choices=("m", "cm", "mm"), help="length unit")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing --out")


def _add_generation_options(parser: argparse.ArgumentParser) -> None:
    """The options shared by `data synth` and `data benchmark`."""
    parser.add_argument("--seed", type=int, default=0, help="seed of the run")
    parser.add_argument("--preset", default="default", choices=("light", "default", "heavy"))
    parser.add_argument(
        "--workers", type=positive_int, help="worker processes (default: all cores)"
    )
    parser.add_argument("--out", required=True, type=Path, help="output folder")
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="regenerate every file (by default, files an earlier run wrote with the same seed "
        "and settings are kept, so an interrupted run resumes)",
    )


def _max_frames_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--max-frames",
        type=positive_int,
        default=MAX_FRAMES,
        help=f"refuse longer sequences (default {MAX_FRAMES:,}: 2 h at 30 Hz; raise it where "
        "the memory allows)",
    )


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hoic",
        description="Physically plausible hand-object motion from noisy kinematic tracking.",
    )
    parser.add_argument("--version", action="version", version=f"hoic {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress details")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def add(
        group: argparse._SubParsersAction, name: str, handler: Callable, help_text: str
    ) -> argparse.ArgumentParser:
        sub = group.add_parser(name, help=help_text, description=help_text)
        sub.set_defaults(handler=handler)
        return sub

    assets = commands.add_parser("assets", help="hand and object assets")
    assets_commands = assets.add_subparsers(dest="assets_command", required=True, metavar="ACTION")
    hand = add(assets_commands, "hand", _assets_hand, "write the 26-DoF hand as MJCF")
    hand.add_argument("--out", required=True, type=Path, help="output .xml file")
    imp = add(
        assets_commands,
        "import",
        _assets_import,
        "import an OBJ/STL/PLY mesh as an object (repair, inertia, CoACD convex decomposition)",
    )
    imp.add_argument("mesh", type=Path, help="mesh file (.obj, .stl, .ply)")
    imp.add_argument("--name", required=True, help="object name, e.g. mug (lowercase, digits, _)")
    imp.add_argument("--mass", required=True, type=positive_float, help="object mass in kg")
    imp.add_argument("--scale", type=positive_float, default=1.0, help="uniform scale after units")
    imp.add_argument(
        "--units", choices=("m", "mm"), default="m", help="length unit of the mesh file"
    )
    imp.add_argument(
        "--max-faces",
        type=positive_int,
        default=200_000,
        help="refuse meshes with more faces (default 200,000; decimate large scans first)",
    )
    add(assets_commands, "list", _assets_list, "list built-in and imported objects")

    data = commands.add_parser("data", help="sequence files (hoic.sequence/1)")
    data_commands = data.add_subparsers(dest="data_command", required=True, metavar="ACTION")
    validate = add(
        data_commands, "validate", _data_validate, "check a sequence file and print a summary"
    )
    validate.add_argument("file", type=Path, help="sequence .npz file")
    _max_frames_option(validate)
    synth = add(
        data_commands,
        "synth",
        _data_synth,
        "simulate ground-truth sequences and corrupt them with the tracker model",
    )
    synth.add_argument("--object", required=True, help="object name (see `hoic assets list`)")
    synth.add_argument("--split", required=True, choices=("train", "val", "test"))
    synth.add_argument("--minutes", required=True, type=positive_float, help="total length (min)")
    synth.add_argument(
        "--duration", type=positive_float, default=60.0, help="length of each sequence (s)"
    )
    _add_generation_options(synth)
    bench = add(
        data_commands,
        "benchmark",
        _data_benchmark,
        "write the default synthetic benchmark (box, bottle, banana; train, val, test)",
    )
    _add_generation_options(bench)
    add(data_commands, "bundled", _data_bundled, "print the paths of the bundled test sequences")
    plot = add(
        data_commands,
        "plot",
        _data_plot,
        "plot root, fingertip and object trajectories of a sequence (input vs ground truth)",
    )
    plot.add_argument("file", type=Path, help="sequence .npz file")
    plot.add_argument("--out", required=True, type=Path, help="output .png file")
    imported = add(
        data_commands,
        "import",
        _data_import,
        "fit hoic's hand to a tracker's keypoints and object poses (.npz, .json, .csv)",
    )
    _keypoint_file_options(imported, "tracker file (see docs/retarget.md)", "output sequence .npz")
    imported.add_argument("--object", required=True, help="object name (see `hoic assets list`)")
    imported.add_argument(
        "--object-units", choices=("m", "cm", "mm"), help="the object poses' (default --units)"
    )
    imported.add_argument(
        "--quat-order", choices=("wxyz", "xyzw"), help="order of object_quat (.npz, .json)"
    )
    imported.add_argument("--hand-scale", type=positive_float, help="default: from bone lengths")
    imported.add_argument("--mirror", action="store_true", help="mirror a left hand into a right")
    imported.add_argument(
        "--smoothing-window",
        type=positive_int,
        default=9,
        help="Savitzky-Golay window over jittery keypoint tracks (odd frames; 1: none; default 9)",
    )
    imported.add_argument(
        "--palm-window",
        type=positive_int,
        default=21,
        help="Savitzky-Golay window over the palm orientations fitted to smoothed keypoints, "
        "the fingers then refitted (odd frames; 1: none; default 21)",
    )
    imported.add_argument("--report", type=Path, help="write the fit report as JSON here")
    exported = add(
        data_commands,
        "export",
        _data_export,
        "write a sequence's hand as keypoints of a layout and its object poses",
    )
    _keypoint_file_options(exported, "sequence .npz (e.g. a refinement)", "output .npz/.json/.csv")
    exported.add_argument("--quat-order", default="wxyz", choices=("wxyz", "xyzw"))

    scene = add(commands, "scene", _scene, "render the scene of an object offscreen to a PNG")
    scene.add_argument("--object", required=True, help="object name (see `hoic assets list`)")
    scene.add_argument("--png", required=True, type=Path, help="output .png file")

    audit = add(
        commands,
        "audit",
        _audit,
        "physics audit of a sequence: residual wrench, contacts, penetration, smoothness",
    )
    audit.add_argument("file", type=Path, help="sequence .npz file (hoic.sequence/1)")
    audit.add_argument("--json", type=Path, help="write the summary as JSON here")
    audit.add_argument("--plot", type=Path, help="write a PNG of the residuals over time here")

    refine = add(
        commands,
        "refine",
        _refine,
        "refine a kinematic sequence with a trained policy (physically plausible motion)",
    )
    method = refine.add_mutually_exclusive_group(required=True)
    method.add_argument(
        "--policy", help="exported policy (hoic policy export), or a bundled object's name: box"
    )
    method.add_argument(
        "--pd-only", action="store_true", help="no policy: PD tracking of the input (a baseline)"
    )
    refine.add_argument("--input", required=True, type=Path, help="kinematic .npz sequence")
    refine.add_argument("--out", required=True, type=Path, help="output .npz (hoic.sequence/1)")
    refine.add_argument(
        "--as-object",
        metavar="NAME",
        help="refine a sequence of another object (e.g. an imported scan of the box) with the "
        "policy of NAME, the policy's object (e.g. box); its own geometry is simulated",
    )
    refine.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an existing --out that is not a refined sequence",
    )
    _max_frames_option(refine)

    evaluate = add(
        commands,
        "evaluate",
        _evaluate,
        "compare a refinement with its input (and baselines): table, per-frame plots, video",
    )
    evaluate.add_argument("--input", required=True, type=Path, help="kinematic input .npz")
    evaluate.add_argument("--refined", required=True, type=Path, help="its refinement .npz")
    evaluate.add_argument("--out", required=True, type=Path, help="report folder")
    evaluate.add_argument(
        "--baselines", action="store_true", help="also evaluate smoothing and PD-only tracking"
    )
    evaluate.add_argument("--no-video", action="store_true", help="skip compare.mp4")
    _max_frames_option(evaluate)
    evaluate.add_argument(
        "--iou-scale",
        type=positive_float,
        default=0.5,
        help="IoU mask resolution relative to the camera",
    )

    render = add(
        commands,
        "render",
        _render,
        "render sequences of one object into a comparison video (mp4) or a still strip (PNG)",
    )
    render.add_argument("--input", required=True, type=Path, help="sequence .npz file")
    render.add_argument(
        "--compare", nargs="+", default=[], type=Path, help="sequence files to compare with it"
    )
    render.add_argument(
        "--out", required=True, type=Path, help="output .mp4 file (with --png: its .png twin)"
    )
    render.add_argument("--labels", nargs="+", help="one label per file (default: file names)")
    render.add_argument(
        "--view",
        choices=("camera", "side", "both"),
        default="camera",
        help="the tracker camera, an orbit camera beside the object, or both (one row each)",
    )
    render.add_argument(
        "--layout",
        choices=("side-by-side", "ghost"),
        default="side-by-side",
        help="one panel per file, or the compared files drawn over the input, semi-transparent",
    )
    render.add_argument("--frames", help="frames a:b (a to b - 1; default: all)")
    render.add_argument("--png", action="store_true", help="write a still strip PNG instead")
    render.add_argument(
        "--count", type=positive_int, default=5, help="frames in the strip (with --png)"
    )
    render.add_argument("--width", type=positive_int, default=640, help="panel width (px)")
    render.add_argument("--height", type=positive_int, default=480, help="panel height (px)")

    view = add(
        commands,
        "view",
        _view,
        "view sequences in the browser (3-D): input, refinement and ground truth, a timeline, "
        "contacts, forces and per-frame errors; serves until Ctrl-C",
    )
    view.add_argument(
        "files",
        nargs="+",
        type=Path,
        help="sequence .npz files (an input with gt_* fields and its refinements share the "
        "input's ground truth)",
    )
    view.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to serve on (default 127.0.0.1, this machine only; 0.0.0.0 for others)",
    )
    view.add_argument(
        "--port", type=int, default=8080, help="port (default 8080; the next free one if taken)"
    )

    training = add(commands, "train", _train, "train an imitation policy with PPO")
    training.add_argument("--object", required=True, help="object name")
    training.add_argument(
        "--data", required=True, type=Path, help="folder of kinematic .npz sequences"
    )
    settings = training.add_mutually_exclusive_group()
    settings.add_argument("--config", type=Path, help="JSON file of TrainConfig overrides")
    settings.add_argument(
        "--preset",
        help="bundled TrainConfig overrides by name: fidelity (the shipped policies' design; "
        "without it, the authors' settings)",
    )
    training.add_argument(
        "--samples", type=positive_int, help="total transitions (default 2,000,000)"
    )
    training.add_argument("--workers", type=positive_int, help="rollout workers (default 2)")
    training.add_argument("--out", type=Path, default=Path("runs/train"), help="run folder")
    training.add_argument("--resume", action="store_true", help="continue the run in --out")
    training.add_argument("--backend", choices=("local", "ray"), help="where workers run")
    training.add_argument("--address", help="Ray cluster address (with --backend ray)")

    policy = commands.add_parser("policy", help="exported inference policies")
    policy_commands = policy.add_subparsers(dest="policy_command", required=True, metavar="ACTION")
    export = add(policy_commands, "export", _policy_export, "export a run's policy")
    export.add_argument("run", type=Path, help="training run folder")
    export.add_argument("--out", required=True, type=Path, help="output name (no suffix)")
    info = add(policy_commands, "info", _policy_info, "describe an exported policy")
    info.add_argument("policy", type=Path, help="policy .json or .safetensors")

    add_stream_commands(commands, add, _max_frames_option)

    experiment = commands.add_parser("experiment", help="the paper's experiments and ours")
    experiment_commands = experiment.add_subparsers(
        dest="experiment_command", required=True, metavar="EXPERIMENT"
    )
    ablations = {  # the modules of hoic.experiments that define an ABLATION
        "physics": "paper vs grounded physics reward, with and without compensation decay",
        "table1": "look-ahead ablation (paper Table 1): N = 1, 5, 10 future frames",
        "table3": "contact-model ablation (paper Table 3): none, point, surface",
        "fig5": "compensation ablation (paper Fig. 5): none, always on, decaying",
        "tracking": "tracking fixes: lead PD targets, sharper object kernels",
    }
    for name, help_text in ablations.items():
        ablation = add(experiment_commands, name, _experiment_ablation, help_text)
        ablation.add_argument("--object", default="box", help="object (default box)")
        ablation.add_argument(
            "--budget",
            type=positive_int,
            default=1_500_000,
            help="samples per run (default 1,500,000)",
        )
        ablation.add_argument(
            "--workers", type=positive_int, default=2, help="rollout workers (default 2)"
        )
        ablation.add_argument(
            "--data", type=Path, help="kinematic training clips (default: written)"
        )
        ablation.add_argument(
            "--variants", help="comma-separated subset of the variants (default: all)"
        )
        ablation.add_argument(
            "--out", type=Path, default=Path(f"runs/{name}"), help=f"output folder (runs/{name})"
        )
    table2 = add(
        experiment_commands,
        "table2",
        _experiment_table2,
        "paper Table 2: each object's policy on its test sequences, with the baselines",
    )
    table2.add_argument(
        "--objects",
        default=",".join(BUILTIN_OBJECTS),
        help="comma-separated objects (default: the built-in ones)",
    )
    table2.add_argument(
        "--policies", type=Path, help="folder of OBJECT.json + .safetensors (default: bundled)"
    )
    table2.add_argument(
        "--data",
        "--sequences",
        type=Path,
        help="benchmark folder (its OBJECT/test splits) or folder of OBJECT_*.npz test "
        "sequences (default: the bundled test set)",
    )
    table2.add_argument(
        "--split",
        default="test",
        help="the split of a benchmark folder (default test; val to tune)",
    )
    table2.add_argument(
        "--iou-scale",
        type=positive_float,
        default=0.5,
        help="IoU mask resolution relative to the camera",
    )
    table2.add_argument(
        "--workers",
        type=positive_int,
        default=2,
        help="processes, one test sequence each (default 2)",
    )
    table2.add_argument(
        "--out", type=Path, default=Path("runs/table2"), help="output folder (runs/table2)"
    )

    ceiling = add(
        experiment_commands,
        "ceiling",
        _experiment_ceiling,
        "oracle tracking of the ground truth in each candidate physics of the refinement",
    )
    ceiling.add_argument(
        "--data", required=True, type=Path, help="benchmark folder (hoic data benchmark --out)"
    )
    ceiling.add_argument("--split", default="val", help="benchmark split (default val)")
    ceiling.add_argument(
        "--objects",
        default=",".join(BUILTIN_OBJECTS),
        help="comma-separated objects (default: the built-in ones)",
    )
    ceiling.add_argument(
        "--seconds", type=positive_float, help="only the first SECONDS of each sequence"
    )
    ceiling.add_argument("--candidates", help="comma-separated candidates (default: all)")
    ceiling.add_argument("--modes", help="comma-separated oracles: pd, replay (default both)")
    ceiling.add_argument("--workers", type=positive_int, default=2, help="processes (default 2)")
    ceiling.add_argument(
        "--out", type=Path, default=Path("runs/ceiling"), help="output folder (runs/ceiling)"
    )

    keypoints = add(
        experiment_commands,
        "keypoints",
        _experiment_keypoints,
        "import the ground truth's keypoints in each layout and noise level; refine one",
    )
    keypoints.add_argument(
        "--data", type=Path, help="benchmark or sequence folder (default: the bundled test set)"
    )
    keypoints.add_argument(
        "--objects", default=",".join(BUILTIN_OBJECTS), help="comma-separated objects"
    )
    keypoints.add_argument("--frames", type=positive_int, help="only the first FRAMES frames")
    keypoints.add_argument("--no-refine", action="store_true", help="skip the refined Table 2")
    keypoints.add_argument(
        "--draws",
        type=positive_int,
        default=3,
        help="noise draws of the refined import, averaged (default 3)",
    )
    keypoints.add_argument("--workers", type=positive_int, default=2, help="processes (default 2)")
    keypoints.add_argument(
        "--out", type=Path, default=Path("runs/keypoints"), help="output folder (runs/keypoints)"
    )

    demo = add(
        commands, "demo", _demo, "refine and evaluate each bundled test sequence (make demo)"
    )
    demo.add_argument("--out", type=Path, default=Path("demo-output"), help="output folder")
    demo.add_argument(
        "--objects", default=",".join(BUILTIN_OBJECTS), help="comma-separated objects"
    )
    demo.add_argument(
        "--workers", type=positive_int, default=3, help="worker processes (default 3)"
    )
    demo.add_argument(
        "--frames", type=positive_int, help="only the first FRAMES frames of each sequence"
    )
    demo.add_argument("--no-video", action="store_true", help="skip compare.mp4")
    demo.add_argument("--policies", type=Path, help="folder of OBJECT policies (default: bundled)")
    return parser


_EXTRAS = {
    "torch": "train",
    "tensorboard": "train",
    "threadpoolctl": "train",
    "ray": "cluster",
    "stable_baselines3": "bench",
    "torchrl": "bench",
}
"""The optional dependencies by top-level module, and the extra that installs each."""


def main(argv: Sequence[str] | None = None) -> int:
    """Runs the `hoic` command; returns the exit status."""
    # Offscreen rendering without a display; must happen before mujoco is imported.
    os.environ.setdefault("MUJOCO_GL", "egl")
    args = _build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    try:
        args.handler(args)
    except HoicError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except ModuleNotFoundError as err:
        extra = _EXTRAS.get((err.name or "").split(".")[0])
        if extra is None:
            raise
        print(
            f"error: this command needs {err.name}, part of hoic's {extra!r} extra; install "
            f"it with: pip install 'hoic[{extra}]'",
            file=sys.stderr,
        )
        return 2
    except OSError as err:  # an output that cannot be written, a full disk
        print(f"error: {err.strerror or err}: {err.filename or ''}".rstrip(": "), file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
