"""Cost of `mj_step` in each built-in scene, free and in contact.

For every object: at rest (the object dropped from the home pose onto the table, the open hand
above it), and at the end of the scripted grasp of `hoic.demo` (object in the closed hand,
actuators holding). Prints µs per step and the
number of contacts, and the ratio against the hand-alone model measured in the same run.

    python benchmarks/bench_step.py [--steps 4500] [--repeats 5] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import time

import mujoco
import numpy as np

from hoic.assets.hand import build_hand_spec
from hoic.constants import BUILTIN_OBJECTS
from hoic.demo import scripted_grasp
from hoic.scene import build_scene


def _time_steps(model: mujoco.MjModel, data: mujoco.MjData, steps: int, repeats: int) -> float:
    """Returns the median over `repeats` of the mean µs per `mj_step`, restarting each repeat
    from the same state."""
    start = mujoco.MjData(model)
    mujoco.mj_copyData(start, model, data)
    times = []
    for _ in range(repeats):
        mujoco.mj_copyData(data, model, start)
        tic = time.perf_counter()
        for _ in range(steps):
            mujoco.mj_step(model, data)
        times.append((time.perf_counter() - tic) / steps * 1e6)
    return float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=4500, help="steps per repeat (10 s)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", help="also write the results to this JSON file")
    args = parser.parse_args()

    hand = build_hand_spec().compile()
    hand_data = mujoco.MjData(hand)
    hand_data.qpos[2] = hand_data.ctrl[2] = 1.0  # clear of the root's height limit
    baseline = _time_steps(hand, hand_data, args.steps, args.repeats)
    results: dict[str, object] = {"hand_alone_us": baseline, "scenes": {}}
    print(f"{'scene':<18}{'µs/step':>9}{'contacts':>10}{'× hand alone':>14}")
    print(f"{'hand alone':<18}{baseline:>9.1f}{0:>10}{1.0:>14.2f}")
    for name in BUILTIN_OBJECTS:
        scene = build_scene(name)
        mujoco.mj_step(scene.model, scene.data, nstep=900)  # the object falls and settles
        rest_contacts = scene.data.ncon
        rest = _time_steps(scene.model, scene.data, args.steps, args.repeats)
        mujoco.mj_resetData(scene.model, scene.data)
        scripted_grasp(scene)
        contacts = scene.data.ncon
        grasp = _time_steps(scene.model, scene.data, args.steps, args.repeats)
        results["scenes"][name] = {
            "rest_us": rest,
            "rest_contacts": rest_contacts,
            "grasp_us": grasp,
            "grasp_contacts": contacts,
            "policy_step_ms": grasp * 15 / 1000,
        }
        print(f"{name + ' rest':<18}{rest:>9.1f}{rest_contacts:>10}{rest / baseline:>14.2f}")
        print(f"{name + ' grasp':<18}{grasp:>9.1f}{contacts:>10}{grasp / baseline:>14.2f}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as file:
            json.dump(results, file, indent=2)


if __name__ == "__main__":
    main()
