"""`hoic experiment ceiling` on short ground-truth sequences: the benchmark world's servos and
contacts replaying its own targets follow the truth far closer than the authors' servos on the
true poses, and the grip prior holds what the poses alone drop; the report's layout, the cache,
and the errors for bad input."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from hoic.cli import main
from hoic.data import load_sequence, save_sequence
from hoic.data.bundled import bundled_sequences
from hoic.errors import ConfigError, SequenceError
from hoic.experiments.ceiling import CeilingConfig, candidate_config, track_ground_truth

SECONDS = 6.0


@pytest.fixture(scope="module")
def benchmark(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A benchmark folder with one bundled box sequence as its ``val`` split."""
    folder = tmp_path_factory.mktemp("ceiling")
    path = bundled_sequences("box")[0]
    save_sequence(load_sequence(path), folder / "box" / "val" / "box_val_000.npz")
    return folder


def test_matched_servos_replaying_the_truth_beat_the_authors_servos(
    benchmark: Path, tmp_path: Path, capsys
):
    out = tmp_path / "ceiling"
    args = ["experiment", "ceiling", "--data", str(benchmark), "--objects", "box"]
    args += ["--seconds", str(SECONDS), "--candidates", "authors,gt_world", "--workers", "1"]
    assert main([*args, "--out", str(out)]) == 0
    assert "| `gt_world` | replay |" in capsys.readouterr().out
    results = json.loads((out / "results.json").read_text())
    box = results["objects"]["box"]
    assert box["sequences"] == ["box_val_000"]
    authors, matched = box["authors"]["pd"], box["gt_world"]["replay"]
    # the benchmark's own servos and targets reproduce its fingertips within a few mm, far
    # closer than the authors' soft servos on the same poses (measured: 1.2 vs 10.8 mm)
    assert matched["tip_err_mm"] < 3.0 < authors["tip_err_mm"]
    assert matched["tip_err_mm"] < 0.5 * box["input"]["tip_err_mm"]
    assert matched["obj_pos_err_mm"] < authors["obj_pos_err_mm"]
    assert matched["sim_us_per_step"] > 0.0
    assert set(matched) == {
        "tip_err_mm",
        "obj_pos_err_mm",
        "obj_rot_err_deg",
        "resets_per_min",
        "sim_us_per_step",
    }
    # every job is cached: a rerun reads them back and gives the same figures
    cached = sorted((out / "cache").glob("*.json"))
    assert len(cached) == 4
    stamps = [p.stat().st_mtime_ns for p in cached]
    assert main([*args, "--out", str(out)]) == 0
    again = json.loads((out / "results.json").read_text())["objects"]["box"]
    assert [p.stat().st_mtime_ns for p in cached] == stamps
    assert again["gt_world"]["replay"]["tip_err_mm"] == matched["tip_err_mm"]


def test_replay_needs_servo_targets_and_unknown_names_are_refused():
    sequence = load_sequence(bundled_sequences("box")[0]).slice_frames(0, 10)
    gt = {k: v for k, v in sequence.gt.items() if k != "servo_targets"}
    without = dataclasses.replace(sequence, gt=gt)
    with pytest.raises(SequenceError, match="gt_servo_targets"):
        track_ground_truth(without, candidate_config("authors"), "replay")
    with pytest.raises(ConfigError, match=r"'stiffest' is not one; fix: use some of authors"):
        CeilingConfig(candidates=("authors", "stiffest"))
    with pytest.raises(ConfigError, match=r"CeilingConfig\.seconds"):
        CeilingConfig(seconds=0.0)


def test_the_grip_prior_holds_what_the_poses_alone_drop():
    """PD tracking of the true poses of the first 10 s of the bundled box sequence in the
    refinement's physics drops the box again and again (measured: 168 resets a minute); with
    the grip prior pressing the fingers the truth puts on the box, it holds (0)."""
    sequence = load_sequence(bundled_sequences("box")[0]).slice_frames(0, 301)
    poses = track_ground_truth(sequence, candidate_config("gt_world_mu07"), "pd")
    grip = track_ground_truth(sequence, candidate_config("gt_world_mu07_grip10"), "pd")
    assert poses["resets_per_min"] >= 30.0
    assert grip["resets_per_min"] <= 0.1 * poses["resets_per_min"]
    assert grip["obj_pos_err_mm"] < poses["obj_pos_err_mm"]
