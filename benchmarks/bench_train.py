"""Throughput of the whole training loop against the simulator's limit, on two paths in one run.

The training side runs `--iterations` iterations of the default config on the box (the first
bundled test sequence's tracker input, ground truth stripped) through the trainer's own
`run_iteration` and reports transitions per second of the loop (collection by the workers,
batch assembly with GAE, the PPO update; the workers' start-up is excluded and printed apart).

The limit: `workers` persistent processes stepping, all at once, the same scene 15 substeps per
sample from states recorded along a random-policy rollout of the same env (`mj_setState`, then
`mj_step(nstep=15)`), summed over the processes. It is measured before the first iteration,
between iterations and after the last, and each iteration is compared with the mean of the
limits right before and after it (this machine's speed drifts by ±15 % within minutes); the
reported ratio is the median over iterations.

Two paths are measured one after the other, each in its own process:

- ``ratio``: this machine as it is, the update's arithmetic chosen by `Precision.AUTO`
  (bfloat16 where the CPU multiplies bfloat16 natively: AMX or AVX512-BF16);
- ``ratio_no_amx``: the path of a CPU with neither: a float32 update, and oneDNN, MKL, OpenBLAS
  and numba limited to AVX2 (`portable.PORTABLE_ENV`), as on a laptop or an older server.

    python benchmarks/bench_train.py [--iterations 5] [--json OUT] [--hidden 512 256]
        [--envs-per-worker 8] [--epochs N] [--minibatches N] [--paths native portable]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import multiprocessing as mp
import os
import subprocess
import sys
import tempfile
import time
from multiprocessing.connection import Connection
from pathlib import Path

import mujoco
import numpy as np

from hoic.data import load_sequence, save_sequence
from hoic.data.bundled import bundled_sequences
from hoic.envs import HOImitationEnv
from hoic.io_utils import write_json_atomic
from hoic.train import Precision, TrainConfig
from hoic.train.trainer import ImitationEnvFactory, Trainer, load_training_data
from hoic.train.workers import start_pool
from portable import PORTABLE_ENV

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


def _limit_process(object_name: str, states: np.ndarray, connection: Connection) -> None:
    """Steps the recorded states on every request and answers with its samples/s."""
    seq = dataclasses.replace(load_sequence(bundled_sequences(object_name)[0]), gt={})
    model = HOImitationEnv(object_name, [seq]).scene.model
    data = mujoco.MjData(model)
    while connection.recv():
        seconds = 0.0
        for state in states:
            mujoco.mj_setState(model, data, state, _STATE)
            tic = time.perf_counter()
            mujoco.mj_step(model, data, nstep=15)
            seconds += time.perf_counter() - tic
        connection.send(len(states) / seconds)


class SimulatorLimit:
    """`processes` persistent processes that, on each call, step the recorded states at once;
    the call returns their summed samples/s."""

    def __init__(self, object_name: str, states: np.ndarray, processes: int) -> None:
        context = mp.get_context("spawn")
        self._connections, self._processes = [], []
        for _ in range(processes):
            parent, child = context.Pipe()
            process = context.Process(target=_limit_process, args=(object_name, states, child))
            process.start()
            self._connections.append(parent)
            self._processes.append(process)
        self()  # warm-up

    def __call__(self) -> float:
        for c in self._connections:
            c.send(True)
        return float(sum(c.recv() for c in self._connections))

    def close(self) -> None:
        for c in self._connections:
            c.send(False)
        for p in self._processes:
            p.join()


def _config(args: argparse.Namespace, precision: Precision) -> TrainConfig:
    config = TrainConfig()
    ppo = dataclasses.replace(config.ppo, precision=precision)
    if args.hidden:
        ppo = dataclasses.replace(
            ppo, policy_hidden=tuple(args.hidden), value_hidden=tuple(args.hidden)
        )
    if args.epochs:
        ppo = dataclasses.replace(ppo, epochs=args.epochs)
    if args.minibatches:
        ppo = dataclasses.replace(ppo, minibatches=args.minibatches)
    config = dataclasses.replace(config, ppo=ppo)
    if args.envs_per_worker:
        config = dataclasses.replace(config, envs_per_worker=args.envs_per_worker)
    return config


def measure(config: TrainConfig, iterations: int) -> dict:
    """Runs `iterations` training iterations of `config` between limit measurements."""
    object_name = "box"
    states = _record_states(object_name, 2000)
    limit = SimulatorLimit(object_name, states, config.workers)
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "data"
        seq = dataclasses.replace(load_sequence(bundled_sequences(object_name)[0]), gt={})
        save_sequence(seq, data / "box_input.npz")
        sequences = load_training_data(object_name, data)
        factory = ImitationEnvFactory(object_name, sequences, config.env)
        trainer = Trainer(object_name, config, Path(tmp) / "run", 617, 32)
        tic = time.perf_counter()
        pool = start_pool(factory, config)
        startup = time.perf_counter() - tic
        limits, rows = [], []
        try:
            for _ in range(iterations):
                limits.append(limit())
                rows.append(trainer.run_iteration(pool))
            limits.append(limit())
        finally:
            pool.close()
            limit.close()
    loop_s = sum(r["time/collect_s"] + r["time/batch_s"] + r["time/update_s"] for r in rows)
    samples = int(sum(r["steps"] for r in rows))
    # each iteration against the mean of the limits measured right before and after it
    around = [0.5 * (limits[i] + limits[i + 1]) for i in range(len(rows))]
    ratios = [r["samples_per_s"] / a for r, a in zip(rows, around, strict=True)]
    return {
        "precision": str(trainer.update.dtype).removeprefix("torch."),
        "samples_per_s": samples / loop_s,
        "sim_limit_per_s": float(np.mean(limits)),
        "ratio": float(np.median(ratios)),
        "samples": samples,
        "iterations": len(rows),
        "loop_s": loop_s,
        "startup_s": startup,
        "sim_limits": limits,
        "iteration_samples_per_s": [r["samples_per_s"] for r in rows],
        "iteration_ratios": ratios,
        "seconds_per_iteration": {
            phase: float(np.mean([r[f"time/{phase}_s"] for r in rows]))
            for phase in ("collect", "batch", "update")
        },
        # core-seconds per iteration that the faster workers waited for the slowest
        "worker_wait_s": float(np.mean([r["time/worker_wait_s"] for r in rows])),
    }


def _measure_in_process(args: argparse.Namespace, path: str) -> dict:
    """`measure` in a fresh interpreter (the ISA limits must be set before the libraries load)."""
    env = os.environ | (PORTABLE_ENV if path == "portable" else {})
    command = [sys.executable, __file__, "--child", path, "--iterations", str(args.iterations)]
    for flag in ("hidden", "envs_per_worker", "epochs", "minibatches"):
        value = getattr(args, flag)
        if value:
            command += [f"--{flag.replace('_', '-')}", *map(str, np.atleast_1d(value))]
    done = subprocess.run(command, env=env, check=True, capture_output=True, text=True)
    return json.loads(done.stdout.splitlines()[-1])


def _print_path(name: str, config: TrainConfig, result: dict) -> None:
    print(
        f"{name} ({result['precision']} update): {config.workers} workers × "
        f"{config.envs_per_worker} envs, hidden {config.ppo.policy_hidden}, "
        f"{config.ppo.epochs} epochs × {config.ppo.minibatches} minibatches: "
        f"{result['samples_per_s']:,.0f} samples/s ({result['samples']:,} samples in "
        f"{result['loop_s']:.1f} s; worker start-up {result['startup_s']:.1f} s)"
    )
    phases = ", ".join(f"{k} {v:.2f} s" for k, v in result["seconds_per_iteration"].items())
    print(f"  per iteration: {phases} (workers waiting {result['worker_wait_s']:.2f} core-s)")
    print(
        "  simulator limit between iterations: "
        + ", ".join(f"{x:,.0f}" for x in result["sim_limits"])
        + " samples/s; ratio per iteration: "
        + ", ".join(f"{r:.3f}" for r in result["iteration_ratios"])
    )
    print(f"  ratio (median over iterations): {result['ratio']:.3f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=5, help="training iterations per path")
    parser.add_argument("--hidden", type=int, nargs="*", help="policy and value widths")
    parser.add_argument("--envs-per-worker", type=int, help="envs each worker steps")
    parser.add_argument("--epochs", type=int, help="PPO epochs per iteration")
    parser.add_argument("--minibatches", type=int, help="PPO minibatches per epoch")
    parser.add_argument(
        "--paths", nargs="+", choices=("native", "portable"), default=["native", "portable"]
    )
    parser.add_argument("--json", default=None, help="write the results to this file")
    parser.add_argument("--child", choices=("native", "portable"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    precision = {"native": Precision.AUTO, "portable": Precision.FLOAT32}
    if args.child:
        print(json.dumps(measure(_config(args, precision[args.child]), args.iterations)))
        return
    results = {path: _measure_in_process(args, path) for path in args.paths}
    config = _config(args, Precision.AUTO)
    out: dict = {
        "object": "box",
        "workers": config.workers,
        "envs_per_worker": config.envs_per_worker,
        "hidden": list(config.ppo.policy_hidden),
        "epochs": config.ppo.epochs,
        "minibatches": config.ppo.minibatches,
        "portable_env": PORTABLE_ENV,
    }
    for path, result in results.items():
        suffix = "" if path == "native" else "_no_amx"
        out.update({f"{key}{suffix}": value for key, value in result.items()})
        _print_path(
            "native path" if path == "native" else "portable path (no AMX/AVX-512)",
            config,
            result,
        )
    if args.json:
        write_json_atomic(args.json, out, indent=2)


if __name__ == "__main__":
    main()
