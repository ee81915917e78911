"""Tests of `hoic evaluate` (`hoic.evaluate.runner`): the table of every metric for every
column, the per-frame plot and the side-by-side video."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from hoic.cli import main
from hoic.data import Sequence, load_sequence, save_sequence
from hoic.data.bundled import bundled_sequences
from hoic.errors import SequenceError
from hoic.evaluate.metric_records import SEQUENCE_METRICS
from hoic.evaluate.metrics import MetricsConfig
from hoic.evaluate.runner import EvaluationConfig, evaluate_refinement
from hoic.evaluate.support import compensation_share
from hoic.policy import Policy
from hoic.refine import refine_sequence

pytestmark = pytest.mark.render
FRAMES = 24


@pytest.fixture(scope="module")
def clip() -> Sequence:
    return load_sequence(bundled_sequences("box")[0]).slice_frames(0, FRAMES)


@pytest.fixture(scope="module")
def refined(untrained_box_policy: Path, clip: Sequence) -> Sequence:
    return refine_sequence(Policy.load(untrained_box_policy), clip).sequence


def test_every_metric_for_every_column(
    clip: Sequence, refined: Sequence, tmp_path: Path, monkeypatch
) -> None:
    monkeypatch.chdir(tmp_path)
    config = EvaluationConfig(baselines=True, metrics=MetricsConfig(iou_scale=0.25))
    result = evaluate_refinement(clip, refined, tmp_path / "report", config)
    report = json.loads((tmp_path / "report" / "metrics.json").read_text())
    assert report["columns"] == ["input", "smoothing", "pd_only", "hoic"]
    for key in SEQUENCE_METRICS:
        for column in report["columns"]:
            value = report["metrics"][key][column]
            assert value is not None and math.isfinite(value), (key, column)
    # the input's errors are the tracker's, measured against the ground truth
    truth = np.asarray(clip.gt["obj_pos"])
    expected = 1000.0 * np.linalg.norm(clip.obj_pos - truth, axis=1).mean()
    assert report["metrics"]["obj_pos_err_mm"]["input"] == pytest.approx(expected)
    # compensation: the refinement's, and none for PD tracking
    assert report["metrics"]["comp_share"]["pd_only"] == 0.0
    assert report["metrics"]["comp_share"]["hoic"] > 0.0
    assert report["metrics"]["comp_share"]["input"] is None
    # who carries the object: only the simulated columns have contact forces
    assert report["metrics"]["contact_support"]["input"] is None
    for column in ("pd_only", "hoic"):
        assert 0.0 <= report["metrics"]["contact_support"][column] <= 1.0
    markdown = (tmp_path / "report" / "table.md").read_text()
    assert "| metric | input | smoothing | pd_only | hoic |" in markdown
    assert (tmp_path / "report" / "frames.png").stat().st_size > 10_000
    video = iio.imread(tmp_path / "report" / "compare.mp4")
    # input and refinement side by side (480 × 360 px each), the grasp view over the camera's
    assert video.shape == (FRAMES, 720, 960, 3)
    assert set(result.sequences) == {"input", "smoothing", "pd_only", "hoic"}


def test_compensation_share_is_the_weight_fraction() -> None:
    force = np.array([[0.0, 0.0, 2.0], [0.0, 3.0, 4.0]])  # norms 2 and 5
    seq = load_sequence(bundled_sequences("box")[0]).slice_frames(0, 2)
    seq = dataclasses.replace(seq, extras={"compensation_force": force})
    assert compensation_share(seq, mass=0.5, gravity=10.0) == pytest.approx(3.5 / 5.0)


def test_evaluate_command_refuses_another_input(
    clip: Sequence, refined: Sequence, tmp_path: Path, capsys
) -> None:
    other = save_sequence(clip.slice_frames(0, FRAMES - 4), tmp_path / "short.npz")
    out = save_sequence(refined, tmp_path / "refined.npz")
    code = main(["evaluate", "--input", str(other), "--refined", str(out), "--out", str(tmp_path)])
    assert code != 0
    assert "refined frames" in capsys.readouterr().err
    with pytest.raises(SequenceError, match="refined object"):
        evaluate_refinement(clip, dataclasses.replace(refined, object="bottle"), tmp_path)


def test_lost_frames_get_metrics_of_their_own(
    untrained_box_policy: Path, clip: Sequence, tmp_path: Path
) -> None:
    valid = np.ones(FRAMES, dtype=bool)
    valid[8:12] = False
    lossy = dataclasses.replace(clip, valid=valid)
    refined = refine_sequence(Policy.load(untrained_box_policy), lossy).sequence
    config = EvaluationConfig(metrics=MetricsConfig(iou_scale=0.25), video=False)
    result = evaluate_refinement(lossy, refined, tmp_path / "report", config)
    report = json.loads((tmp_path / "report" / "metrics.json").read_text())
    for column in ("input", "hoic"):
        frames = result.evaluations[column].frames
        for key, values in (("tip_err_mm", frames.tip_err_mm), ("obj_iou", frames.obj_iou)):
            assert report["lost_frames"][key][column] == pytest.approx(values[~valid].mean())
            assert report["valid_frames"][key][column] == pytest.approx(values[valid].mean())
        assert report["metrics"]["tip_err_mm"][column] == pytest.approx(frames.tip_err_mm.mean())
        assert report["lost_frames"]["hand_accel"][column] is None  # a whole sequence's
    everything = result.evaluations["hoic"].summary_over(np.ones(FRAMES, dtype=bool))
    summary = result.evaluations["hoic"].summary
    for key in SEQUENCE_METRICS:
        if not key.endswith("accel"):
            assert everything[key] == pytest.approx(summary[key]), key
    markdown = (tmp_path / "report" / "table.md").read_text()
    assert "## The 20 valid frames of 24" in markdown and "## The 4 lost frames of 24" in markdown
