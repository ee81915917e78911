"""What handing a segment from the local workers to the learner costs: through shared memory
(the default) against pickled through the pipe.

Each mode starts a `LocalPool` of the default config (box, 2 workers × 8 envs, 50,000 samples
per collection) and runs `--collections` collections with a fixed policy. The hand-over of one
collection is the learner's wall time of `LocalPool.collect` minus the slowest worker's own
collection time (`Segment.stats["seconds"]`): sending the request, the workers' messages, the
learner's unpickling and copies. The modes alternate, and the median per mode is reported.

    python benchmarks/bench_handover.py [--collections 3] [--rounds 2] [--json OUT]
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import tempfile
import time
from pathlib import Path
from unittest import mock

from hoic.data import load_sequence, save_sequence
from hoic.data.bundled import bundled_sequences
from hoic.io_utils import write_json_atomic
from hoic.train import TrainConfig
from hoic.train.rollout import RolloutWorker
from hoic.train.trainer import ImitationEnvFactory, load_training_data
from hoic.train.workers import LocalPool, SharedTransitions


def handover_seconds(factory: ImitationEnvFactory, config: TrainConfig, collections: int):
    """Hand-over seconds of each collection of a fresh pool."""
    reference = RolloutWorker(factory, config, index=0)
    policy = {k: v.numpy() for k, v in reference.policy.state_dict().items()}
    normalizer = reference.normalizer.state()
    pool = LocalPool(factory, config)
    seconds = []
    try:
        for iteration in range(collections):
            tic = time.perf_counter()
            segments = pool.collect(policy, normalizer, iteration)
            wall = time.perf_counter() - tic
            seconds.append(wall - max(s.stats["seconds"] for s in segments))
    finally:
        pool.close()
    return seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--collections", type=int, default=3)
    parser.add_argument("--rounds", type=int, default=2, help="alternations of the two modes")
    parser.add_argument("--json", type=Path, help="write the results here")
    args = parser.parse_args()
    config = TrainConfig()
    with tempfile.TemporaryDirectory() as tmp:
        seq = dataclasses.replace(load_sequence(bundled_sequences("box")[0]), gt={})
        save_sequence(seq, Path(tmp) / "box_input.npz")
        factory = ImitationEnvFactory("box", load_training_data("box", tmp), config.env)
        results: dict[str, list[float]] = {"shared_memory": [], "pipe": []}
        for _ in range(args.rounds):
            results["shared_memory"] += handover_seconds(factory, config, args.collections)
            with mock.patch.object(SharedTransitions, "fits", staticmethod(lambda _: False)):
                results["pipe"] += handover_seconds(factory, config, args.collections)
    summary = {f"{mode}_s": statistics.median(values) for mode, values in results.items()}
    summary.update({f"{mode}_all_s": values for mode, values in results.items()})
    for mode, values in results.items():
        print(
            f"{mode}: hand-over median {statistics.median(values) * 1e3:.0f} ms per collection "
            f"({', '.join(f'{v * 1e3:.0f}' for v in values)})"
        )
    print(f"pipe / shared memory: {summary['pipe_s'] / summary['shared_memory_s']:.1f} ×")
    if args.json:
        write_json_atomic(args.json, summary, indent=2)


if __name__ == "__main__":
    main()
