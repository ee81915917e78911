"""Throughput of the imitation env against the bare simulator, side by side, on one core.

For every built-in object the env runs a fixed random policy (Gaussian actions, std 0.1 in
action units, seed 0; the authors' exploration noise) on the first bundled test sequence's
tracker input, restarting episodes as they end, and records the state each step started from.
Then the bare simulator steps the same model `substeps` times from each recorded state
(`mj_setState`, then `mj_step(nstep=substeps)`; only the stepping is timed), so both see the
same states on the same machine in the same run. Medians over rounds are reported.

Where the time goes comes from one more, 4× longer round with `HOImitationEnv.profile` on:
the simulator (`mj_step`); the stages of the compiled post-step (contacts, QP, reward with
errors and termination, observation), as differences of stage-limited calls that run right
after the simulator, as the real call does (the first stage includes passing the ~50
arguments into compiled code); and `other`, the rest of the step in Python (action, MuJoCo's
kinematics, the info dict). The profiled round's extra calls are not counted.

    python benchmarks/bench_env.py [--steps 600] [--rounds 3] [--json OUT]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

import mujoco
import numpy as np

from hoic.constants import BUILTIN_OBJECTS
from hoic.data import load_sequence
from hoic.data.bundled import bundled_sequences
from hoic.envs import HOImitationEnv
from hoic.envs.env import PROFILE_STAGES
from hoic.io_utils import write_json_atomic

_STATE = mujoco.mjtState.mjSTATE_INTEGRATION


def _round(env: HOImitationEnv, rng: np.random.Generator, steps: int) -> tuple[float, float]:
    """Runs `steps` env steps, recording the state each one started from, then the bare
    simulator's `substeps` steps from each of those states; returns (env seconds, bare
    seconds). The two loops run one after the other, not interleaved, so that neither evicts
    the other's data from the caches between its steps."""
    model, data = env.scene.model, env.scene.data
    size = mujoco.mj_stateSize(model, _STATE)
    states = np.empty((steps, size))
    substeps = env.config.substeps
    actions = np.clip(rng.normal(0.0, 0.1, size=(steps, env.action_space.shape[0])), -1, 1)
    env.reset(seed=int(rng.integers(1 << 31)))
    env_s = sim_s = 0.0
    for k in range(steps):
        mujoco.mj_getState(model, data, states[k], _STATE)
        tic = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(actions[k])
        env_s += time.perf_counter() - tic
        if terminated or truncated:
            env.reset()
    bare = mujoco.MjData(model)
    for k in range(steps):
        mujoco.mj_setState(model, bare, states[k], _STATE)
        tic = time.perf_counter()
        mujoco.mj_step(model, bare, nstep=substeps)
        sim_s += time.perf_counter() - tic
    return env_s, sim_s


def _breakdown(env: HOImitationEnv, rng: np.random.Generator, steps: int) -> dict:
    """Microseconds per step of each phase, from a profiled round (see the module docstring)."""
    env.profile = profile = {}
    actions = np.clip(rng.normal(0.0, 0.1, size=(steps, env.action_space.shape[0])), -1, 1)
    env.reset(seed=int(rng.integers(1 << 31)))
    step_s = 0.0
    for k in range(steps):
        tic = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(actions[k])
        step_s += time.perf_counter() - tic
        if terminated or truncated:
            env.reset()
    env.profile = None
    probes = sum(profile[f"stages_{s}"] for s in range(1, len(PROFILE_STAGES) + 1))
    cumulative = [0.0] + [
        profile[f"stages_{s}"] / profile[f"stages_{s}_calls"] * 1e6
        for s in range(1, len(PROFILE_STAGES) + 1)
    ]
    out = {"simulation": profile["simulation"] / steps * 1e6}
    for s, name in enumerate(PROFILE_STAGES):
        out[name] = cumulative[s + 1] - cumulative[s]
    rest = step_s - profile["simulation"] - probes - profile["post_step"]
    out["other"] = rest / steps * 1e6
    return out


def bench_object(name: str, steps: int, rounds: int) -> dict:
    """Measures one object; returns its result row."""
    seq = load_sequence(bundled_sequences(name)[0])
    seq = dataclasses.replace(seq, gt={})
    env = HOImitationEnv(name, [seq])
    rng = np.random.default_rng(0)
    _round(env, rng, 50)  # warm-up: compiled kernels, caches
    env_t, sim_t = [], []
    for _ in range(rounds):
        env_seconds, sim_seconds = _round(env, rng, steps)
        env_t.append(env_seconds / steps)
        sim_t.append(sim_seconds / steps)
    env_s, sim_s = float(np.median(env_t)), float(np.median(sim_t))
    return {
        "object": name,
        "env_steps_per_s": 1.0 / env_s,
        "sim_steps_per_s": 1.0 / sim_s,
        "ratio": sim_s / env_s,
        "breakdown_us": _breakdown(env, rng, 4 * steps),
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
    phases = ["simulation", *PROFILE_STAGES, "other"]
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
        write_json_atomic(args.json, {"results": results}, indent=2)


if __name__ == "__main__":
    main()
