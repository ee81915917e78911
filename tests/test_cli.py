"""The `hoic` command: every sub-command's help, and the acceptance paths end to end."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh

from hoic.cli import main
from hoic.data import save_sequence, validate_sequence

COMMANDS = [
    [],
    ["assets"],
    ["assets", "hand"],
    ["assets", "import"],
    ["assets", "list"],
    ["data"],
    ["data", "validate"],
    ["scene"],
    ["demo"],
]


@pytest.mark.parametrize("command", COMMANDS, ids=lambda c: " ".join(c) or "hoic")
def test_every_command_has_help(command, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main([*command, "--help"])
    assert exit_info.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: hoic")
    assert "--help" in out


def test_console_script_is_installed():
    script = Path(sys.executable).parent / "hoic"
    result = subprocess.run([script, "--version"], capture_output=True, text=True, check=True)
    assert result.stdout.startswith("hoic ")


def test_assets_hand_writes_mjcf_with_26_dofs(tmp_path, capsys):
    out = tmp_path / "h.xml"
    assert main(["assets", "hand", "--out", str(out)]) == 0
    model = mujoco.MjModel.from_xml_path(str(out))
    assert model.nq == 26 and model.nu == 26


def _sequence_arrays(frames: int = 5) -> dict[str, np.ndarray]:
    t = np.linspace(0.0, 1.0, frames)[:, None]
    return {
        "format": np.array("hoic.sequence/1"),
        "fps": np.array(30.0),
        "object": np.array("box"),
        "hand_root_pos": np.c_[0.1 * t, 0 * t, 0.7 + 0 * t],
        "hand_root_quat": np.tile([1.0, 0.0, 0.0, 0.0], (frames, 1)),
        "hand_joints": np.full((frames, 20), 0.05),
        "obj_pos": np.c_[0 * t, 0.05 + 0 * t, 0.7 + 0 * t],
        "obj_quat": np.tile([1.0, 0.0, 0.0, 0.0], (frames, 1)),
    }


def test_data_validate_prints_a_summary(tmp_path, capsys):
    path = save_sequence(validate_sequence(_sequence_arrays()), tmp_path / "ok.npz")
    assert main(["data", "validate", str(path)]) == 0
    out = capsys.readouterr().out
    assert "5" in out and "box" in out


def test_data_validate_names_the_nan_field_and_frame(tmp_path, capsys):
    arrays = _sequence_arrays()
    arrays["obj_pos"][3, 1] = np.nan
    path = tmp_path / "nan.npz"
    np.savez(path, **arrays)
    assert main(["data", "validate", str(path)]) != 0
    err = capsys.readouterr().err
    assert "obj_pos" in err and "frame 3" in err


def test_assets_import_suggests_millimetres(tmp_path, capsys):
    mesh_path = tmp_path / "brick.stl"
    trimesh.creation.box(extents=(40.0, 60.0, 100.0)).export(mesh_path)  # millimetres
    assert main(["assets", "import", str(mesh_path), "--name", "brick", "--mass", "0.1"]) != 0
    assert "--units mm" in capsys.readouterr().err
    args = ["assets", "import", str(mesh_path), "--name", "brick", "--mass", "0.1"]
    assert main([*args, "--units", "mm"]) == 0
    assert "brick" in capsys.readouterr().out
    assert main(["assets", "list"]) == 0
    listing = capsys.readouterr().out
    assert "brick" in listing and "banana" in listing


@pytest.mark.render
def test_scene_renders_a_png(tmp_path):
    out = tmp_path / "box.png"
    assert main(["scene", "--object", "box", "--png", str(out)]) == 0
    assert out.stat().st_size > 10_000
