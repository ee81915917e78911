"""The browser viewer in a real browser: headless Chromium (Debian's), software WebGL.

Each test serves a scene, opens it, waits until the drawing settles and takes a screenshot
(written to the test's tmp folder), and checks the pixels where the hand and the object
project: the projection comes from the browser's own camera (which the page reports to the
server) and MuJoCo's pose of every geom, not from fixed pixel positions.
"""

from __future__ import annotations

import io
import signal
import subprocess
import time

import numpy as np
import pytest
import trimesh
from PIL import Image

from browser import chromium_page, settled_screenshot
from cli_process import hoic_command
from hoic.data import load_sequence
from hoic.data.bundled import bundled_sequences
from hoic.render.palette import ROLE_COLOURS, Role
from hoic.render.view import Viewer
from hoic.render.view.posing import PosedScene
from hoic.rotations import quat_to_matrix
from hoic.scene import frame_state

pytestmark = pytest.mark.browser

WIDTH, HEIGHT = 960, 640
FRAME = 0


def _png(data: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB")).astype(int)


def _client_camera(viewer: Viewer, timeout_s: float = 20.0):
    """The camera of the one connected browser, once it has reported it."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        clients = list(viewer.server.get_clients().values())
        if clients and clients[0].camera._state.update_timestamp > 0:
            return clients[0].camera
        time.sleep(0.1)
    raise TimeoutError("no browser reported its camera")


def _project(points_w: np.ndarray, camera) -> np.ndarray:
    """Pixel (column, row) of world points through the browser's camera: viser's camera frame
    is OpenCV's (x right, y down, z forward), its `fov` vertical, its image the canvas."""
    rotation_wc = quat_to_matrix(camera.wxyz)
    points_c = (points_w - camera.position) @ rotation_wc
    focal = 0.5 * camera.image_height / np.tan(0.5 * camera.fov)
    u = focal * points_c[:, 0] / points_c[:, 2] + 0.5 * camera.image_width
    v = focal * points_c[:, 1] / points_c[:, 2] + 0.5 * camera.image_height
    return np.stack([u, v], axis=1)


def _surface_points(posed: PosedScene, state, part: str, per_geom: int = 600) -> np.ndarray:
    """Points spread over the surfaces of the hand's or the object's posed geoms (world, m)."""
    pose = posed.pose(state)
    points = []
    for mesh, position, quat in zip(posed.meshes, pose.positions, pose.quats, strict=True):
        if mesh.part == part:
            surface = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
            local, _ = trimesh.sample.sample_surface(surface, per_geom, seed=0)
            points.append(local @ quat_to_matrix(quat).T + position)
    return np.concatenate(points)


def _canvas_pixels(page, pixels: np.ndarray) -> np.ndarray:
    """The pixels (N, 2) at which the page's topmost element is the 3-D canvas (not a panel
    or a notification drawn over it)."""
    inside = (
        (pixels[:, 0] >= 0) & (pixels[:, 0] < WIDTH) & (pixels[:, 1] >= 0) & (pixels[:, 1] < HEIGHT)
    )
    pixels = pixels[inside]
    on_canvas = page.evaluate(
        "points => points.map(([x, y]) => document.elementFromPoint(x + 0.5, y + 0.5)"
        "?.tagName === 'CANVAS')",
        pixels.tolist(),
    )
    return pixels[np.asarray(on_canvas, dtype=bool)]


def test_viewer_draws_hand_and_object_where_they_project(tmp_path):
    sequence = load_sequence(bundled_sequences("box")[0]).slice_frames(0, 30)
    posed = PosedScene(sequence.object, sequence.hand_scale)
    state = frame_state(sequence, FRAME)
    with Viewer(port=0) as viewer:
        viewer.add_sequence("box", sequence)
        with chromium_page(viewer.url, WIDTH, HEIGHT) as page:
            camera = _client_camera(viewer)
            drawn = _png(settled_screenshot(page, tmp_path / "viewer.png"))
            viewer.server.scene.get_handle_by_name("/sequences/0").visible = False
            empty = _png(settled_screenshot(page, tmp_path / "empty.png"))
            assert (camera.image_width, camera.image_height) == (WIDTH, HEIGHT)
            parts = {}
            for part in ("hand", "object"):
                uv = _project(_surface_points(posed, state, part), camera)
                parts[part] = np.unique(np.floor(uv).astype(int), axis=0)
            hand_only = {tuple(p) for p in parts["hand"]} - {tuple(p) for p in parts["object"]}
            object_only = {tuple(p) for p in parts["object"]} - {tuple(p) for p in parts["hand"]}
            hand = _canvas_pixels(page, np.array(sorted(hand_only)))
            obj = _canvas_pixels(page, np.array(sorted(object_only)))
    assert len(hand) > 100 and len(obj) > 30

    def changed(pixels: np.ndarray) -> np.ndarray:
        return np.abs(drawn[pixels[:, 1], pixels[:, 0]] - empty[pixels[:, 1], pixels[:, 0]]).max(1)

    assert (changed(hand) > 30).mean() > 0.9
    assert (changed(obj) > 30).mean() > 0.9
    # Away from both projections (40 px on), the two pictures are the same.
    every = np.concatenate([parts["hand"], parts["object"]])
    grid = np.stack(np.meshgrid(np.arange(0, WIDTH, 8), np.arange(0, HEIGHT, 8)), -1).reshape(-1, 2)
    far = grid[np.min(np.abs(grid[:, None] - every[None]).max(-1), axis=1) > 40]
    assert (changed(far) == 0).mean() > 0.99
    # The input's colours: an orange hand, a darker, redder object (green / red 0.67 and 0.35
    # in the palette, before shading).
    hand_rgb = np.median(drawn[hand[:, 1], hand[:, 0]], axis=0)
    object_rgb = np.median(drawn[obj[:, 1], obj[:, 0]], axis=0)
    assert hand_rgb[0] > hand_rgb[1] > hand_rgb[2] and object_rgb[0] > object_rgb[1]
    assert hand_rgb[1] / hand_rgb[0] > object_rgb[1] / object_rgb[0] + 0.15
    assert hand_rgb.sum() > object_rgb.sum()


def test_hoic_view_serves_a_bundled_file(tmp_path):
    path = bundled_sequences("box")[0]
    command = hoic_command("view", str(path), "--port", "0")
    with subprocess.Popen(command, stdout=subprocess.PIPE, text=True) as server:
        try:
            line = server.stdout.readline()
            assert line.startswith("viewing 1 sequence at http://127.0.0.1:"), line
            url = line.split(" at ")[1].split()[0]
            with chromium_page(url, WIDTH, HEIGHT) as page:
                page.get_by_text("fingertip error (mm)").wait_for(timeout=20_000)
                shot = _png(settled_screenshot(page, tmp_path / "hoic_view.png"))
        finally:
            server.send_signal(signal.SIGINT)
            try:
                out, _ = server.communicate(timeout=30)
            except subprocess.TimeoutExpired:
                server.kill()  # a viewer that ignores Ctrl-C fails the test instead of hanging it
                raise
    assert server.returncode == 0 and "stopped" in out
    # The input's orange hand and the truth's green ghost are drawn.
    red, green, blue = shot[..., 0], shot[..., 1], shot[..., 2]
    hand = ROLE_COLOURS[Role.INPUT].rgb255("hand")
    near_hand = np.abs(shot - np.array(hand)).max(-1) < 60
    greenish = (green > red + 30) & (green > blue + 30)
    assert near_hand.sum() > 500
    assert greenish.sum() > 200


def test_a_served_session_is_drawn_live(tmp_path):
    """`hoic serve --view`'s set-up: a streaming server whose sessions feed the viewer; the
    newest refined frame of a running session is drawn where its hand and object project."""
    from hoic.policy import Policy
    from hoic.policy.bundled_policies import bundled_policy_path
    from hoic.stream import Client, ServeConfig, StreamServer
    from hoic.stream.protocol import parse_refined

    clip = load_sequence(bundled_sequences("box")[0]).slice_frames(0, 90)
    policy = Policy.load(bundled_policy_path("box"))
    with Viewer(port=0) as viewer:

        def sinks(name, hello):
            return viewer.live_session(name, hello.object_name, hello.hand_scale)

        config = ServeConfig(port=0, workers=0)
        with StreamServer([policy], config, sinks).start() as server, Client(server.url) as client:
            welcome = client.open("box", clip.fps, clip.hand_scale)
            refined = []
            for t in range(clip.num_frames):
                client.send(frame_state(clip, t), t)
                refined += [m for m in client.poll() if m["type"] == "refined"]
            while len(refined) < clip.num_frames - welcome["lookahead"]:
                message = client.receive(30)
                refined += [message] if message["type"] == "refined" else []
            newest = parse_refined(refined[-1])
            session = server.sessions[welcome["session"]].sink
            deadline = time.monotonic() + 20
            while session.shown != newest.index and time.monotonic() < deadline:
                time.sleep(0.05)
            assert session.shown == newest.index
            with chromium_page(viewer.url, WIDTH, HEIGHT) as page:
                camera = _client_camera(viewer)
                drawn = _png(settled_screenshot(page, tmp_path / "live.png"))
                viewer.server.scene.get_handle_by_name(
                    f"/live/0_{welcome['session']}"
                ).visible = False
                empty = _png(settled_screenshot(page, tmp_path / "live_empty.png"))
            client.close_session()
    posed = PosedScene("box", clip.hand_scale)
    for part, least in (("hand", 100), ("object", 30)):
        uv = _project(_surface_points(posed, newest.state, part), camera)
        pixels = np.unique(np.floor(uv).astype(int), axis=0)
        inside = (pixels[:, 0] >= 0) & (pixels[:, 0] < WIDTH) & (pixels[:, 1] >= 0)
        pixels = pixels[inside & (pixels[:, 1] < HEIGHT)]
        assert len(pixels) > least
        change = np.abs(drawn[pixels[:, 1], pixels[:, 0]] - empty[pixels[:, 1], pixels[:, 0]])
        assert (change.max(1) > 30).mean() > 0.6, part
