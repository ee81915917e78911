"""Benchmark files on disk, the bundled test set, and the trajectory plot."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hoic.benchmark.splits import SplitPlan, plan_for_minutes, sequence_seed, write_split
from hoic.cli import main
from hoic.data import load_sequence
from hoic.data.bundled import bundled_sequences
from hoic.errors import ConfigError


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folders = {}
    for split in ("train", "test"):
        folder = tmp_path_factory.mktemp(split)
        write_split(SplitPlan("box", split, 1, 1.0), folder, seed=4, workers=1)
        folders[split] = folder
    return folders


def test_training_files_carry_no_ground_truth(written: dict[str, Path]) -> None:
    train = load_sequence(written["train"] / "box_train_000.npz")
    test = load_sequence(written["test"] / "box_test_000.npz")
    assert not train.has_ground_truth and train.meta["ground_truth_stripped"]
    assert test.has_ground_truth
    poses = {"hand_root_pos", "hand_root_quat", "hand_joints", "obj_pos", "obj_quat"}
    assert set(test.gt) == poses | {"servo_targets"}  # what made the truth, evaluation only
    assert test.gt["servo_targets"].shape == (test.num_frames, 26)
    assert "servo_targets" not in train.extras and "gt_servo_targets" not in train.to_arrays()
    assert not np.allclose(test.obj_pos, test.gt["obj_pos"]), "the input is corrupted"
    assert 0.95 <= test.gt_hand_scale <= 1.05
    assert abs(test.hand_scale / test.gt_hand_scale - 1.0) <= 0.03  # the tracker's estimate


def test_index_lists_files_frames_seeds_and_settings(written: dict[str, Path]) -> None:
    index = json.loads((written["test"] / "index.json").read_text())
    assert index["object"] == "box" and index["split"] == "test" and index["ground_truth"]
    (entry,) = index["sequences"]
    sequence = load_sequence(written["test"] / entry["file"])
    assert entry["frames"] == sequence.num_frames == 31
    assert entry["seed"] == sequence_seed(4, "box", "test", 0) == sequence.meta["seed"]
    assert index["settings"]["seed"] == 4 and index["settings"]["preset"] == "default"
    assert index["settings"]["generator"]["duration"] == 1.0


def test_same_seed_writes_identical_files(written: dict[str, Path], tmp_path: Path) -> None:
    write_split(SplitPlan("box", "test", 1, 1.0), tmp_path, seed=4, workers=1)
    for name in ("box_test_000.npz", "index.json"):
        assert (tmp_path / name).read_bytes() == (written["test"] / name).read_bytes()


def test_sequence_seeds_differ_by_object_split_and_number() -> None:
    seeds = {
        sequence_seed(0, name, split, k)
        for name in ("box", "bottle")
        for split in ("train", "val", "test")
        for k in range(3)
    }
    assert len(seeds) == 18


def test_default_plan_has_ten_test_and_five_validation_minutes_per_object() -> None:
    from hoic.benchmark.splits import DEFAULT_PLAN

    for name in ("box", "bottle", "banana"):
        counts = {p.split: p.count for p in DEFAULT_PLAN if p.object == name}
        assert counts == {"train": 20, "val": 5, "test": 10}
    assert {p.duration for p in DEFAULT_PLAN} == {60.0}


def test_plans_and_bad_input() -> None:
    assert plan_for_minutes("box", "train", 20).count == 20
    assert plan_for_minutes("box", "val", 1.5, duration=60).count == 2
    with pytest.raises(ConfigError, match="minutes"):
        plan_for_minutes("box", "train", 0)
    with pytest.raises(ConfigError, match="mug"):
        write_split(SplitPlan("mug", "test", 1, 1.0), "unused")
    with pytest.raises(ConfigError, match="split"):
        write_split(SplitPlan("box", "holdout", 1, 1.0), "unused")
    with pytest.raises(ConfigError, match="preset"):
        write_split(SplitPlan("box", "test", 1, 1.0), "unused", preset="extreme")


def test_bundled_test_set(capsys: pytest.CaptureFixture[str]) -> None:
    paths = bundled_sequences()
    assert sorted({p.name.split("_")[0] for p in paths}) == ["banana", "bottle", "box"]
    assert sum(p.stat().st_size for p in paths) <= 10 * 2**20
    assert main(["data", "bundled"]) == 0
    printed = capsys.readouterr().out.split()
    assert printed == [str(p) for p in paths]
    sequence = load_sequence(bundled_sequences("bottle")[0])
    assert sequence.has_ground_truth and sequence.duration == pytest.approx(60.0)


def test_plot_of_a_bundled_sequence(tmp_path: Path) -> None:
    out = tmp_path / "plot.png"
    assert main(["data", "plot", str(bundled_sequences("box")[0]), "--out", str(out)]) == 0
    from PIL import Image

    with Image.open(out) as image:
        pixels = np.asarray(image.convert("RGB"))
    assert pixels.shape[0] > 400 and pixels.shape[1] > 800
    assert len(np.unique(pixels.reshape(-1, 3), axis=0)) > 50, "the axes hold curves"


def test_cli_synth_writes_a_split(tmp_path: Path) -> None:
    code = main(
        [
            "data",
            "synth",
            "--object",
            "box",
            "--split",
            "val",
            "--minutes",
            "0.02",
            "--duration",
            "1",
            "--seed",
            "1",
            "--workers",
            "1",
            "--out",
            str(tmp_path),
        ]
    )
    assert code == 0
    index = json.loads((tmp_path / "index.json").read_text())
    assert len(index["sequences"]) == 2
    assert all((tmp_path / entry["file"]).is_file() for entry in index["sequences"])


def test_audit_of_the_bundled_box_sequences_uses_each_hand() -> None:
    """The ground truth is plausible on the hand that made it; the tracker's output, on average,
    is not."""
    from hoic.config import HandConfig, SceneConfig
    from hoic.physics.audit import Motion, audit_motion, audit_sequence
    from hoic.scene import build_scene

    audits = [audit_sequence(load_sequence(path)) for path in bundled_sequences("box")]
    for audit in audits:
        assert audit.gt is not None
        assert audit.gt.summary.phys_ratio >= 95.0
        assert audit.gt.summary.phys_ratio_unit_consistent >= 95.0
        assert audit.gt.summary.penetration_mm_mean < 0.5 < audit.input.summary.penetration_mm_mean
    gt_ratio = np.mean([audit.gt.summary.phys_ratio for audit in audits])
    assert np.mean([audit.input.summary.phys_ratio for audit in audits]) <= gt_ratio - 10.0
    sequence = load_sequence(bundled_sequences("box")[0])
    audit = audits[0]
    scene = build_scene("box", SceneConfig(hand=HandConfig(scale=sequence.gt_hand_scale)))
    fields = ("hand_root_pos", "hand_root_quat", "hand_joints", "obj_pos", "obj_quat")
    own_hand = audit_motion(scene, Motion(*(sequence.gt[f] for f in fields)), sequence.fps)
    assert own_hand.summary == audit.gt.summary


def test_a_second_run_keeps_matching_files_and_replaces_others(tmp_path: Path) -> None:
    first = write_split(SplitPlan("box", "test", 2, 1.0), tmp_path, seed=4, workers=1)
    kept, replaced = tmp_path / "box_test_000.npz", tmp_path / "box_test_001.npz"
    kept_stat = kept.stat().st_mtime_ns
    replaced.write_bytes(b"not a sequence")  # e.g. a file from another program
    again = write_split(SplitPlan("box", "test", 2, 1.0), tmp_path, seed=4, workers=1)
    assert again == first
    assert kept.stat().st_mtime_ns == kept_stat, "the matching file was not rewritten"
    assert load_sequence(replaced).meta["seed"] == sequence_seed(4, "box", "test", 1)
    other_seed = write_split(SplitPlan("box", "test", 1, 1.0), tmp_path, seed=5, workers=1)
    assert other_seed["sequences"][0]["seed"] == sequence_seed(5, "box", "test", 0)
    assert load_sequence(kept).meta["seed"] == sequence_seed(5, "box", "test", 0)
