"""Refinement speed: offline frames per second on one core, and the streaming refiner's added
latency per frame (the time `push` takes, beyond waiting for the look-ahead), against the
paper's 8 ms/frame of policy inference and the simulator alone (stepping the same states).

The input is the first bundled box test sequence (its tracker input, 1,801 frames; the offline
time includes building the scene and the reference, and the median of `--repeats` runs is
reported). Without `--policy` an
untrained policy of the default architecture is used: the work per frame is the same, though it
loses the input (and resets) more often than a trained one; the number of resets is printed.

    python benchmarks/bench_refine.py [--policy P] [--frames N] [--repeats 3] [--json OUT]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from hoic.data import Sequence, load_sequence
from hoic.data.bundled import bundled_sequences
from hoic.envs.reference import Reference
from hoic.io_utils import write_json_atomic
from hoic.policy import Policy
from hoic.refine import RefinedFrame, StreamingRefiner, refine_sequence
from hoic.refine.control import ControlLoop, policy_actor
from hoic.refine.offline import run_loop
from hoic.scene.state import frame_state
from hoic.train import TrainConfig
from hoic.train.export import export_policy
from hoic.train.trainer import Trainer

PAPER_MS_PER_FRAME = 8.0


def _untrained_policy(folder: Path) -> Policy:
    Trainer("box", TrainConfig(), folder / "run", 617, 32).save()
    export_policy(folder / "run", folder / "box")
    return Policy.load(folder / "box")


def _simulator_fps(policy: Policy, sequence: Sequence) -> float:
    """Policy steps per second of the simulator alone (15 substeps per frame) from the states
    the refinement went through (recorded before each step, then stepped in a tight loop)."""
    loop = ControlLoop("box", policy.env_config, sequence.hand_scale, policy_actor(policy))
    model, data = loop.scene.model, loop.scene.data
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    states = []
    advance = loop.advance

    def recording_advance(reference: Reference) -> RefinedFrame:
        state = np.empty(mujoco.mj_stateSize(model, spec))
        mujoco.mj_getState(model, data, state, spec)
        states.append(state)
        return advance(reference)

    loop.advance = recording_advance
    run_loop(loop, sequence)
    seconds = 0.0
    for state in states:
        mujoco.mj_setState(model, data, state, spec)
        tic = time.perf_counter()
        mujoco.mj_step(model, data, nstep=policy.env_config.substeps)
        seconds += time.perf_counter() - tic
    return len(states) / seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", type=Path, help="exported box policy (default: untrained)")
    parser.add_argument("--frames", type=int, help="refine only the first N frames (default: all)")
    parser.add_argument("--repeats", type=int, default=3, help="offline runs (median reported)")
    parser.add_argument("--json", type=Path, help="write the results to this file")
    args = parser.parse_args()
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # one core
    sequence = load_sequence(bundled_sequences("box")[0]).slice_frames(0, args.frames)
    sequence = dataclasses.replace(sequence, gt={})
    with tempfile.TemporaryDirectory() as tmp:
        policy = Policy.load(args.policy) if args.policy else _untrained_policy(Path(tmp))
    refine_sequence(policy, sequence.slice_frames(0, 30))  # compile and warm up
    runs = []
    for _ in range(args.repeats):
        tic = time.perf_counter()
        offline = refine_sequence(policy, sequence)
        runs.append(sequence.num_frames / (time.perf_counter() - tic))
    offline_fps = float(np.median(runs))

    refiner = StreamingRefiner(policy, "box", hand_scale=sequence.hand_scale)
    latencies = []
    for t in range(sequence.num_frames):
        frame = frame_state(sequence, t)
        tic = time.perf_counter()
        out = refiner.push(frame, valid=bool(sequence.valid_mask[t]))
        elapsed = time.perf_counter() - tic
        if out:  # the pushes that emit a refined frame
            latencies.append(elapsed)
    refiner.flush()
    ms = np.array(latencies) * 1e3
    sim_fps = _simulator_fps(policy, sequence)
    result = {
        "offline_fps": offline_fps,
        "offline_fps_runs": runs,
        "stream_p50_ms": float(np.percentile(ms, 50)),
        "stream_p99_ms": float(np.percentile(ms, 99)),
        "stream_max_ms": float(ms.max()),
        "simulator_fps": sim_fps,
        "frames": sequence.num_frames,
        "lookahead": refiner.lookahead,
        "resets_offline": offline.num_resets,
        "resets_stream": refiner.resets,
        "policy": str(args.policy) if args.policy else "untrained",
        "paper_ms_per_frame": PAPER_MS_PER_FRAME,
    }
    print(
        f"offline: {offline_fps:,.0f} frames/s on one core (median of {len(runs)} runs: "
        f"{', '.join(f'{r:,.0f}' for r in runs)}; {sequence.num_frames} frames, "
        f"{offline.num_resets} resets); the simulator alone: {sim_fps:,.0f} steps/s "
        f"(ratio {offline_fps / sim_fps:.2f})"
    )
    print(
        f"streaming (look-ahead {refiner.lookahead}): added latency p50 "
        f"{result['stream_p50_ms']:.2f} ms, p99 {result['stream_p99_ms']:.2f} ms, max "
        f"{result['stream_max_ms']:.2f} ms per frame (paper: {PAPER_MS_PER_FRAME:.0f} ms/frame "
        "of policy inference)"
    )
    if args.json:
        write_json_atomic(args.json, result, indent=2)


if __name__ == "__main__":
    main()
