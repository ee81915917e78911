"""Tests of the `hoic.sequence/1` format: validation, file round trips and the summary."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hoic.constants import FORMAT, HAND_JOINT_RANGES, HAND_JOINTS
from hoic.data import Sequence, load_sequence, save_sequence, summarize, validate_sequence
from hoic.errors import SequenceError, SequenceWarning
from hoic.paths import OBJECT_MANIFEST

NUM_FRAMES = 10
LOWER = np.array([HAND_JOINT_RANGES[j][0] for j in HAND_JOINTS])
UPPER = np.array([HAND_JOINT_RANGES[j][1] for j in HAND_JOINTS])


@pytest.fixture(autouse=True)
def _isolated_data_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    data = tmp_path / "hoic-data"
    monkeypatch.setenv("HOIC_DATA_DIR", str(data))
    return data


def _quat_about_z(angles: np.ndarray) -> np.ndarray:
    half = 0.5 * angles
    return np.stack([np.cos(half), np.zeros_like(half), np.zeros_like(half), np.sin(half)], -1)


def make_arrays(num_frames: int = NUM_FRAMES) -> dict[str, Any]:
    """Returns the arrays of a small valid sequence: smooth motion around a box."""
    t = np.linspace(0.0, 1.0, num_frames)
    hand_pos = np.stack([0.1 * t - 0.2, 0.05 * np.sin(t), 0.3 + 0.02 * t], -1)
    phase = np.sin(2.0 * np.pi * t)[:, None]
    joints = 0.5 * (LOWER + UPPER) + 0.25 * (UPPER - LOWER) * phase
    obj_pos = np.stack([0.1 * t, np.zeros_like(t), np.full_like(t, 0.05)], -1)
    return {
        "fps": np.float64(30.0),
        "object": np.str_("box"),
        "hand_root_pos": hand_pos,
        "hand_root_quat": _quat_about_z(0.5 * t),
        "hand_joints": joints,
        "obj_pos": obj_pos,
        "obj_quat": _quat_about_z(0.2 * t),
    }


def make_full_arrays() -> dict[str, Any]:
    """Returns a valid sequence with every optional key."""
    arrays = make_arrays()
    valid = np.ones(NUM_FRAMES, dtype=bool)
    valid[3] = False
    arrays["valid"] = valid
    for name in ("hand_root_pos", "hand_root_quat", "hand_joints", "obj_pos", "obj_quat"):
        arrays[f"gt_{name}"] = arrays[name].copy()
    arrays["gt_obj_pos"] = arrays["gt_obj_pos"] + 0.001
    arrays["camera_K"] = np.array([[600.0, 0.0, 320.0], [0.0, 600.0, 240.0], [0.0, 0.0, 1.0]])
    arrays["camera_T_cw"] = np.eye(4)
    arrays["image_size"] = np.array([640, 480])
    arrays["meta"] = np.str_(json.dumps({"source": "synthetic", "seed": 3}))
    for name in ("compensation_force", "compensation_torque", "residual_force", "residual_torque"):
        arrays[name] = np.linspace(0.0, 1.0, NUM_FRAMES * 3).reshape(NUM_FRAMES, 3)
    arrays["num_contacts"] = np.arange(NUM_FRAMES)
    return arrays


def assert_same(a: Sequence, b: Sequence) -> None:
    arrays_a, arrays_b = a.to_arrays(), b.to_arrays()
    assert sorted(arrays_a) == sorted(arrays_b)
    for key, value in arrays_a.items():
        other = arrays_b[key]
        assert np.asarray(value).dtype == np.asarray(other).dtype, key
        np.testing.assert_array_equal(value, other, err_msg=key)


def raises_on(arrays: dict[str, Any], field: str, match: str, **kwargs: Any) -> SequenceError:
    with pytest.raises(SequenceError, match=match) as info:
        validate_sequence(arrays, **kwargs)
    assert info.value.field == field
    return info.value


# Round trips and the file layer.


def test_round_trip_minimal(tmp_path: Path) -> None:
    seq = validate_sequence(make_arrays())
    path = save_sequence(seq, tmp_path / "seq.npz")
    loaded = load_sequence(path)
    assert_same(seq, loaded)
    assert loaded.valid is None
    assert loaded.gt == {}
    assert loaded.meta == {}
    assert loaded.extras == {}


def test_round_trip_every_optional_key(tmp_path: Path) -> None:
    seq = validate_sequence(make_full_arrays())
    loaded = load_sequence(save_sequence(seq, tmp_path / "full.npz"))
    assert_same(seq, loaded)
    assert loaded.meta == {"source": "synthetic", "seed": 3}
    assert loaded.valid is not None and not loaded.valid[3] and loaded.valid.sum() == 9
    assert sorted(loaded.gt) == sorted(
        ["hand_root_pos", "hand_root_quat", "hand_joints", "obj_pos", "obj_quat"]
    )
    np.testing.assert_allclose(loaded.gt["obj_pos"], loaded.obj_pos + 0.001)
    assert loaded.extras["num_contacts"].dtype == np.int64
    assert loaded.image_size is not None and loaded.image_size.tolist() == [640, 480]
    assert loaded.has_ground_truth


def test_file_stores_format_and_meta_as_strings(tmp_path: Path) -> None:
    path = save_sequence(validate_sequence(make_full_arrays()), tmp_path / "seq.npz")
    with np.load(path, allow_pickle=False) as archive:
        assert str(archive["format"]) == FORMAT
        assert json.loads(str(archive["meta"])) == {"source": "synthetic", "seed": 3}
        assert archive["hand_joints"].dtype == np.float64


def test_save_leaves_no_temporary_file(tmp_path: Path) -> None:
    seq = validate_sequence(make_arrays())
    save_sequence(seq, tmp_path / "out" / "seq.npz")
    save_sequence(seq, tmp_path / "out" / "seq.npz")
    assert [p.name for p in (tmp_path / "out").iterdir()] == ["seq.npz"]


def test_failed_write_keeps_existing_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "seq.npz"
    old = validate_sequence(make_arrays())
    save_sequence(old, path)
    before = path.read_bytes()

    def broken(*args: Any, **kwargs: Any) -> None:
        raise OSError("no space left on device")

    monkeypatch.setattr(np.lib.format, "write_array", broken)
    new = validate_sequence({**make_arrays(), "fps": np.float64(60.0)})
    with pytest.raises(SequenceError, match="no space left") as info:
        save_sequence(new, path)
    assert info.value.field == str(path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["seq.npz"]
    monkeypatch.undo()
    assert load_sequence(path).fps == 30.0


def test_save_rejects_invalid_sequence(tmp_path: Path) -> None:
    good = validate_sequence(make_arrays())
    bad = dataclasses.replace(good, fps=-1.0)
    with pytest.raises(SequenceError, match="positive"):
        save_sequence(bad, tmp_path / "bad.npz")
    assert not (tmp_path / "bad.npz").exists()


def test_save_rejects_meta_that_is_not_json(tmp_path: Path) -> None:
    good = validate_sequence(make_arrays())
    bad = dataclasses.replace(good, meta={"path": Path("x")})
    with pytest.raises(SequenceError, match="JSON") as info:
        save_sequence(bad, tmp_path / "bad.npz")
    assert info.value.field == "meta"


def test_load_missing_file(tmp_path: Path) -> None:
    with pytest.raises(SequenceError, match="no such file"):
        load_sequence(tmp_path / "absent.npz")


def test_load_text_file(tmp_path: Path) -> None:
    path = tmp_path / "notes.npz"
    path.write_text("hand,object\n1,2\n")
    with pytest.raises(SequenceError, match=r"is not an \.npz archive \(it starts with") as info:
        load_sequence(path)
    assert info.value.field == str(path)


def test_load_npy_file(tmp_path: Path) -> None:
    path = tmp_path / "array.npy"
    np.save(path, np.zeros(3))
    with pytest.raises(SequenceError, match=r"single \.npy array"):
        load_sequence(path)


def test_load_missing_format(tmp_path: Path) -> None:
    path = tmp_path / "raw.npz"
    np.savez(path, **make_arrays())
    with pytest.raises(SequenceError, match=r"not a hoic\.sequence/1 file") as info:
        load_sequence(path)
    assert info.value.field == "format"


def test_load_wrong_format(tmp_path: Path) -> None:
    path = tmp_path / "old.npz"
    np.savez(path, format=np.str_("hoic.sequence/0"), **make_arrays())
    with pytest.raises(SequenceError, match=r"hoic\.sequence/0") as info:
        load_sequence(path)
    assert info.value.field == "format"


def test_load_never_unpickles(tmp_path: Path) -> None:
    path = tmp_path / "pickled.npz"
    arrays = make_arrays()
    arrays["hand_joints"] = np.array([{"evil": 1}] * NUM_FRAMES, dtype=object)
    np.savez(path, format=np.str_(FORMAT), **arrays)
    with pytest.raises(SequenceError, match="unpickling") as info:
        load_sequence(path)
    assert info.value.field == "hand_joints"


def test_load_uses_known_objects(tmp_path: Path) -> None:
    seq = validate_sequence({**make_arrays(), "object": "mug"}, known_objects=["mug"])
    path = save_sequence(seq, tmp_path / "mug.npz")
    with pytest.raises(SequenceError, match="unknown object 'mug'"):
        load_sequence(path)
    assert load_sequence(path, known_objects=["mug"]).object == "mug"


# The Sequence itself.


def test_properties() -> None:
    seq = validate_sequence(make_arrays())
    assert seq.num_frames == NUM_FRAMES
    assert seq.duration == pytest.approx((NUM_FRAMES - 1) / 30.0)
    assert not seq.has_ground_truth
    assert seq.valid_mask.tolist() == [True] * NUM_FRAMES


def test_validated_arrays_are_read_only_copies() -> None:
    arrays = make_arrays()
    seq = validate_sequence(arrays)
    with pytest.raises(ValueError, match="read-only"):
        seq.obj_pos[0, 0] = 1.0
    arrays["obj_pos"][0, 0] = 1.0
    assert seq.obj_pos[0, 0] == 0.0


def test_float32_is_widened() -> None:
    arrays = make_arrays()
    arrays["hand_joints"] = arrays["hand_joints"].astype(np.float32)
    seq = validate_sequence(arrays)
    assert seq.hand_joints.dtype == np.float64
    np.testing.assert_allclose(seq.hand_joints, make_arrays()["hand_joints"], atol=1e-6)


def test_slice_frames() -> None:
    seq = validate_sequence(make_full_arrays())
    part = seq.slice_frames(2, 6)
    assert part.num_frames == 4
    np.testing.assert_array_equal(part.hand_joints, seq.hand_joints[2:6])
    np.testing.assert_array_equal(part.gt["obj_pos"], seq.gt["obj_pos"][2:6])
    np.testing.assert_array_equal(part.extras["num_contacts"], [2, 3, 4, 5])
    assert part.valid is not None and part.valid.tolist() == [True, False, True, True]
    assert part.camera_K is seq.camera_K
    with pytest.raises(SequenceError, match="at least 2"):
        seq.slice_frames(5, 6)


# Validation errors.


def test_not_a_mapping() -> None:
    with pytest.raises(SequenceError, match="mapping"):
        validate_sequence([1, 2, 3])  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "key",
    ["fps", "object", "hand_root_pos", "hand_root_quat", "hand_joints", "obj_pos", "obj_quat"],
)
def test_missing_required_key(key: str) -> None:
    arrays = make_arrays()
    del arrays[key]
    err = raises_on(arrays, key, "required key is missing")
    assert err.frame is None
    assert f"add {key}" in str(err)


def test_unknown_key_suggests_the_right_one() -> None:
    arrays = make_arrays()
    arrays["hand_joint"] = arrays.pop("hand_joints")
    err = raises_on(arrays, "hand_joint", "unknown key")
    assert "did you mean 'hand_joints'" in str(err)
    assert "allowed keys are" in str(err)


def test_ground_truth_of_a_non_pose_field_is_unknown() -> None:
    raises_on({**make_arrays(), "gt_fps": np.float64(30.0)}, "gt_fps", "allowed keys")


def test_wrong_width() -> None:
    arrays = make_arrays()
    arrays["hand_joints"] = arrays["hand_joints"][:, :19]
    err = raises_on(arrays, "hand_joints", r"shape \(10, 19\), expected \(T, 20\)")
    assert "HAND_JOINTS order" in str(err)


def test_wrong_number_of_dimensions() -> None:
    arrays = make_arrays()
    arrays["obj_quat"] = arrays["obj_quat"].reshape(-1)
    raises_on(arrays, "obj_quat", r"shape \(40,\)")


def test_inconsistent_frame_counts() -> None:
    arrays = make_arrays()
    arrays["obj_pos"] = arrays["obj_pos"][:9]
    err = raises_on(arrays, "obj_pos", "has 9 frames, hand_root_pos has 10")
    assert "same number of frames" in str(err)


def test_ragged_list_is_a_sequence_error() -> None:
    arrays = make_arrays()
    arrays["obj_pos"] = [[0.0, 0.0, 0.0], [0.0, 0.0]] * 5
    raises_on(arrays, "obj_pos", "rectangular")


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("hand_root_pos", np.zeros((NUM_FRAMES, 3), dtype=np.int64), "dtype int64"),
        ("obj_quat", np.full((NUM_FRAMES, 4), None, dtype=object), "dtype object"),
        ("hand_joints", np.full((NUM_FRAMES, 20), "0.1"), "dtype <U3"),
        ("valid", np.ones(NUM_FRAMES, dtype=np.int64), "expected bool"),
        ("fps", np.str_("30"), "expected a number"),
        ("fps", np.array([30.0]), "expected a number"),
        ("object", np.int64(3), "expected a str"),
        ("num_contacts", np.zeros(NUM_FRAMES), "expected integer"),
    ],
)
def test_wrong_dtype(key: str, value: Any, match: str) -> None:
    err = raises_on({**make_arrays(), key: value}, key, match)
    assert "Fix:" in str(err)


@pytest.mark.parametrize(
    ("key", "frame", "bad"),
    [
        ("hand_root_pos", 4, np.nan),
        ("hand_joints", 0, np.inf),
        ("obj_quat", 9, -np.inf),
        ("gt_obj_pos", 2, np.nan),
        ("residual_force", 7, np.nan),
    ],
)
def test_non_finite_value_names_the_frame(key: str, frame: int, bad: float) -> None:
    arrays = make_full_arrays()
    value = np.array(arrays[key], dtype=np.float64)
    value[frame, 1] = bad
    value[-1, 0] = np.nan  # a later bad frame must not be the one reported
    arrays[key] = value
    err = raises_on(arrays, key, r"non-finite value \[.*(nan|inf)")
    assert err.frame == frame
    assert "valid = False" in str(err)


def test_quaternion_far_from_unit_norm() -> None:
    arrays = make_arrays()
    arrays["hand_root_quat"] = arrays["hand_root_quat"].copy()
    arrays["hand_root_quat"][6] *= 1.01
    err = raises_on(arrays, "hand_root_quat", "norm 1.01")
    assert err.frame == 6
    assert "wxyz" in str(err)


def test_zero_quaternion_is_an_error_not_a_division() -> None:
    arrays = make_arrays()
    arrays["obj_quat"] = arrays["obj_quat"].copy()
    arrays["obj_quat"][2] = 0.0
    assert raises_on(arrays, "obj_quat", "norm 0").frame == 2


def test_quaternion_slightly_off_is_normalised() -> None:
    arrays = make_arrays()
    scale = np.linspace(1.0 - 9e-4, 1.0 + 9e-4, NUM_FRAMES)[:, None]
    arrays["obj_quat"] = arrays["obj_quat"] * scale
    arrays["obj_quat"][1] *= -1.0  # same rotation; the sign must be kept
    seq = validate_sequence(arrays)
    np.testing.assert_allclose(np.linalg.norm(seq.obj_quat, axis=1), 1.0, atol=1e-12)
    assert seq.obj_quat[1, 0] < 0.0
    np.testing.assert_allclose(seq.obj_quat[0], make_arrays()["obj_quat"][0], atol=1e-12)


@pytest.mark.parametrize("fps", [0.0, -30.0, np.nan, np.inf])
def test_bad_fps(fps: float) -> None:
    err = raises_on({**make_arrays(), "fps": np.float64(fps)}, "fps", "positive finite")
    assert err.frame is None


def test_integer_fps_is_accepted() -> None:
    assert validate_sequence({**make_arrays(), "fps": 25}).fps == 25.0


def test_single_frame() -> None:
    arrays = {key: value[:1] if np.ndim(value) else value for key, value in make_arrays().items()}
    err = raises_on(arrays, "hand_root_pos", "1 frame")
    assert "two or more frames" in str(err)


def test_unknown_object() -> None:
    err = raises_on({**make_arrays(), "object": "teapot"}, "object", "unknown object 'teapot'")
    assert "box, bottle, banana" in str(err)
    assert "hoic assets import" in str(err)


def test_known_objects_override() -> None:
    arrays = {**make_arrays(), "object": np.str_("teapot")}
    assert validate_sequence(arrays, known_objects=["teapot"]).object == "teapot"
    raises_on(make_arrays(), "object", "unknown object 'box'", known_objects=["teapot"])


def test_imported_object_is_known(_isolated_data_dir: Path) -> None:
    folder = _isolated_data_dir / "objects" / "mug"
    folder.mkdir(parents=True)
    (folder / OBJECT_MANIFEST).write_text("{}")
    assert validate_sequence({**make_arrays(), "object": "mug"}).object == "mug"


@pytest.mark.parametrize("key", ["hand_root_pos", "obj_pos", "gt_hand_root_pos"])
def test_millimetre_positions_rejected(key: str) -> None:
    arrays = make_full_arrays()
    arrays[key] = arrays[key] * 1000.0  # frame 0 of the hand track is at x = -200 mm
    err = raises_on(arrays, key, "looks like millimetres")
    assert err.frame == 0
    assert "divide by 1000" in str(err)


def test_joint_angles_slightly_outside_are_clipped_with_a_warning() -> None:
    arrays = make_arrays()
    joints = arrays["hand_joints"].copy()
    pip = HAND_JOINTS.index("index_pip")
    abd = HAND_JOINTS.index("ring_abd")
    joints[2, pip] = UPPER[pip] + 0.05
    joints[5, pip] = LOWER[pip] - 0.02
    joints[7, abd] = UPPER[abd] + 0.3
    arrays["hand_joints"] = joints
    with pytest.warns(SequenceWarning, match=r"clipped 3 value\(s\).*worst: ring_abd") as record:
        seq = validate_sequence(arrays)
    assert len(record) == 1
    assert seq.hand_joints[2, pip] == UPPER[pip]
    assert seq.hand_joints[5, pip] == LOWER[pip]
    assert seq.hand_joints[7, abd] == UPPER[abd]
    untouched = np.ones_like(joints, dtype=bool)
    untouched[[2, 5, 7], [pip, pip, abd]] = False
    np.testing.assert_array_equal(seq.hand_joints[untouched], joints[untouched])


def test_ground_truth_joints_are_clipped_too() -> None:
    arrays = make_full_arrays()
    arrays["gt_hand_joints"] = arrays["gt_hand_joints"].copy()
    arrays["gt_hand_joints"][0, 0] = UPPER[0] + 0.1
    with pytest.warns(SequenceWarning, match="gt_hand_joints: clipped 1 value"):
        seq = validate_sequence(arrays)
    assert seq.gt["hand_joints"][0, 0] == UPPER[0]


def test_joint_angles_far_outside_are_an_error() -> None:
    arrays = make_arrays()
    arrays["hand_joints"] = np.rad2deg(arrays["hand_joints"])
    err = raises_on(arrays, "hand_joints", "rad outside its range")
    assert err.frame == 0
    assert "np.deg2rad" in str(err)


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("camera_K", np.eye(4), r"shape \(4, 4\), expected \(3, 3\)"),
        ("camera_K", np.full((3, 3), np.nan), "non-finite"),
        ("camera_T_cw", np.eye(3), r"expected \(4, 4\)"),
        ("camera_T_cw", np.full((4, 4), np.inf), "non-finite"),
        ("camera_T_cw", np.eye(4)[::-1].copy(), r"last row is \[1"),
        ("image_size", np.array([640.0, 480.0]), "dtype float64"),
        ("image_size", np.array([640, 480, 3]), r"shape \(3,\)"),
        ("image_size", np.array([640, 0]), "positive"),
        ("meta", np.str_("{source: tracker}"), "not valid JSON"),
        ("meta", np.str_("[1, 2]"), "JSON list, expected an object"),
        ("meta", np.array([1.0]), "shape"),
    ],
)
def test_bad_camera_and_meta(key: str, value: Any, match: str) -> None:
    err = raises_on({**make_arrays(), key: value}, key, match)
    assert err.frame is None


def test_integer_intrinsics_are_accepted() -> None:
    K = np.array([[600, 0, 320], [0, 600, 240], [0, 0, 1]])  # noqa: N806
    seq = validate_sequence({**make_arrays(), "camera_K": K})
    assert seq.camera_K is not None and seq.camera_K.dtype == np.float64


def test_bad_extras() -> None:
    raises_on(
        {**make_arrays(), "compensation_torque": np.zeros((NUM_FRAMES, 4))},
        "compensation_torque",
        r"expected \(T, 3\)",
    )
    counts = np.zeros(NUM_FRAMES, dtype=np.int64)
    counts[4] = -1
    assert (
        raises_on({**make_arrays(), "num_contacts": counts}, "num_contacts", "negative").frame == 4
    )


# The summary.


def test_summarize() -> None:
    text = summarize(validate_sequence(make_full_arrays()))
    assert "frames:          10 (9 valid)" in text
    assert "object:          box" in text
    assert "duration:        0.300 s" in text
    assert "gt_obj_pos" in text
    assert "root position:   x -0.200..-0.100" in text
    assert "image 640x480 px" in text
    assert "num_contacts" in text
    assert "seed" in text


def test_summarize_minimal() -> None:
    text = summarize(validate_sequence(make_arrays(3)))
    assert "frames:          3 (3 valid)" in text
    assert "ground truth:    no" in text
    assert "extras:          no" in text
    assert "meta" not in text
    assert len(text.splitlines()) == 10
