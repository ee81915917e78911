"""`hoic experiment table2` end to end on one short sequence with an untrained policy: the table
and JSON layout, determinism, and the cache keyed on the policy file; the spread statistics and
the benchmark folder layout."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from hoic.cli import main
from hoic.data import load_sequence, save_sequence
from hoic.data.bundled import bundled_sequences
from hoic.errors import ConfigError
from hoic.experiments.table2 import (
    PAPER_TABLE2,
    Table2Config,
    run_table2,
    sequences_of,
    spread,
)

FRAMES = 30


@pytest.fixture(scope="module")
def inputs(untrained_box_policy: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``policies/box.{json,safetensors}`` and ``sequences/box_test_000.npz`` (30 frames)."""
    folder = tmp_path_factory.mktemp("table2")
    (folder / "policies").mkdir()
    for suffix in (".json", ".safetensors"):
        shutil.copy(untrained_box_policy.with_suffix(suffix), folder / "policies" / f"box{suffix}")
    first = bundled_sequences("box")[0]
    save_sequence(load_sequence(first).slice_frames(0, FRAMES), folder / "sequences" / first.name)
    return folder


@pytest.mark.render
@pytest.mark.slow
def test_table2_layout_determinism_and_cache(inputs: Path, tmp_path: Path, monkeypatch, capsys):
    options = ["--objects", "box", "--iou-scale", "0.25"]
    options += ["--policies", str(inputs / "policies"), "--sequences", str(inputs / "sequences")]
    assert main(["experiment", "table2", *options, "--out", str(tmp_path / "a")]) == 0
    printed = capsys.readouterr().out
    assert "## box" in printed
    assert "| metric | input | smoothing | pd_only | hoic | paper |" in printed
    assert "| APE (px) ↓ |" in printed and "| 13.09 |" in printed  # the paper's box figure
    for row in ("Contact support", "Compensation share", "Fingertip error", "Object IoU"):
        assert f"| {row} (" in printed
    results = json.loads((tmp_path / "a" / "results.json").read_text())
    box = results["objects"]["box"]
    assert set(box["columns"]) == {"input", "smoothing", "pd_only", "hoic"}
    assert [s["name"] for s in box["sequences"]] == ["box_test_000"]
    assert box["sequences"][0]["columns"] == box["columns"]  # the mean of one sequence
    assert box["columns"]["hoic"]["contact_support"] is not None
    assert box["columns"]["input"]["comp_share"] is None
    assert box["policy"]["samples"] == 0 and len(box["policy"]["sha256"]) == 64
    assert box["paper"] == PAPER_TABLE2["box"]
    assert (tmp_path / "a" / "box" / "box_test_000" / "frames.png").is_file()
    assert (tmp_path / "a" / "table2.md").read_text() in printed

    # deterministic: a fresh evaluation gives the same numbers
    config = Table2Config(objects=("box",), iou_scale=0.25)
    again = run_table2(
        config, tmp_path / "b", policies=inputs / "policies", data=inputs / "sequences"
    )
    assert json.loads((tmp_path / "b" / "results.json").read_text()) == results
    assert again["objects"]["box"]["policy"] == box["policy"]

    # the same policy file: no refinement, the cached numbers
    import hoic.experiments.table2 as table2

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("evaluated again")

    monkeypatch.setattr(table2, "evaluate_jobs", refuse)
    assert main(["experiment", "table2", *options, "--out", str(tmp_path / "a")]) == 0
    assert json.loads((tmp_path / "a" / "results.json").read_text()) == results
    # another IoU resolution is another evaluation
    with pytest.raises(AssertionError, match="evaluated again"):
        run_table2(
            Table2Config(objects=("box",), iou_scale=0.5),
            tmp_path / "a",
            policies=inputs / "policies",
            data=inputs / "sequences",
        )


def test_bad_objects_and_folders_are_named(
    inputs: Path, tmp_path: Path, monkeypatch, capsys
) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ConfigError, match="objects"):
        Table2Config(objects=("box", "box"))
    with pytest.raises(ConfigError, match="iou_scale"):
        Table2Config(iou_scale=0.0)
    policies, sequences = inputs / "policies", inputs / "sequences"
    with pytest.raises(ConfigError, match=r"objects = 'mug' is not an object.*box, bottle"):
        run_table2(Table2Config(objects=("mug",)), tmp_path, policies=policies)
    with pytest.raises(ConfigError, match=r"holds no bottle\.json; fix: export"):
        run_table2(Table2Config(objects=("box", "bottle")), tmp_path, policies=policies)
    with pytest.raises(ConfigError, match=r"holds no box_\*\.npz"):
        run_table2(Table2Config(objects=("box",)), tmp_path, policies=policies, data=policies)
    assert main(["experiment", "table2", "--objects", "mug", "--sequences", str(sequences)]) == 2
    assert "objects = 'mug'" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())  # nothing written before the inputs are checked


def test_spread_gives_mean_sample_std_and_the_worst_sequence_by_direction() -> None:
    nan = float("nan")
    per_sequence = {
        "a": {"hoic": {"ape_px": 10.0, "obj_iou": 0.5, "resets": 2.0, "comp_share": nan}},
        "b": {"hoic": {"ape_px": 14.0, "obj_iou": 0.7, "resets": 9.0, "comp_share": nan}},
        "c": {"hoic": {"ape_px": 12.0, "obj_iou": 0.3, "resets": 4.0, "comp_share": nan}},
    }
    stats = spread(per_sequence)
    assert stats["columns"]["hoic"]["ape_px"] == pytest.approx(12.0)
    assert stats["std"]["hoic"]["ape_px"] == pytest.approx(2.0)  # sample std, n - 1
    # lower is better for APE and resets: the worst is the largest; IoU: the smallest
    assert (stats["worst"]["hoic"]["ape_px"], stats["worst_sequence"]["hoic"]["ape_px"]) == (
        14.0,
        "b",
    )
    assert stats["worst_sequence"]["hoic"]["resets"] == "b"
    assert (stats["worst"]["hoic"]["obj_iou"], stats["worst_sequence"]["hoic"]["obj_iou"]) == (
        0.3,
        "c",
    )
    assert stats["worst_sequence"]["hoic"]["comp_share"] is None  # missing everywhere
    one = spread({"a": per_sequence["a"]})
    assert one["std"]["hoic"]["ape_px"] == 0.0 and one["worst"]["hoic"]["ape_px"] == 10.0


def test_a_benchmark_folder_gives_each_objects_test_or_named_split(tmp_path: Path) -> None:
    for name in ("box", "bottle"):
        for split in ("val", "test"):
            folder = tmp_path / name / split
            folder.mkdir(parents=True)
            for k in range(2):
                (folder / f"{name}_{split}_{k:03d}.npz").touch()
    assert [p.name for p in sequences_of("box", tmp_path)] == [
        "box_test_000.npz",
        "box_test_001.npz",
    ]
    assert [p.name for p in sequences_of("box", tmp_path, "val")] == [
        "box_val_000.npz",
        "box_val_001.npz",
    ]
    flat = tmp_path / "bottle" / "val"
    assert [p.name for p in sequences_of("bottle", flat)] == [
        "bottle_val_000.npz",
        "bottle_val_001.npz",
    ]
    with pytest.raises(ConfigError, match=r"data = .* holds no banana_\*\.npz, nor banana/test/"):
        sequences_of("banana", tmp_path)
