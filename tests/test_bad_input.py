"""Bad input and unsafe outputs: each case exits 2 with a message that names the field, prints
no traceback, and leaves every file that existed before unchanged."""

from __future__ import annotations

import hashlib
import io
import json
import logging
import os
import shutil
import stat
import zipfile
from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh

from hoic.cli import main
from hoic.data import is_refined_sequence, load_sequence, save_sequence, sequence_files
from hoic.data.bundled import bundled_sequences
from hoic.data.validate import validate_sequence
from hoic.errors import SequenceError
from hoic.io_utils import atomic_path, write_text_atomic
from hoic.policy.bundled_policies import resolve_policy
from hoic.scene import build_scene


@pytest.fixture(scope="module")
def short_input(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Ten frames of a bundled box sequence (ground truth included)."""
    sequence = load_sequence(bundled_sequences("box")[0]).slice_frames(0, 10)
    return save_sequence(sequence, tmp_path_factory.mktemp("input") / "box_short.npz")


def _digest(folder: Path) -> dict[str, str]:
    return {
        str(path.relative_to(folder)): hashlib.sha256(path.read_bytes()).hexdigest()
        for path in sorted(folder.rglob("*"))
        if path.is_file()
    }


def _fails(args: list[str], capsys: pytest.CaptureFixture[str], *needles: str) -> None:
    """Runs the command and checks: exit 2, each needle in the message, no traceback."""
    try:
        code = main(args)
    except SystemExit as exit_info:  # argparse refuses a flag value
        code = exit_info.code
    captured = capsys.readouterr()
    message = captured.err + captured.out
    assert code == 2, message
    assert "Traceback" not in message
    for needle in needles:
        assert needle in message


def test_refine_refuses_to_write_onto_its_input(
    short_input: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    source = shutil.copy(short_input, tmp_path / "in.npz")
    before = _digest(tmp_path)
    args = ["refine", "--pd-only", "--input", str(source), "--out", str(source)]
    _fails(args, capsys, "--out", "is the input file")
    assert _digest(tmp_path) == before


def test_refine_keeps_an_unrelated_file_unless_told_to_overwrite_it(
    short_input: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    notes = tmp_path / "notes.txt"
    notes.write_text("my notes\n")
    before = _digest(tmp_path)
    args = ["refine", "--pd-only", "--input", str(short_input), "--out", str(notes)]
    _fails(args, capsys, "--out", "--overwrite")
    _fails([*args[:-1], str(tmp_path)], capsys, "--out", "is a folder")
    assert _digest(tmp_path) == before
    # a refinement's own output is rewritten, and --overwrite replaces anything else
    out = tmp_path / "refined.npz"
    for _ in range(2):
        assert main([*args[:-1], str(out)]) == 0
    assert is_refined_sequence(out) and not is_refined_sequence(short_input)
    assert main([*args, "--overwrite"]) == 0
    assert is_refined_sequence(notes)


def test_loaders_skip_the_leftovers_of_an_interrupted_write(
    short_input: Path, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    shutil.copy(short_input, tmp_path / "box_000.npz")
    (tmp_path / ".box_001.0123456789ab.tmp.npz").write_bytes(b"PK\x03\x04 half written")
    with caplog.at_level(logging.WARNING):
        files = sequence_files(tmp_path)
    assert [path.name for path in files] == ["box_000.npz"]
    assert ".box_001.0123456789ab.tmp.npz" in caplog.text


def test_a_file_that_is_no_archive_is_named_so(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fake = tmp_path / "fake.npz"
    fake.write_text("frame,x,y\n0,1,2\n")
    _fails(["data", "validate", str(fake)], capsys, str(fake), "is not an .npz archive")
    assert fake.read_text() == "frame,x,y\n0,1,2\n"


def test_a_header_that_declares_more_than_the_file_holds_is_refused(
    short_input: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    forged = tmp_path / "forged.npz"
    with zipfile.ZipFile(short_input) as src, zipfile.ZipFile(forged, "w") as out:
        for info in src.infolist():
            data = src.read(info.filename)
            if info.filename == "obj_pos.npy":  # 10¹² frames declared, 100 bytes held
                header = io.BytesIO()
                np.lib.format.write_array_header_1_0(
                    header, {"descr": "<f8", "fortran_order": False, "shape": (10**12, 3)}
                )
                data = header.getvalue() + bytes(100)
            out.writestr(info.filename, data)
    _fails(["data", "validate", str(forged)], capsys, "obj_pos", "declares shape", "corrupt")


def test_a_sequence_longer_than_the_frame_limit_is_refused_before_it_is_read(
    short_input: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    before = _digest(short_input.parent)
    for command in (["data", "validate", str(short_input)], ["refine", "--pd-only"]):
        if command[0] == "refine":
            command += ["--input", str(short_input), "--out", str(tmp_path / "out.npz")]
        _fails([*command, "--max-frames", "9"], capsys, "frames", "10 is more than", "--max-frames")
    assert main(["data", "validate", str(short_input), "--max-frames", "10"]) == 0
    with pytest.raises(
        SequenceError, match=r"frames: 10 \(0.0 min at 30 Hz\) is more than the limit of 9"
    ):
        validate_sequence(load_sequence(short_input).to_arrays(), max_frames=9)  # in memory
    assert _digest(short_input.parent) == before and not (tmp_path / "out.npz").exists()


@pytest.mark.parametrize(
    ("change", "needles"),
    [
        (lambda meta: meta.pop("training"), ("'training' is missing",)),
        (
            lambda meta: meta["env"].__setitem__("future_frames", 3),
            ("observation_size", "env.future_frames"),
        ),
        (
            lambda meta: meta.__setitem__("hidden", [7]),
            ("layer sizes [617, 256, 256, 26]", "p.json's [617, 7, 26]"),
        ),
    ],
    ids=["no training key", "future frames unlike the weights", "layers unlike the weights"],
)
def test_a_policy_description_unlike_its_weights_is_refused(
    change, needles, short_input: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    shipped = Path(str(resolve_policy("box")))
    shutil.copy(shipped.with_suffix(".safetensors"), tmp_path / "p.safetensors")
    meta = json.loads(shipped.with_suffix(".json").read_text())
    change(meta)
    (tmp_path / "p.json").write_text(json.dumps(meta))
    before = _digest(tmp_path)
    out = tmp_path / "out.npz"
    args = ["refine", "--policy", str(tmp_path / "p"), "--input", str(short_input)]
    _fails([*args, "--out", str(out)], capsys, "p.json", *needles)
    assert _digest(tmp_path) == before


@pytest.mark.parametrize(
    ("args", "flag"),
    [
        (["data", "synth", "--object", "box", "--split", "train", "--minutes", "1"], "--duration"),
        (["data", "synth", "--object", "box", "--split", "train", "--minutes", "1"], "--workers"),
        (["data", "synth", "--object", "box", "--split", "train", "--duration", "5"], "--minutes"),
        (["train", "--object", "box", "--data", "x"], "--samples"),
        (["train", "--object", "box", "--data", "x"], "--workers"),
        (["demo"], "--frames"),
    ],
)
@pytest.mark.parametrize("value", ["0", "-3", "nan", "ten"])
def test_zero_negative_and_non_numbers_are_refused(
    args: list[str], flag: str, value: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _fails([*args, flag, value, "--out", str(tmp_path / "out")], capsys, flag, value)
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize(
    ("command", "needle"),
    [
        (["data", "plot", "{input}", "--out", "{tmp}/plot"], "does not end in .png"),
        (["render", "--input", "{input}", "--out", "{tmp}"], "is a folder"),
        (["render", "--input", "{input}", "--out", "{tmp}/video.avi"], "does not end in .mp4"),
        (["scene", "--object", "box", "--png", "{tmp}/scene.jpg"], "does not end in .png"),
    ],
)
def test_outputs_of_the_wrong_kind_are_refused(
    command: list[str],
    needle: str,
    short_input: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    args = [part.format(input=short_input, tmp=tmp_path) for part in command]
    _fails(args, capsys, needle)
    assert not any(tmp_path.iterdir())


def test_an_unstable_step_writes_no_log_file_into_the_working_directory(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    monkeypatch.chdir(tmp_path)
    scene = build_scene("box")
    scene.data.qvel[0] = np.nan
    with caplog.at_level(logging.DEBUG, logger="hoic.mujoco"):
        mujoco.mj_step(scene.model, scene.data)
    assert "simulation is unstable" in caplog.text
    assert not any(tmp_path.iterdir())


def test_outputs_get_the_permissions_the_umask_gives_even_from_a_writer_that_sets_its_own(
    tmp_path: Path,
) -> None:
    previous = os.umask(0o027)
    try:
        with atomic_path(tmp_path / "weights.bin") as tmp:
            tmp.unlink()  # as safetensors does: a new file of mode 0600
            os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT, 0o600))
        write_text_atomic(tmp_path / "notes.json", "{}")
    finally:
        os.umask(previous)
    for name in ("weights.bin", "notes.json"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == 0o640
    assert sorted(path.name for path in tmp_path.iterdir()) == ["notes.json", "weights.bin"]


@pytest.mark.parametrize(
    ("mesh", "flags", "needles"),
    [
        (trimesh.creation.box((0.05, 0.05, 1e-12)), [], ("thick", "at least 0.5 mm")),
        (
            trimesh.creation.icosphere(subdivisions=2, radius=0.03),
            ["--max-faces", "100"],
            ("320 faces", "--max-faces"),
        ),
    ],
    ids=["a sheet 1e-9 mm thick", "more faces than allowed"],
)
def test_meshes_that_would_crash_or_cost_too_much_are_refused(
    mesh: trimesh.Trimesh,
    flags: list[str],
    needles: tuple[str, ...],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    path = tmp_path / "part.stl"
    mesh.export(path)
    before = _digest(tmp_path)
    args = ["assets", "import", str(path), "--name", "part", "--mass", "0.1", *flags]
    _fails(args, capsys, "part.stl", *needles)
    assert _digest(tmp_path) == before  # nothing imported
