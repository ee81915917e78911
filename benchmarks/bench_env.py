"""Throughput of the imitation env against the bare simulator, side by side, on one core.

For every built-in object the env runs a fixed random policy (Gaussian actions, std 0.1 in
action units, seed 0; the authors' exploration noise) on the first bundled test sequence's
tracker input, restarting episodes as they end. Right after every env step, the bare simulator
steps the same model `substeps` times from the state that step started from (`mj_setState`,
then `mj_step(nstep=substeps)`; only the stepping is timed), so both see the same
states and the same machine load. Medians over rounds are reported, with the env's time per
phase (simulation, contacts, QP, observation, reward, and the rest: action, info, Python).

    python benchmarks/bench_env.py [--steps 600] [--rounds 3] [--json OUT]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time

import mujoco
import numpy as np

from hoic.constants import BUILTIN_OBJECTS
from hoic.data import load_sequence
from hoic.data.bundled import bundled_sequences
from hoic.envs import HOImitationEnv
from hoic.envs.env import PROFILE_PHASES

_STATE = mujoco.mjtState.mjSTATE_INTEGRATION


def _round(env: HOImitationEnv, rng: np.random.Generator, steps: int) -> tuple:
    """Runs `steps` env steps, recording the state each one started from, then the bare
    simulator's `substeps` steps from each of those states; returns (env seconds, bare seconds,
    per-phase seconds). The two loops run one after the other, not interleaved, so that neither
    evicts the other's data from the caches between its steps."""
    model, data = env.scene.model, env.scene.data
    size = mujoco.mj_stateSize(model, _STATE)
    states = np.empty((steps, size))
    substeps = env.config.substeps
    actions = np.clip(rng.normal(0.0, 0.1, size=(steps, env.action_space.shape[0])), -1, 1)
    env.profile = {}
    env.reset(seed=int(rng.integers(1 << 31)))
    env_s = sim_s = 0.0
    for k in range(steps):
        mujoco.mj_getState(model, data, states[k], _STATE)
        tic = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(actions[k])
        env_s += time.perf_counter() - tic
        if terminated or truncated:
            env.reset()
    profile, env.profile = env.profile, None
    bare = mujoco.MjData(model)
    for k in range(steps):
        mujoco.mj_setState(model, bare, states[k], _STATE)
        tic = time.perf_counter()
        mujoco.mj_step(model, bare, nstep=substeps)
        sim_s += time.perf_counter() - tic
    return env_s, sim_s, profile


def bench_object(name: str, steps: int, rounds: int) -> dict:
    """Measures one object; returns its result row."""
    seq = load_sequence(bundled_sequences(name)[0])
    seq = dataclasses.replace(seq, gt={})
    env = HOImitationEnv(name, [seq])
    rng = np.random.default_rng(0)
    _round(env, rng, 50)  # warm-up: compiled kernels, caches
    env_t, sim_t, phases = [], [], []
    for _ in range(rounds):
        env_seconds, sim_seconds, profile = _round(env, rng, steps)
        env_t.append(env_seconds / steps)
        sim_t.append(sim_seconds / steps)
        phases.append(profile)
    env_s, sim_s = float(np.median(env_t)), float(np.median(sim_t))
    breakdown = {
        p: float(np.median([ph.get(p, 0.0) for ph in phases])) / steps * 1e6 for p in PROFILE_PHASES
    }
    breakdown["other"] = env_s * 1e6 - sum(breakdown.values())
    return {
        "object": name,
        "env_steps_per_s": 1.0 / env_s,
        "sim_steps_per_s": 1.0 / sim_s,
        "ratio": sim_s / env_s,
        "breakdown_us": breakdown,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=600, help="env steps per round")
    parser.add_argument("--rounds", type=int, default=3, help="alternating env/bare rounds")
    parser.add_argument("--objects", nargs="*", default=list(BUILTIN_OBJECTS))
    parser.add_argument("--json", default=None, help="write the results to this file")
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    results = [bench_object(name, args.steps, args.rounds) for name in args.objects]
    phases = [*PROFILE_PHASES, "other"]
    print(
        f"{'object':8s} {'env/s':>8s} {'sim/s':>8s} {'ratio':>6s}  "
        + " ".join(f"{p[:5]:>6s}" for p in phases)
        + "  (µs per step)"
    )
    for r in results:
        print(
            f"{r['object']:8s} {r['env_steps_per_s']:8.0f} {r['sim_steps_per_s']:8.0f} "
            f"{r['ratio']:6.3f}  " + " ".join(f"{r['breakdown_us'][p]:6.1f}" for p in phases)
        )
    if args.json:
        tmp = f"{args.json}.tmp"
        with open(tmp, "w") as f:
            json.dump({"results": results}, f, indent=2)
        os.replace(tmp, args.json)


if __name__ == "__main__":
    main()
