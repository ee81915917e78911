"""`evaluate_sequences`: several motions against one truth, rendering each truth frame once,
give exactly the numbers of `evaluate_sequence` of each."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from hoic.data import Sequence, load_sequence
from hoic.data.bundled import bundled_sequences
from hoic.data.sequence import HAND_SCALE_KEY
from hoic.evaluate.baselines import smooth_and_push_out
from hoic.evaluate.metric_records import SEQUENCE_METRICS
from hoic.evaluate.metrics import (
    MetricsConfig,
    evaluate_sequence,
    evaluate_sequences,
    ground_truth_of,
)

pytestmark = pytest.mark.render
FRAMES = 24
CONFIG = MetricsConfig(iou_scale=0.5)


@pytest.fixture(scope="module")
def columns() -> tuple[dict[str, Sequence], Sequence]:
    """Motions of one 24-frame cut and their truth: the tracker input, a shifted and a smoothed
    copy, the input on a smaller hand, the truth itself (sharing the truth's hand), the input
    without a camera (the truth's is used) and the input through another camera."""
    cut = load_sequence(bundled_sequences("box")[0]).slice_frames(100, 100 + FRAMES)
    truth = ground_truth_of(cut)
    kinematic = dataclasses.replace(cut, gt={})
    shifted = dataclasses.replace(
        kinematic,
        hand_root_pos=kinematic.hand_root_pos + np.array([0.0, 0.0, 0.01]),
        obj_pos=kinematic.obj_pos + np.array([0.008, 0.0, -0.004]),
    )
    smaller = dataclasses.replace(kinematic, meta={**kinematic.meta, HAND_SCALE_KEY: 0.9})
    no_camera = dataclasses.replace(kinematic, camera_K=None, camera_T_cw=None, image_size=None)
    zoomed = np.diag([1.2, 1.2, 1.0]) @ kinematic.camera_K
    sequences = {
        "input": kinematic,
        "shifted": shifted,
        "smoothed": smooth_and_push_out(kinematic),
        "smaller_hand": smaller,
        "truth": dataclasses.replace(truth),
        "no_camera": no_camera,
        "zoomed": dataclasses.replace(kinematic, camera_K=zoomed),
    }
    return sequences, truth


def test_the_columns_differ_where_the_test_needs_them_to(columns) -> None:
    sequences, truth = columns
    scales = {name: s.hand_scale for name, s in sequences.items()}
    assert scales["smaller_hand"] == 0.9
    assert scales["truth"] == truth.hand_scale != scales["input"]
    assert not np.allclose(sequences["smoothed"].hand_joints, sequences["input"].hand_joints)


@pytest.mark.slow
def test_several_columns_give_exactly_each_column_alone(columns) -> None:
    sequences, truth = columns
    together = evaluate_sequences(sequences, truth, CONFIG)
    assert list(together) == list(sequences)
    for name, sequence in sequences.items():
        alone = evaluate_sequence(sequence, truth, CONFIG)
        assert list(together[name].summary) == list(SEQUENCE_METRICS)
        for key in SEQUENCE_METRICS:
            a, b = together[name].summary[key], alone.summary[key]
            assert a == b or (math.isnan(a) and math.isnan(b)), (name, key, a, b)
        for field in dataclasses.fields(alone.frames):
            np.testing.assert_array_equal(
                getattr(together[name].frames, field.name),
                getattr(alone.frames, field.name),
                err_msg=f"{name}: {field.name}",
            )
    iou = {name: e.frames.obj_iou for name, e in together.items()}
    assert all(np.isfinite(v).all() for v in iou.values())
    assert iou["truth"].tolist() == [1.0] * FRAMES
    assert iou["shifted"].mean() < iou["input"].mean() < 1.0
    # the truth's camera stands in for a missing one; another camera sees other silhouettes
    np.testing.assert_array_equal(iou["no_camera"], iou["input"])
    assert not np.array_equal(iou["zoomed"], iou["input"])
    assert not np.array_equal(iou["smaller_hand"], iou["input"])


def test_without_rendering_the_iou_is_missing_in_every_column(columns) -> None:
    sequences, truth = columns
    config = MetricsConfig(render_iou=False)
    together = evaluate_sequences({k: sequences[k] for k in ("input", "truth")}, truth, config)
    for evaluation in together.values():
        assert np.isnan(evaluation.frames.obj_iou).all()
        assert math.isnan(evaluation.summary["obj_iou"])
    assert together["truth"].summary["tip_err_mm"] == 0.0
