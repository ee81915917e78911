"""Tests of the PPO trainer (`hoic.train`) and of exported policies (`hoic.policy`)."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

from hoic.config import FrictionCone
from hoic.config_io import config_from_dict, config_to_dict
from hoic.data import load_sequence, save_sequence
from hoic.data.bundled import bundled_sequences
from hoic.errors import ConfigError, SequenceError
from hoic.policy import Policy, describe_policy
from hoic.policy.inference import normalize
from hoic.train import PPOConfig, Precision, TrainConfig
from hoic.train.checkpoint import CheckpointError, latest_checkpoint, load_checkpoint
from hoic.train.config import CompensationDecay
from hoic.train.export import export_policy
from hoic.train.inference import load_weights, numpy_mlp
from hoic.train.networks import GaussianPolicy, ValueFunction
from hoic.train.normalizer import RunningNormalizer
from hoic.train.ppo import (
    Batch,
    PPOUpdate,
    clipped_surrogate,
    gae,
    native_bfloat16_cpu,
    resolve_precision,
)
from hoic.train.rollout import RolloutWorker
from hoic.train.trainer import (
    PROGRESS_COLUMNS,
    ImitationEnvFactory,
    Trainer,
    load_training_data,
    preset_config,
    preset_names,
    read_config_file,
    train,
)
from hoic.train.workers import LocalPool, SharedTransitions

TINY = TrainConfig(
    ppo=PPOConfig(samples_per_iteration=120, policy_hidden=(16,), value_hidden=(16,)),
    samples=240,
    workers=1,
    envs_per_worker=2,
    checkpoint_every=1,
)


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One 2-s kinematic box clip (the bundled test input without its ground truth)."""
    folder = tmp_path_factory.mktemp("train")
    seq = load_sequence(bundled_sequences("box")[0]).slice_frames(0, 60)
    save_sequence(dataclasses.replace(seq, gt={}), folder / "box_clip.npz")
    return folder


def test_gae_matches_a_hand_computed_example() -> None:
    rewards = np.array([[1.0, 1.0], [2.0, 0.0], [3.0, 5.0]])
    values = np.array([[0.5, 0.0], [1.0, 2.0], [1.5, 1.0]])
    # env 0 fails after step 2; env 1's episode ends after step 0, the data stops after step 2
    next_values = np.array([[1.0, 0.0], [1.5, 1.0], [0.0, 4.0]])
    ends = np.array([[False, True], [False, False], [True, True]])
    adv = gae(rewards, values, next_values, ends, gamma=0.9, lam=0.8)
    a2 = 3.0 - 1.5
    a1 = 2.0 + 0.9 * 1.5 - 1.0 + 0.72 * a2
    a0 = 1.0 + 0.9 * 1.0 - 0.5 + 0.72 * a1
    np.testing.assert_allclose(adv[:, 0], [a0, a1, a2])
    b2 = 5.0 + 0.9 * 4.0 - 1.0
    b1 = 0.0 + 0.9 * 1.0 - 2.0 + 0.72 * b2
    np.testing.assert_allclose(adv[:, 1], [1.0 - 0.0, b1, b2])


def test_clipped_surrogate_matches_a_hand_computed_batch() -> None:
    log_prob = torch.tensor([0.1, 0.5, -0.5, 0.0])
    old = torch.zeros(4)
    advantages = torch.tensor([2.0, 1.0, -1.0, 3.0])
    loss = clipped_surrogate(log_prob, old, advantages, clip=0.2)
    # min(ρA, clip(ρ)A): 1.1052·2, clipped 1.2·1, clipped 0.8·(−1), 1·3
    expected = -(math.exp(0.1) * 2.0 + 1.2 - 0.8 + 3.0)
    assert float(loss) == pytest.approx(expected, rel=1e-6)


def test_gaussian_log_prob_is_the_normal_density() -> None:
    policy = GaussianPolicy(3, 2, (4,), log_std=-1.0)
    mean, action = torch.tensor([[0.2, -0.1]]), torch.tensor([[0.0, 0.3]])
    expected = torch.distributions.Normal(mean, math.exp(-1.0)).log_prob(action).sum(-1)
    torch.testing.assert_close(policy.log_prob(mean, action), expected)


def test_normalizer_merges_batches_exactly() -> None:
    rng = np.random.default_rng(0)
    a, b = rng.normal(3.0, 2.0, (50, 4)), rng.normal(-1.0, 0.5, (70, 4))
    norm = RunningNormalizer(4, clip=100.0)
    norm.update(a)
    norm.update(b)
    both = np.concatenate([a, b])
    np.testing.assert_allclose(norm.mean, both.mean(0))
    np.testing.assert_allclose(norm.std, both.std(0, ddof=1))
    clipped = RunningNormalizer(4, clip=1.0)
    fresh = clipped.normalize(both)
    np.testing.assert_array_equal(fresh, normalize(both, clipped.mean, clipped.std, 1.0))
    clipped.load_state(norm.state())
    assert np.abs(clipped.normalize(both)).max() == pytest.approx(1.0)
    # the cached shift and scale follow every change of the statistics
    for normalizer in (norm, clipped):
        np.testing.assert_array_equal(
            normalizer.normalize(both),
            normalize(both, normalizer.mean, normalizer.std, normalizer.clip),
        )
    norm.update(rng.normal(10.0, 3.0, (30, 4)))
    np.testing.assert_array_equal(norm.normalize(both), normalize(both, norm.mean, norm.std, 100.0))


def test_config_files_round_trip_and_refuse_unknown_keys(tmp_path: Path) -> None:
    assert config_from_dict(TrainConfig, json.loads(json.dumps(config_to_dict(TINY)))) == TINY
    path = tmp_path / "c.json"
    path.write_text(json.dumps({"ppo": {"epochs": 3}, "samples": 10}))
    assert read_config_file(path).ppo.epochs == 3
    path.write_text(json.dumps({"ppo": {"epohcs": 3}}))
    with pytest.raises(ConfigError, match=r"ppo\.epohcs"):
        read_config_file(path)


def test_the_fidelity_preset_is_the_shipped_design_and_defaults_stay_the_authors() -> None:
    assert "fidelity" in preset_names()
    env = preset_config("fidelity").env
    assert env.scene.cone is FrictionCone.ELLIPTIC and env.scene.hand.slide_gains.kp == 3000.0
    assert not env.action.compensation and env.action.lead_targets and env.action.grip > 0.0
    assert env.smoothing_window > 1 and env.finger_window > env.smoothing_window
    shipped_schedule = preset_config("fidelity").ppo
    assert (shipped_schedule.epochs, shipped_schedule.minibatches) == (5, 8)
    default = TrainConfig().env
    assert default.action.compensation and default.scene.cone is FrictionCone.PYRAMIDAL
    with pytest.raises(ConfigError, match="preset 'fidelty' is unknown; use one of fidelity"):
        preset_config("fidelty")


def _final_policy(run: Path) -> dict[str, torch.Tensor]:
    tensors, _, _ = load_checkpoint(latest_checkpoint(run))
    return {k: v for k, v in tensors.items() if not k.startswith("torch_rng")}


@pytest.mark.slow
def test_resume_continues_bit_for_bit(
    data_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    half = dataclasses.replace(TINY, samples=120)
    # Extending a run keeps its compensation decay's iterations: the straight run plans them so.
    planned = half.extended(240)
    assert planned.run_env != TINY.run_env
    straight = train("box", data_dir, tmp_path / "a", planned, progress=False)
    assert (straight.iterations, straight.samples) == (2, 240)
    first = train("box", data_dir, tmp_path / "b", half, progress=False)
    assert first.iterations == 1
    resumed = train(
        "box",
        data_dir,
        tmp_path / "b",
        dataclasses.replace(TINY, samples=240),
        resume=True,
        progress=False,
    )
    assert resumed.iterations == 2
    stored = json.loads((tmp_path / "b" / "config.json").read_text())["config"]
    assert config_from_dict(TrainConfig, stored) == planned
    a, b = _final_policy(tmp_path / "a"), _final_policy(tmp_path / "b")
    assert a.keys() == b.keys()
    for key in a:
        torch.testing.assert_close(a[key], b[key], rtol=0, atol=0)
    rows = (tmp_path / "b" / "progress.csv").read_text().splitlines()
    assert len(rows) == 3  # header and one row per iteration, none twice
    reference = (tmp_path / "a" / "progress.csv").read_text().splitlines()
    assert [r.split(",")[4] for r in rows] == [r.split(",")[4] for r in reference]  # rewards
    # A changed setting other than `samples` is refused on resume.
    with pytest.raises(ConfigError, match="differs"):
        train(
            "box",
            data_dir,
            tmp_path / "b",
            dataclasses.replace(TINY, seed=5),
            resume=True,
            progress=False,
        )


@pytest.mark.slow
def test_cli_trains_a_finished_run_further(data_dir: Path, tmp_path: Path) -> None:
    """`hoic train --resume --samples N` keeps the run's own config (not the defaults) and
    raises only its budget."""
    from hoic.cli import main

    config_file = tmp_path / "tiny.json"
    config_file.write_text(json.dumps(config_to_dict(dataclasses.replace(TINY, samples=120))))
    run = tmp_path / "run"
    common = ["train", "--object", "box", "--data", str(data_dir), "--out", str(run)]
    assert main([*common, "--config", str(config_file)]) == 0
    assert main([*common, "--resume", "--samples", "240"]) == 0
    stored = json.loads((run / "config.json").read_text())["config"]
    assert config_from_dict(TrainConfig, stored) == dataclasses.replace(TINY, samples=120).extended(
        240
    )
    assert len((run / "progress.csv").read_text().splitlines()) == 3


@pytest.mark.slow
def test_ctrl_c_writes_a_checkpoint_at_exit(
    data_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    original = Trainer.run_iteration

    def interrupt_second(self: Trainer, pool: object, **options: object) -> dict:
        if self.iteration == 1:
            raise KeyboardInterrupt
        return original(self, pool, **options)

    monkeypatch.setattr(Trainer, "run_iteration", interrupt_second)
    config = dataclasses.replace(TINY, checkpoint_every=100)
    result = train("box", data_dir, tmp_path / "run", config, progress=False)
    assert result.interrupted and result.iterations == 1
    assert latest_checkpoint(tmp_path / "run").name == "iter_000001"


@pytest.mark.slow
def test_a_signal_during_the_update_stops_after_the_iteration_is_finished_and_logged(
    data_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from hoic.train.ppo import PPOUpdate

    monkeypatch.chdir(tmp_path)
    original = PPOUpdate.step

    def signalled_step(self: PPOUpdate, batch: object, iteration: int) -> dict:
        if iteration == 1:
            os.kill(os.getpid(), signal.SIGTERM)  # arrives while the learner changes its state
        return original(self, batch, iteration)

    monkeypatch.setattr(PPOUpdate, "step", signalled_step)
    config = dataclasses.replace(TINY, checkpoint_every=100)
    result = train("box", data_dir, tmp_path / "run", config, progress=False)
    assert result.interrupted == signal.SIGTERM and result.iterations == 2
    assert latest_checkpoint(tmp_path / "run").name == "iter_000002"
    assert len((tmp_path / "run" / "progress.csv").read_text().splitlines()) == 1 + 2


@pytest.mark.slow
def test_exported_policy_acts_like_the_trained_one(
    data_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    config = dataclasses.replace(TINY, samples=120)
    train("box", data_dir, tmp_path / "run", config, progress=False)
    tensors_path, json_path = export_policy(tmp_path / "run", tmp_path / "policy")
    assert tensors_path.read_bytes()[:8] != b"\x80\x04\x95"  # safetensors, not a pickle
    policy = Policy.load(json_path)
    assert policy.object_name == "box" and "box" in describe_policy(json_path)
    tensors, _, _ = load_checkpoint(latest_checkpoint(tmp_path / "run"))
    network = GaussianPolicy(617, 32, (16,), -2.3)
    network.load_state_dict({k[7:]: v for k, v in tensors.items() if k.startswith("policy.")})
    normalizer = RunningNormalizer(617)
    normalizer.load_state(
        {k[11:]: v.numpy() for k, v in tensors.items() if k.startswith("normalizer.")}
    )
    assert normalizer.count == 120
    obs = np.random.default_rng(0).normal(0.0, 1.0, (7, 617))
    with torch.no_grad():
        expected = network(torch.from_numpy(normalizer.normalize(obs))).numpy()
    np.testing.assert_allclose(policy.act(obs), expected, rtol=1e-5, atol=1e-6)  # numpy's forward


def test_bad_input_fails_before_any_work(data_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    with pytest.raises(SequenceError, match="does not exist"):
        train("box", tmp_path / "missing", out, TINY)
    (tmp_path / "empty").mkdir()
    with pytest.raises(SequenceError, match=r"no \.npz"):
        train("box", tmp_path / "empty", out, TINY)
    with pytest.raises(SequenceError, match="object"):
        train("bottle", data_dir, out, TINY)
    with_gt = tmp_path / "gt"
    with_gt.mkdir()
    save_sequence(
        load_sequence(bundled_sequences("box")[0]).slice_frames(0, 30), with_gt / "box.npz"
    )
    with pytest.raises(SequenceError, match="ground truth"):
        train("box", with_gt, out, TINY)
    with pytest.raises(CheckpointError, match="no hoic run"):
        train("box", data_dir, out, TINY, resume=True)
    assert not out.exists()  # nothing half-written


def test_compensation_decay_is_resolved_over_the_run() -> None:
    config = TrainConfig(samples=1_000_000, compensation_decay=CompensationDecay(0.25, 0.75, 0.1))
    assert config.iterations == 20
    curriculum = config.run_env.curriculum
    assert (curriculum.compensation_start, curriculum.compensation_end) == (5, 15)
    assert curriculum.compensation_factor(20) == pytest.approx(0.1)
    plain = TrainConfig(compensation_decay=None)
    assert plain.run_env is plain.env  # no decay: the env's own values
    with pytest.raises(ConfigError, match="CompensationDecay"):
        CompensationDecay(start=0.9, end=0.1)


def test_a_longer_budget_keeps_the_compensation_decay_iterations() -> None:
    """A finished run continued to twice its samples keeps the compensation off: re-planning
    the fractions would bring it back at half strength."""
    run = TrainConfig(samples=1_000_000)
    assert run.iterations == 20
    planned = run.run_env.curriculum
    longer = run.extended(2_000_000)
    kept = longer.run_env.curriculum
    assert longer.iterations == 40
    assert (kept.compensation_start, kept.compensation_end) == (
        planned.compensation_start,
        planned.compensation_end,
    )
    assert [kept.compensation_factor(i) for i in range(20, 41)] == [0.0] * 21
    replanned = dataclasses.replace(run, samples=2_000_000).run_env.curriculum
    assert replanned.compensation_factor(20) == 0.5  # what extending must not do
    assert longer.extended(3_000_000).run_env.curriculum.compensation_end == 15
    with pytest.raises(ConfigError, match="before its compensation decay ends at iteration 15"):
        run.extended(500_000)


def test_each_hand_size_gets_its_own_envs(tmp_path: Path) -> None:
    """Clips of two tracked hands: the workers' env slots alternate between the hand sizes, and
    a run with fewer envs than hand sizes is refused before any work."""
    seq = dataclasses.replace(load_sequence(bundled_sequences("box")[0]).slice_frames(0, 30), gt={})
    small = dataclasses.replace(seq, meta={**seq.meta, "hand_scale": 0.97})
    large = dataclasses.replace(seq, meta={**seq.meta, "hand_scale": 1.02})
    factory = ImitationEnvFactory("box", [large, small, large], TINY.env)
    assert [len(g) for g in factory.groups] == [1, 2]
    worker = RolloutWorker(factory, TINY, index=0)
    scales = [env.scene.config.hand.scale for env in worker.envs]
    assert scales == pytest.approx([0.97, 1.02])
    assert [len(env.references) for env in worker.envs] == [1, 2]
    folder = tmp_path / "hands"
    folder.mkdir()
    for name, clip in (("a", small), ("b", large), ("c", small)):
        save_sequence(clip, folder / f"box_{name}.npz")
    one_env = dataclasses.replace(TINY, envs_per_worker=1)
    with pytest.raises(ConfigError, match="2 hand sizes"):
        train("box", folder, tmp_path / "run", one_env)
    assert not (tmp_path / "run").exists()


@pytest.mark.slow
def test_corrupted_or_foreign_checkpoints_are_refused(
    data_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    run = tmp_path / "run"
    train("box", data_dir, run, dataclasses.replace(TINY, samples=120), progress=False)
    folder = latest_checkpoint(run)
    (folder / "tensors.safetensors").write_bytes(b"not a safetensors file")
    with pytest.raises(CheckpointError, match="corrupted"):
        train("box", data_dir, run, resume=True, progress=False)
    (folder / "state.json").write_text(json.dumps({"format": "something/else"}))
    with pytest.raises(CheckpointError, match="not a hoic training checkpoint"):
        load_checkpoint(folder)
    with pytest.raises(ConfigError, match="already holds a run"):
        train("box", data_dir, run, TINY, progress=False)


def test_compiled_policy_forward_matches_pytorch() -> None:
    torch.manual_seed(0)
    policy = GaussianPolicy(617, 32, (64, 48), -2.3)
    with torch.no_grad():
        for p in policy.parameters():
            p.add_(0.1 * torch.randn_like(p))
    compiled = numpy_mlp(policy.mean)
    x = np.random.default_rng(1).normal(0.0, 1.0, (5, 617)).astype(np.float32)
    with torch.no_grad():
        expected = policy(torch.from_numpy(x)).numpy()
        np.testing.assert_allclose(compiled(x), expected, rtol=1e-5, atol=1e-5)
        for p in policy.parameters():
            p.mul_(0.5)
        load_weights(compiled, policy.mean)
        np.testing.assert_allclose(
            compiled(x), policy(torch.from_numpy(x)).numpy(), rtol=1e-5, atol=1e-5
        )


@pytest.mark.slow
def test_sigterm_checkpoints_the_last_iteration_and_the_run_resumes_bit_for_bit(
    data_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from hoic.cli import main

    endless = dataclasses.replace(
        TINY, samples=120 * 1000, checkpoint_every=100, compensation_decay=None
    )
    config_file = tmp_path / "tiny.json"
    config_file.write_text(json.dumps(config_to_dict(endless)))
    run = tmp_path / "run"
    common = ["train", "--object", "box", "--data", str(data_dir), "--out", str(run)]
    hoic = Path(sys.executable).parent / "hoic"
    process = subprocess.Popen(
        [hoic, *common, "--config", str(config_file)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
    )
    progress = run / "progress.csv"
    deadline = time.monotonic() + 300
    while not progress.exists() or len(progress.read_text().splitlines()) < 3:
        assert process.poll() is None and time.monotonic() < deadline
        time.sleep(0.1)
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=300)
    assert process.returncode == 128 + signal.SIGTERM, err
    assert "interrupted by SIGTERM" in err and "--resume" in err and "Traceback" not in err
    done = len(progress.read_text().splitlines()) - 1
    assert latest_checkpoint(run).name == f"iter_{done:06d}"  # not the 100th: the last one
    samples = 120 * (done + 1)
    with open(progress, "a", encoding="utf-8") as log:  # as if killed after a later iteration
        log.write(f"{done + 1}" + ",0" * (len(PROGRESS_COLUMNS) - 1) + "\n")
    capsys.readouterr()
    assert main([*common, "--resume", "--samples", str(samples)]) == 0
    said = capsys.readouterr().err
    assert f"from iter_{done:06d} (iteration {done}, {120 * done:,} samples)" in said
    assert f"iterations {done + 1}–{done + 1} (1, logged after the checkpoint)" in said
    straight = train(
        "box", data_dir, tmp_path / "straight", endless.extended(samples), progress=False
    )
    assert straight.iterations == done + 1
    a, b = _final_policy(tmp_path / "straight"), _final_policy(run)
    for key in a:
        torch.testing.assert_close(a[key], b[key], rtol=0, atol=0)


def test_auto_precision_is_bfloat16_only_where_the_cpu_multiplies_it_natively(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    cpu = torch.device("cpu")
    monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda: False)
    monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda: True)
    monkeypatch.delenv("ONEDNN_MAX_CPU_ISA", raising=False)
    monkeypatch.delenv("DNNL_MAX_CPU_ISA", raising=False)
    assert resolve_precision(Precision.AUTO, cpu) is torch.bfloat16
    monkeypatch.setenv("ONEDNN_MAX_CPU_ISA", "AVX2")  # bfloat16 would be emulated
    assert not native_bfloat16_cpu()
    assert resolve_precision(Precision.AUTO, cpu) is torch.float32
    assert resolve_precision(Precision.BFLOAT16, cpu) is torch.bfloat16
    monkeypatch.setenv("ONEDNN_MAX_CPU_ISA", "avx512_core_bf16")
    assert native_bfloat16_cpu()
    monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda: False)
    assert resolve_precision(Precision.AUTO, cpu) is torch.float32


def test_a_bfloat16_update_moves_the_networks_as_the_float32_one() -> None:
    """One PPO update of the same batch in either arithmetic: the parameter changes agree in
    direction (bfloat16 rounds the products, not the weights, the loss or the optimiser)."""
    rng = np.random.default_rng(0)
    rows, obs, act = 4096, 617, 32
    batch = Batch(
        observations=torch.from_numpy(rng.normal(size=(rows, obs)).astype(np.float32)),
        actions=torch.from_numpy(rng.normal(0.0, 0.1, (rows, act)).astype(np.float32)),
        advantages=torch.from_numpy(rng.normal(size=rows).astype(np.float32)),
        returns=torch.from_numpy(rng.normal(size=rows).astype(np.float32)),
    )
    changes = {}
    for precision in (Precision.FLOAT32, Precision.BFLOAT16):
        torch.manual_seed(0)
        policy = GaussianPolicy(obs, act, (64, 64), -2.3)
        value = ValueFunction(obs, (64, 64))
        before = torch.cat(
            [p.detach().flatten().clone() for p in [*policy.parameters(), *value.parameters()]]
        )
        config = PPOConfig(epochs=2, minibatches=2, precision=precision, chunk_size=1024)
        update = PPOUpdate(policy, value, config, torch.device("cpu"))
        update.step(dataclasses.replace(batch, observations=update.cast_inputs(batch.observations)))
        after = torch.cat(
            [p.detach().flatten() for p in [*policy.parameters(), *value.parameters()]]
        )
        changes[precision] = (after - before).double()
    a, b = changes[Precision.FLOAT32], changes[Precision.BFLOAT16]
    assert float(a.norm()) > 0.0
    assert float(torch.dot(a, b) / (a.norm() * b.norm())) > 0.95


class _WrappedFactory:
    """Each env of a factory inside a `gym.Wrapper` (a worker steps it through `step`)."""

    def __init__(self, factory: ImitationEnvFactory) -> None:
        self.factory = factory

    def make(self, slot: int) -> gym.Env:
        return gym.Wrapper(self.factory.make(slot))


def test_a_worker_collects_the_env_through_its_record_as_through_its_info(data_dir: Path) -> None:
    """The worker's lean stepping of an unwrapped env (`step_record`, summed records) gives the
    segment that stepping the same env through a wrapper's `step` and its info dict gives."""
    factory = ImitationEnvFactory("box", load_training_data("box", data_dir), TINY.env)
    lean = RolloutWorker(factory, TINY, index=0)
    wrapped = RolloutWorker(_WrappedFactory(factory), TINY, index=0)
    assert isinstance(wrapped.envs[0], gym.Wrapper)
    rng = np.random.default_rng(0)
    policy = {
        k: (0.3 * rng.standard_normal(v.shape)).astype(np.float32)
        for k, v in lean.policy.state_dict().items()
    }
    normalizer = lean.normalizer.state()
    want, got = wrapped.collect(policy, normalizer, 2), lean.collect(policy, normalizer, 2)
    assert want.stats["episodes"] >= 2  # the episode endings are part of what is compared
    for field in dataclasses.fields(want):
        if field.name != "stats":
            a, b = getattr(want, field.name), getattr(got, field.name)
            np.testing.assert_array_equal(a, b, err_msg=field.name)
    assert list(got.stats) == list(want.stats)
    for key in want.stats:
        if key != "seconds":
            assert got.stats[key] == pytest.approx(want.stats[key], rel=1e-12, abs=1e-12), key
    assert want.stats["info/compensation_factor"] == pytest.approx(
        want.stats["steps"], rel=1e-12
    )  # no curriculum: factor 1 on every step


def test_local_workers_hand_over_segments_through_shared_memory_as_through_the_pipe(
    data_dir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A worker process's segment equals the same worker's in this process, whether its
    observations and actions come through shared memory or (too little of it) the pipe; the
    blocks are freed when the pool closes."""
    factory = ImitationEnvFactory("box", load_training_data("box", data_dir), TINY.env)
    worker = RolloutWorker(factory, TINY, index=0)
    policy = {k: v.numpy() for k, v in worker.policy.state_dict().items()}
    normalizer = worker.normalizer.state()
    expected = [worker.collect(policy, normalizer, i) for i in (3, 4)]
    pool = LocalPool(factory, TINY)
    names = [shared.memory.name for shared in pool._shared]
    try:
        shared_segments = [pool.collect(policy, normalizer, i) for i in (3, 4)]
    finally:
        pool.close()
    assert len(names) == 1 and not (Path("/dev/shm") / names[0].lstrip("/")).exists()
    monkeypatch.setattr(SharedTransitions, "fits", staticmethod(lambda shapes: False))
    pool = LocalPool(factory, TINY)
    assert not pool._shared
    try:
        piped = pool.collect(policy, normalizer, 4)
    finally:
        pool.close()
    pairs = [*zip(expected, shared_segments, strict=True), (expected[1], piped)]
    for want, (segment,) in pairs:
        for field in dataclasses.fields(segment):
            if field.name != "stats":
                a, b = getattr(want, field.name), getattr(segment, field.name)
                np.testing.assert_array_equal(a, b, err_msg=field.name)
    (first,), (second,) = shared_segments
    assert not np.shares_memory(first.observations, second.observations)
    assert not np.array_equal(first.observations, second.observations)
