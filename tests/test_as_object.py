"""Refining a sequence of an imported scan with the policy of the object it is a scan of
(``as_object`` / ``--as-object``), offline, streaming and from the command line."""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

import numpy as np
import pytest

from hoic.assets.importer import import_mesh
from hoic.assets.meshes import box_mesh
from hoic.assets.objects import BUILTIN_MASSES
from hoic.cli import main
from hoic.config import DecompositionConfig
from hoic.data import Sequence, load_sequence, save_sequence
from hoic.data.bundled import bundled_sequences
from hoic.errors import ConfigError, SequenceError
from hoic.evaluate.metrics import MetricsConfig, evaluate_sequence, ground_truth_of
from hoic.policy import Policy
from hoic.policy.bundled_policies import bundled_policy_path
from hoic.refine import StreamingRefiner, refine_sequence
from hoic.scene.state import frame_state
from synthetic_scans import make_scan

FRAMES = 70
"""Frames of the clips: the shipped policies stream after their 61-frame finger window."""
SCAN = "real_box"


@pytest.fixture(scope="module")
def box_clip() -> Sequence:
    """The first frames of the first bundled box test sequence (with its ground truth)."""
    return load_sequence(bundled_sequences("box")[0]).slice_frames(0, FRAMES)


@pytest.fixture(scope="module")
def shipped_box() -> Policy:
    return Policy.load(bundled_policy_path("box"))


@pytest.fixture
def scan_clip(box_clip: Sequence, tmp_path: Path) -> Sequence:
    """The box clip with its object replaced by a noisy, broken scan of the box, imported (into
    this test's data folder) as ``real_box``."""
    scan = make_scan(box_mesh().subdivide().subdivide(), seed=0, noise=0.0005)
    source = tmp_path / "real_box.ply"
    scan.mesh.export(source)
    fast = DecompositionConfig(threshold=0.3, mcts_iterations=20, preprocess_resolution=30)
    result = import_mesh(source, SCAN, mass=BUILTIN_MASSES["box"], config=fast)
    assert result.repair.dropped_faces == scan.fragment_faces
    return dataclasses.replace(box_clip, object=SCAN)


def test_a_scan_is_refined_with_its_objects_policy_on_request(
    shipped_box: Policy,
    box_clip: Sequence,
    scan_clip: Sequence,
    caplog: pytest.LogCaptureFixture,
) -> None:
    with caplog.at_level(logging.WARNING, logger="hoic.refine"):
        refined = refine_sequence(shipped_box, scan_clip, as_object="box").sequence
    assert "refining 'real_box' with the policy trained for 'box'" in caplog.text
    assert refined.object == SCAN and refined.num_frames == FRAMES
    assert refined.meta["refinement"]["as_object"] == "box"
    assert refined.meta["refinement"]["method"] == "hoic"
    # the scan's own geometry is simulated, not the built-in box's
    builtin = refine_sequence(shipped_box, box_clip).sequence
    assert "as_object" not in builtin.meta["refinement"]
    assert not np.array_equal(refined.obj_pos, builtin.obj_pos)
    # and the shipped policy holds the scan as it holds the box
    gap = np.linalg.norm(refined.obj_pos - builtin.obj_pos, axis=1)
    assert gap.max() < 0.01
    # and close to the ground truth (the built-in box's refinement: 4.8 mm)
    truth = ground_truth_of(scan_clip)
    summary = evaluate_sequence(refined, truth, MetricsConfig(render_iou=False)).summary
    assert summary["obj_pos_err_mm"] < 10.0


def test_without_as_object_the_refusal_names_it(shipped_box: Policy, scan_clip: Sequence) -> None:
    with pytest.raises(SequenceError) as info:
        refine_sequence(shipped_box, scan_clip)
    message = str(info.value)
    assert message.startswith("object: is 'real_box', the policy was trained for 'box'")
    assert "--as-object box" in message and "as_object='box'" in message
    with pytest.raises(ConfigError, match=r"^as_object = 'bottle': the policy was trained for"):
        refine_sequence(shipped_box, scan_clip, as_object="bottle")
    with pytest.raises(ConfigError, match=r"^object 'real_box': .*--as-object box"):
        StreamingRefiner(shipped_box, SCAN)
    with pytest.raises(ConfigError, match=r"^as_object = 'banana'"):
        StreamingRefiner(shipped_box, SCAN, as_object="banana")
    # naming the policy's own object for the policy's object changes nothing
    assert StreamingRefiner(shipped_box, "box", as_object="box").as_object is None


def test_a_scan_streams_as_it_refines_offline(shipped_box: Policy, scan_clip: Sequence) -> None:
    offline = refine_sequence(shipped_box, scan_clip, as_object="box").sequence
    refiner = StreamingRefiner(shipped_box, SCAN, hand_scale=scan_clip.hand_scale, as_object="box")
    assert refiner.as_object == "box"
    frames = [f for t in range(FRAMES) for f in refiner.push(frame_state(scan_clip, t))]
    frames += refiner.flush()
    streamed = np.array([f.state.obj_pos for f in frames])
    np.testing.assert_array_equal(streamed, offline.obj_pos)


def test_refine_command_as_object(
    scan_clip: Sequence, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    source = save_sequence(dataclasses.replace(scan_clip, gt={}), tmp_path / "scan.npz")
    out = tmp_path / "refined.npz"
    command = ["refine", "--policy", "box", "--input", str(source), "--out", str(out)]
    assert main(command) != 0
    assert "Fix: use a policy of 'real_box'" in capsys.readouterr().err
    assert not out.exists()
    assert main([*command, "--as-object", "bottle"]) != 0
    assert "as_object = 'bottle'" in capsys.readouterr().err
    assert main([*command, "--as-object", "box"]) == 0
    assert "with the policy of 'box'" in capsys.readouterr().out
    refined = load_sequence(out)
    assert refined.object == SCAN and refined.meta["refinement"]["as_object"] == "box"
    pd_only = ["refine", "--pd-only", "--as-object", "box", "--input", str(source)]
    assert main([*pd_only, "--out", str(tmp_path / "pd.npz")]) != 0
    assert "pass --as-object only with --policy" in capsys.readouterr().err
