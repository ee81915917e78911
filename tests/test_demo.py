"""The demo (`hoic.demo`, `make demo`) end to end on 30 frames of the box with an untrained
policy: the per-object files, the summary, and a missing policy."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from hoic.cli import main
from hoic.data import load_sequence
from hoic.demo import DemoConfig, ObjectDemo, format_summary, run_demo
from hoic.errors import AssetError, ConfigError
from hoic.evaluate.targets import TARGETS
from hoic.policy.bundled_policies import bundled_policy_path

pytestmark = pytest.mark.render
FRAMES = 30
COLUMNS = ["input", "smoothing", "pd_only", "hoic"]


@pytest.fixture(scope="module")
def policies(untrained_box_policy: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder holding only ``box.json`` and ``box.safetensors``."""
    folder = tmp_path_factory.mktemp("policies")
    for suffix in (".json", ".safetensors"):
        shutil.copy(untrained_box_policy.with_suffix(suffix), folder / f"box{suffix}")
    return folder


@pytest.fixture(scope="module")
def demo(policies: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, ObjectDemo]:
    out = tmp_path_factory.mktemp("demo") / "out"
    config = DemoConfig(objects=("box",), workers=1, frames=FRAMES, video=False, policies=policies)
    results = run_demo(out, config)
    assert [r.object_name for r in results] == ["box"]
    return out, results[0]


def test_the_object_files(demo: tuple[Path, ObjectDemo]) -> None:
    out, result = demo
    folder = out / "box"
    names = {"refined.npz", "table.md", "table.csv", "metrics.json", "frames.png", "targets.md"}
    assert {p.name for p in result.files} == names
    assert all(p.parent == folder and p.is_file() for p in result.files)
    assert not (folder / "compare.mp4").exists()  # video=False
    refined = load_sequence(folder / "refined.npz")
    assert refined.object == "box" and refined.num_frames == FRAMES
    assert not refined.gt and "compensation_force" in refined.extras
    report = json.loads((folder / "metrics.json").read_text())
    assert report["columns"] == COLUMNS
    assert report["metrics"] == result.metrics
    for column in COLUMNS:
        assert report["metrics"]["tip_err_mm"][column] is not None
        assert report["metrics"]["obj_iou"][column] is not None
    assert (folder / "targets.md").read_text() == result.targets + "\n"
    assert result.targets.count("\n") == 1 + len(TARGETS)
    assert result.targets_met[1] == len(TARGETS)
    assert result.sequence == "box_test_000.npz"
    assert (folder / "table.md").read_text().startswith(result.table.split("\n")[0])


def test_the_summary_holds_every_object(demo: tuple[Path, ObjectDemo]) -> None:
    out, result = demo
    assert (out / "summary.md").read_text() == format_summary([result])
    summary = (out / "summary.md").read_text()
    assert summary.startswith(f"## box (box_test_000.npz: {result.resets} resets")
    met, total = result.targets_met
    assert f"Targets met: {met} of {total}" in summary and result.table in summary
    assert json.loads((out / "summary.json").read_text()) == {
        "box": {
            "sequence": "box_test_000.npz",
            "metrics": result.metrics,
            "targets_met": [met, total],
            "resets": result.resets,
            "seconds": result.seconds,
        }
    }
    assert result.seconds > 0.0


def test_a_missing_policy_names_the_object(policies: Path, tmp_path: Path) -> None:
    with pytest.raises(AssetError, match="'no_such_object'"):
        bundled_policy_path("no_such_object")
    with pytest.raises(AssetError, match="'no_such_object'"):
        run_demo(tmp_path / "a", DemoConfig(objects=("no_such_object",), workers=1))
    # a policies folder without the object's policy
    with pytest.raises(ConfigError, match=r"holds no bottle\.json; fix: export the bottle"):
        run_demo(tmp_path / "b", DemoConfig(objects=("bottle",), workers=1, policies=policies))
    assert not (tmp_path / "a" / "summary.json").exists()


@pytest.mark.slow
def test_demo_command(demo: tuple[Path, ObjectDemo], policies: Path, tmp_path: Path, capsys):
    _, result = demo
    options = ["--workers", "1", "--frames", str(FRAMES), "--no-video", "--objects", "box"]
    out = tmp_path / "cli"
    assert main(["demo", *options, "--policies", str(policies), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "## box (box_test_000.npz" in printed
    assert "box: wrote refined.npz, " in printed and "targets.md" in printed
    assert f"wrote {out}/summary.md and summary.json" in printed
    summary = json.loads((out / "summary.json").read_text())
    assert summary["box"]["metrics"] == result.metrics  # deterministic
