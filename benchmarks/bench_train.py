"""Throughput of the whole training loop against the simulator's limit, in one run.

The training side runs `hoic.train.train` on the box (the first bundled test sequence's tracker
input, ground truth stripped) with the default config for `--iterations` iterations and reports
transitions per second of the loop itself (collection by the workers, batch assembly, GAE and
the PPO update; the workers' start-up before the first iteration is excluded and printed apart).

The limit: `workers` processes at once, each stepping the same scene 15 substeps per sample
from states recorded along a random-policy rollout of the same env (`mj_setState`, then
`mj_step(nstep=15)`), summed over the processes. It is measured before and after training and
averaged.

    python benchmarks/bench_train.py [--iterations 3] [--json OUT] [--hidden 512 256]
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import multiprocessing as mp
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from hoic.data import load_sequence, save_sequence
from hoic.data.bundled import bundled_sequences
from hoic.envs import HOImitationEnv
from hoic.io_utils import write_text_atomic
from hoic.train import TrainConfig
from hoic.train.trainer import train

_STATE = mujoco.mjtState.mjSTATE_INTEGRATION


def _record_states(object_name: str, steps: int) -> np.ndarray:
    """States of a random-policy rollout (Gaussian actions, std 0.1) of the imitation env."""
    seq = dataclasses.replace(load_sequence(bundled_sequences(object_name)[0]), gt={})
    env = HOImitationEnv(object_name, [seq])
    model, data = env.scene.model, env.scene.data
    states = np.empty((steps, mujoco.mj_stateSize(model, _STATE)))
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    for k in range(steps):
        mujoco.mj_getState(model, data, states[k], _STATE)
        *_, terminated, truncated, _ = env.step(np.clip(rng.normal(0, 0.1, 32), -1, 1))
        if terminated or truncated:
            env.reset()
    return states


def _step_states(object_name: str, states: np.ndarray, queue: mp.Queue) -> None:
    seq = dataclasses.replace(load_sequence(bundled_sequences(object_name)[0]), gt={})
    env = HOImitationEnv(object_name, [seq])
    model = env.scene.model
    data = mujoco.MjData(model)
    for state in states[:50]:  # warm-up
        mujoco.mj_setState(model, data, state, _STATE)
        mujoco.mj_step(model, data, nstep=15)
    seconds = 0.0
    for state in states:
        mujoco.mj_setState(model, data, state, _STATE)
        tic = time.perf_counter()
        mujoco.mj_step(model, data, nstep=15)
        seconds += time.perf_counter() - tic
    queue.put(len(states) / seconds)


def simulator_limit(object_name: str, states: np.ndarray, processes: int) -> float:
    """Samples/s of `processes` concurrent processes doing nothing but the simulation."""
    context = mp.get_context("spawn")
    queue = context.Queue()
    workers = [
        context.Process(target=_step_states, args=(object_name, states, queue))
        for _ in range(processes)
    ]
    for w in workers:
        w.start()
    rates = [queue.get() for _ in workers]
    for w in workers:
        w.join()
    return float(sum(rates))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=3, help="training iterations")
    parser.add_argument("--hidden", type=int, nargs="*", help="policy and value widths")
    parser.add_argument("--json", default=None, help="write the results to this file")
    args = parser.parse_args()
    object_name = "box"
    config = TrainConfig()
    if args.hidden:
        hidden = tuple(args.hidden)
        ppo = dataclasses.replace(config.ppo, policy_hidden=hidden, value_hidden=hidden)
        config = dataclasses.replace(config, ppo=ppo)
    config = dataclasses.replace(config, samples=args.iterations * config.batch_size)
    states = _record_states(object_name, 3000)
    before = simulator_limit(object_name, states, config.workers)
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "data"
        seq = dataclasses.replace(load_sequence(bundled_sequences(object_name)[0]), gt={})
        save_sequence(seq, data / "box_input.npz")
        tic = time.perf_counter()
        result = train(object_name, data, Path(tmp) / "run", config, progress=False)
        total = time.perf_counter() - tic
        with open(Path(tmp) / "run" / "progress.csv", newline="") as f:
            rows = list(csv.DictReader(f))
    after = simulator_limit(object_name, states, config.workers)
    loop_s = float(rows[-1]["wall_s"])
    samples_per_s = result.samples / loop_s
    limit = 0.5 * (before + after)
    out = {
        "object": object_name,
        "samples_per_s": samples_per_s,
        "sim_limit_per_s": limit,
        "ratio": samples_per_s / limit,
        "workers": config.workers,
        "envs_per_worker": config.envs_per_worker,
        "hidden": list(config.ppo.policy_hidden),
        "samples": result.samples,
        "iterations": result.iterations,
        "loop_s": loop_s,
        "startup_s": total - loop_s,
        "sim_limit_before": before,
        "sim_limit_after": after,
        "iteration_samples_per_s": [float(r["samples_per_s"]) for r in rows],
        "seconds_per_iteration": {
            phase: float(np.mean([float(r[f"time/{phase}_s"]) for r in rows]))
            for phase in ("collect", "batch", "update")
        },
    }
    print(
        f"box, {config.workers} workers × {config.envs_per_worker} envs, hidden "
        f"{config.ppo.policy_hidden}: training loop {samples_per_s:,.0f} samples/s "
        f"({result.samples:,} samples in {loop_s:.1f} s; start-up {total - loop_s:.1f} s)"
    )
    phases = ", ".join(f"{k} {v:.2f} s" for k, v in out["seconds_per_iteration"].items())
    print(f"per iteration: {phases}")
    print(
        f"simulator limit ({config.workers} processes): {limit:,.0f} samples/s "
        f"(before {before:,.0f}, after {after:,.0f}); ratio {samples_per_s / limit:.3f}"
    )
    if args.json:
        write_text_atomic(args.json, json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
