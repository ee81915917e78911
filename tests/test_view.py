"""The browser viewer without a browser: MuJoCo's posing of the drawn meshes, contacts, the
live sessions' history and threads, bad input, and `hoic view`'s errors."""

from __future__ import annotations

import ctypes
import os
import platform
import signal
import subprocess
import threading
import time

import numpy as np
import pytest

from cli_process import hoic_command
from hoic.cli import main
from hoic.data import load_sequence
from hoic.data.bundled import bundled_sequences
from hoic.errors import ConfigError, SequenceError
from hoic.refine.control import RefinedFrame
from hoic.render.view import Viewer
from hoic.render.view import viewer as viewer_module
from hoic.render.view.posing import PosedScene
from hoic.rotations import quat_to_matrix
from hoic.scene import HandObjectState, frame_state, set_state
from hoic.scene.state import read_hand_points


@pytest.fixture(scope="module")
def box():
    """The first 40 frames of a bundled box sequence (hand and box in contact)."""
    return load_sequence(bundled_sequences("box")[0]).slice_frames(0, 40)


def _world(mesh, position, quat) -> np.ndarray:
    return mesh.vertices @ quat_to_matrix(quat).T + position


def test_posed_object_mesh_is_the_asset_at_the_sequence_pose(box):
    posed = PosedScene(box.object, box.hand_scale)
    t = 25
    pose = posed.pose(frame_state(box, t))
    (k,) = [i for i, mesh in enumerate(posed.meshes) if mesh.part == "object"]
    drawn = _world(posed.meshes[k], pose.positions[k], pose.quats[k])
    asset = posed.scene.object.visual_vertices @ quat_to_matrix(box.obj_quat[t]).T + box.obj_pos[t]
    # every drawn vertex is one of the asset's, placed by the file's object pose
    distance = np.linalg.norm(drawn[:, None] - asset[None], axis=-1).min(axis=1)
    assert len(drawn) == len(asset) and distance.max() < 1e-6


def test_posed_fingertips_end_the_distal_capsules(box):
    posed = PosedScene(box.object, box.hand_scale)
    state = frame_state(box, 10)
    pose = posed.pose(state)
    points = np.empty((21, 3))
    read_hand_points(posed.scene, points)
    tips = points[16:]
    distal = [k for k, mesh in enumerate(posed.meshes) if mesh.name.endswith("_distal")]
    assert len(distal) == 5
    for tip, k in zip(tips, distal, strict=True):
        surface = _world(posed.meshes[k], pose.positions[k], pose.quats[k])
        radius = posed.scene.model.geom_size[posed.scene.index.hand_geoms[k], 0]
        # the tip site sits on the capsule's axis end: a capsule vertex lies about a radius off
        assert np.linalg.norm(surface - tip, axis=1).min() <= radius + 1e-3


def test_contacts_are_where_hand_and_object_touch(box):
    posed = PosedScene(box.object, box.hand_scale)
    touching = posed.pose(frame_state(box, 20))
    assert len(touching.contacts) > 0
    half = np.asarray(posed.scene.object.box_half_size)
    local = (touching.contacts - box.obj_pos[20]) @ quat_to_matrix(box.obj_quat[20])
    centre = posed.scene.data.xipos[posed.scene.index.object_body]
    assert np.all(np.abs(local) <= half + 0.006)  # on the box's surface, up to penetration
    np.testing.assert_allclose(touching.object_com, centre)
    state = frame_state(box, 20)
    lifted = HandObjectState(
        state.hand_root_pos + np.array([0.0, 0.0, 0.4]),
        state.hand_root_quat,
        state.hand_joints,
        state.obj_pos,
        state.obj_quat,
    )
    assert len(posed.pose(lifted).contacts) == 0


def _refined_frame(sequence, t: int) -> RefinedFrame:
    return RefinedFrame(
        index=t,
        state=frame_state(sequence, t),
        compensation=np.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.01]),
        residual=np.zeros(6),
        contact=np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0]),
        num_contacts=3,
        reset=False,
    )


def test_live_session_keeps_a_bounded_history_from_many_threads(box, monkeypatch):
    monkeypatch.setattr(viewer_module, "HISTORY_FRAMES", 50)
    frames = [_refined_frame(box, t) for t in range(box.num_frames)]
    with Viewer(port=0) as viewer:
        session = viewer.live_session("cam0", box.object, box.hand_scale)
        counter = iter(range(10_000))
        lock = threading.Lock()

        def send() -> None:
            for _ in range(60):
                with lock:
                    index = next(counter)
                frame = frames[index % len(frames)]
                session.add_frame(index, frame.state, frame)

        threads = [threading.Thread(target=send) for _ in range(4)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        assert session.frames_kept == 50
        last = 239
        session.add_frame(last, None, frames[0])  # the tracker lost this one
        deadline = time.monotonic() + 10
        while session.shown != last and time.monotonic() < deadline:
            time.sleep(0.02)
        assert session.shown == last
        root = "/live/0_cam0"
        assert viewer.server.scene.get_handle_by_name(root) is not None
        with pytest.raises(ConfigError, match="cam0"):
            viewer.live_session("cam0", box.object, box.hand_scale)
        session.close()
        assert viewer.server.scene.get_handle_by_name(root) is None
        viewer.live_session("cam0", box.object, box.hand_scale).close()  # the id is free again


def test_bad_sequences_are_refused(box):
    with Viewer(port=0) as viewer:
        viewer.add_sequence("a", box, errors={"tip (mm)": np.zeros(box.num_frames)})
        with pytest.raises(ConfigError, match="'a' is taken"):
            viewer.add_sequence("a", box)
        with pytest.raises(SequenceError, match=r"errors\['tip \(mm\)'\].*\(39,\)"):
            viewer.add_sequence("b", box, errors={"tip (mm)": np.zeros(39)})
        with pytest.raises(SequenceError, match=r"truth.*30 frames"):
            viewer.add_sequence("c", box, truth=box.slice_frames(0, 30))
    with pytest.raises(ConfigError, match="port = 70000"):
        Viewer(port=70000)


def test_scrubbing_draws_the_frame_and_its_numbers(box):
    truth = box.slice_frames(0, box.num_frames)
    errors = {"fingertip error (mm)": np.arange(box.num_frames) * 1.5}
    with Viewer(port=0) as viewer:
        viewer.add_sequence("box", box, truth=truth, errors=errors)
        with pytest.raises(ConfigError, match="frame 40"):
            viewer.show_frame(40)
        viewer.show_frame(12)
        assert "**frame 12**" in viewer._info.content
        assert "fingertip error (mm): 18.0" in viewer._info.content
        # the drawn meshes are MuJoCo's pose of frame 12
        reference = PosedScene(box.object, box.hand_scale)
        set_state(reference.scene, frame_state(box, 12))
        handle = viewer.server.scene.get_handle_by_name("/sequences/0/pose/object_visual")
        np.testing.assert_allclose(
            handle.position,
            reference.scene.data.geom_xpos[reference.scene.index.object_visual_geom],
            atol=1e-6,
        )


def test_hoic_view_reports_a_bad_file_before_serving(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a sequence")
    assert main(["view", str(bad), "--port", "0"]) == 2
    error = capsys.readouterr().err
    assert "bad.npz" in error and "viewing" not in error


@pytest.mark.skipif(
    platform.system() != "Linux" or platform.machine() != "x86_64",
    reason="sends the signal to one thread with the x86-64 Linux tgkill system call",
)
def test_hoic_view_stops_on_ctrl_c_that_lands_on_a_server_thread():
    """A process-directed SIGINT goes to any of the viewer's threads; the one that gets it
    must still stop `hoic view` (it hung when the main thread waited without a timeout)."""
    command = hoic_command("view", str(bundled_sequences("box")[0]), "--port", "0")
    with subprocess.Popen(command, stdout=subprocess.PIPE, text=True) as view:
        try:
            assert view.stdout.readline().startswith("viewing 1 sequence at")
            others = [int(t) for t in os.listdir(f"/proc/{view.pid}/task") if int(t) != view.pid]
            assert others  # the server's threads
            time.sleep(1.0)  # the main thread is waiting by then
            tgkill = 234
            ctypes.CDLL(None, use_errno=True).syscall(tgkill, view.pid, max(others), signal.SIGINT)
            out, _ = view.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            view.kill()
            raise
    assert view.returncode == 0 and "stopped" in out
