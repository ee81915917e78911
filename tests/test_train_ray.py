"""Training with Ray actors on a real local Ray cluster (a head node and a worker node)."""

from __future__ import annotations

import csv
import dataclasses
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from hoic.data import load_sequence, save_sequence
from hoic.data.bundled import bundled_sequences
from hoic.train import Backend, PPOConfig, TrainConfig, workers
from hoic.train.trainer import train

ray = pytest.importorskip("ray")
cluster_utils = pytest.importorskip("ray.cluster_utils")


@pytest.fixture
def cluster(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Any]:
    """A head node and one worker node, one CPU each; torn down after the test."""
    # Before the nodes start: their worker processes inherit this folder, and MuJoCo writes
    # MUJOCO_LOG.TXT into the current folder on warnings.
    monkeypatch.chdir(tmp_path)
    local = cluster_utils.Cluster(
        initialize_head=True, head_node_args={"num_cpus": 1}, enable_token_auth=False
    )
    try:
        local.add_node(num_cpus=1)
        local.wait_for_nodes()
        # The head node leaves a note that `ray.init()` without an address follows to this
        # cluster; without it only `TrainConfig.ray_address` can lead the pool here.
        ray._common.utils.reset_ray_address()
        yield local
    finally:
        if ray.is_initialized():
            ray.shutdown()
        local.shutdown()


@pytest.mark.slow
def test_ray_backend_trains_on_a_cluster_of_two_nodes(
    cluster: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    seq = load_sequence(bundled_sequences("box")[0])
    seq = dataclasses.replace(seq, gt={}).slice_frames(0, 60)
    data = tmp_path / "data"
    save_sequence(seq, data / "box_000.npz")

    seen: list[dict[str, Any]] = []
    collect = workers.RayPool.collect

    def spying_collect(pool: workers.RayPool, *args: Any) -> Any:
        segments = collect(pool, *args)
        where = [
            a.__ray_call__.remote(lambda _: ray.get_runtime_context().get_node_id())
            for a in pool._actors
        ]
        alive = [n["NodeID"] for n in ray.nodes() if n["Alive"]]
        seen.append({"actor_nodes": ray.get(where), "alive": alive})
        return segments

    monkeypatch.setattr(workers.RayPool, "collect", spying_collect)
    config = TrainConfig(
        ppo=PPOConfig(samples_per_iteration=400, policy_hidden=(32,), value_hidden=(32,)),
        samples=800,
        workers=2,
        envs_per_worker=1,
        checkpoint_every=1,
        backend=Backend.RAY,
        ray_address=cluster.address,
    )
    run = tmp_path / "run"
    result = train("box", data, run, config, progress=False)

    assert (result.iterations, result.samples, result.interrupted) == (2, 800, None)
    with open(run / "progress.csv", newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["iteration"]) for r in rows] == [1, 2]
    assert [int(r["samples"]) for r in rows] == [400, 800]
    assert result.checkpoint == run / "checkpoints" / "iter_000002"
    assert result.checkpoint.is_dir() and any(result.checkpoint.iterdir())

    # Both iterations ran on the cluster: two nodes alive, and with one CPU per node the two
    # one-CPU actors sit on different nodes, both of this cluster.
    cluster_nodes = {node.node_id for node in cluster.list_all_nodes()}
    assert len(seen) == 2
    for step in seen:
        assert set(step["alive"]) == cluster_nodes and len(cluster_nodes) == 2
        assert set(step["actor_nodes"]) == cluster_nodes
    # The pool left the cluster running and let go of the connection it opened.
    assert not ray.is_initialized()
    assert cluster.remaining_processes_alive()
