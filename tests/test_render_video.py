"""Comparison videos and still strips (`hoic.render.video`, `hoic render`), rendered with EGL."""

from __future__ import annotations

import dataclasses

import imageio.v2 as imageio
import mujoco
import numpy as np
import pytest
from PIL import Image

from hoic.cli import main
from hoic.data import load_sequence, save_sequence
from hoic.data.bundled import bundled_sequences
from hoic.errors import ConfigError, SequenceError
from hoic.render.video import (
    GRASP_DIRECTION_PALM,
    Layout,
    RenderConfig,
    grasp_track,
    parse_frame_range,
    render_comparison,
    render_strip,
    sequence_scene,
    strip_frames,
)
from hoic.rotations import quat_from_axis_angle, quat_multiply, quat_to_matrix

pytestmark = pytest.mark.render

WIDTH, HEIGHT = 160, 120
SHIFT = np.array([0.08, 0.0, 0.0])
"""How far the compared copy moves the object (m, world)."""


@pytest.fixture(scope="module")
def box():
    """The first 12 frames of a bundled box sequence."""
    return load_sequence(bundled_sequences("box")[0]).slice_frames(0, 12)


@pytest.fixture(scope="module")
def moved(box):
    """The same frames with the object 8 cm further along world x."""
    return dataclasses.replace(box, obj_pos=box.obj_pos + SHIFT)


@pytest.fixture(autouse=True)
def _quiet_mujoco(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes MUJOCO_LOG.TXT on warnings


def _object_box(sequence, t: int, dilate: int) -> np.ndarray:
    """Mask (HEIGHT, WIDTH) of the bounding box of the object's projected vertices in frame t,
    through the tracker camera at the panel size, grown by `dilate` px."""
    scene = sequence_scene(sequence, WIDTH, HEIGHT)
    rotation = quat_to_matrix(sequence.obj_quat[t])
    vertices_w = scene.object.visual_vertices @ rotation.T + sequence.obj_pos[t]
    camera = (scene.camera_T_cw @ np.c_[vertices_w, np.ones(len(vertices_w))].T)[:3]
    u, v, _ = (scene.camera_K @ camera) / camera[2]
    mask = np.zeros((HEIGHT, WIDTH), dtype=bool)
    rows = slice(max(0, int(v.min()) - dilate), max(0, int(np.ceil(v.max())) + dilate))
    cols = slice(max(0, int(u.min()) - dilate), max(0, int(np.ceil(u.max())) + dilate))
    mask[rows, cols] = True
    return mask


def _dynamic_silhouette(sequence, t: int) -> np.ndarray:
    """Mask (HEIGHT, WIDTH) of the pixels where the hand or the object is seen in frame t."""
    from hoic.scene import frame_state, set_state

    scene = sequence_scene(sequence, WIDTH, HEIGHT)
    set_state(scene, frame_state(sequence, t))
    with mujoco.Renderer(scene.model, height=HEIGHT, width=WIDTH) as renderer:
        renderer.enable_segmentation_rendering()
        renderer.update_scene(scene.data, camera=scene.index.camera)
        seg = renderer.render()
    moving = [*scene.index.hand_geoms, scene.index.object_visual_geom]
    return np.isin(seg[..., 0], moving) & (seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM)


def _grow(mask: np.ndarray, pixels: int) -> np.ndarray:
    grown = mask.copy()
    for axis in (0, 1):
        for shift in range(1, pixels + 1):
            grown |= np.roll(mask, shift, axis) | np.roll(mask, -shift, axis)
    return grown


def test_parse_frame_range():
    assert parse_frame_range("3:8") == (3, 8)
    for text in ("5", "a:b", "5:3", "4:4", "-1:3"):
        with pytest.raises(ConfigError, match="frames"):
            parse_frame_range(text)


def test_strip_frames_spread_evenly():
    assert strip_frames(range(0, 10), 4) == [0, 3, 6, 9]
    assert strip_frames(range(4, 14), 4) == [4, 7, 10, 13]
    assert strip_frames(range(2, 5), 6) == [2, 3, 4]
    assert strip_frames(range(7, 20), 1) == [7]


def test_scene_takes_the_sequence_camera_hand_scale_and_panel_size(box):
    # A camera 0.6 m from the workspace centre, turned 20° about world z, on a 640 × 480 image.
    rotation_wc = quat_to_matrix(quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), np.radians(20)))
    rotation_wc = rotation_wc @ np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
    centre = np.array([0.2, -0.5, 0.75])
    transform = np.eye(4)
    transform[:3, :3] = rotation_wc.T
    transform[:3, 3] = -rotation_wc.T @ centre
    intrinsics = np.array([[600.0, 0.0, 330.0], [0.0, 610.0, 250.0], [0.0, 0.0, 1.0]])
    sequence = dataclasses.replace(
        box,
        camera_K=intrinsics,
        camera_T_cw=transform,
        image_size=np.array([640, 480]),
        meta={"hand_scale": 1.1},
    )
    scene = sequence_scene(sequence, 320, 240)
    np.testing.assert_allclose(scene.camera_T_cw, transform, atol=1e-9)
    halved = [[300.0, 0.0, 165.0], [0.0, 305.0, 125.0], [0.0, 0.0, 1.0]]
    np.testing.assert_allclose(scene.camera_K, halved)
    assert scene.config.hand.scale == 1.1
    assert tuple(scene.image_size) == (320, 240)


def test_strip_panels_differ_only_where_the_object_moved(box, moved, tmp_path):
    config = RenderConfig(width=WIDTH, height=HEIGHT, annotate=False)
    path = render_strip([box, moved], tmp_path / "s.png", frames=(0, 10), count=4, config=config)
    strip = np.asarray(Image.open(path))
    assert strip.shape == (2 * HEIGHT, 4 * WIDTH, 3)
    for column, t in enumerate([0, 3, 6, 9]):
        cols = slice(column * WIDTH, (column + 1) * WIDTH)
        first, second = strip[:HEIGHT, cols], strip[HEIGHT:, cols]
        changed = np.any(first != second, axis=-1)
        where_object = _object_box(box, t, 2) | _object_box(moved, t, 2)
        assert changed.sum() > 100
        assert not changed[~where_object].any()


def test_video_frames_size_and_panels(box, moved, tmp_path):
    first, second = tmp_path / "input.npz", tmp_path / "moved.npz"
    save_sequence(box, first)
    save_sequence(moved, second)
    config = RenderConfig(width=WIDTH, height=HEIGHT)
    out = render_comparison([first, second], tmp_path / "v.mp4", ["same", "same"], config=config)
    frames = np.asarray(imageio.mimread(out, memtest=False))
    assert frames.shape == (12, HEIGHT, 2 * WIDTH, 3)
    for t in (0, 11):
        a, b = frames[t, :, :WIDTH].astype(int), frames[t, :, WIDTH:].astype(int)
        difference = np.abs(a - b).max(axis=-1)
        moved_only = _object_box(moved, t, 0) & ~_object_box(box, t, 4)
        far = ~(_object_box(box, t, 12) | _object_box(moved, t, 12))
        assert difference[far].mean() < 2.0  # codec noise
        assert difference[moved_only].mean() > 20.0


def test_video_frame_range(box, tmp_path):
    config = RenderConfig(width=WIDTH, height=HEIGHT)
    out = render_comparison([box], tmp_path / "v.mp4", frames=(3, 8), config=config)
    assert np.asarray(imageio.mimread(out, memtest=False)).shape == (5, HEIGHT, WIDTH, 3)


def test_labels_are_drawn_top_left(box, tmp_path):
    plain = RenderConfig(width=WIDTH, height=HEIGHT, annotate=False)
    labelled = dataclasses.replace(plain, annotate=True)
    images = [
        np.asarray(Image.open(render_strip([box], tmp_path / f"{k}.png", count=1, config=c)))
        for k, c in enumerate((plain, labelled))
    ]
    changed = np.any(images[0] != images[1], axis=-1)
    rows, cols = np.nonzero(changed)
    assert changed.sum() > 50
    assert rows.max() < HEIGHT / 2 and cols.max() < WIDTH / 2


def test_ghost_is_drawn_over_the_first_sequence(box, moved, tmp_path):
    config = RenderConfig(width=WIDTH, height=HEIGHT, annotate=False, layout=Layout.GHOST)
    solo = np.asarray(Image.open(render_strip([box], tmp_path / "a.png", count=1, config=config)))
    ghost = np.asarray(
        Image.open(render_strip([box, moved], tmp_path / "b.png", count=1, config=config))
    )
    assert ghost.shape == solo.shape == (HEIGHT, WIDTH, 3)
    first = _grow(_dynamic_silhouette(box, 0), 1)
    changed = np.any(ghost != solo, axis=-1)
    assert not changed[~(first | _object_box(moved, 0, 2))].any()
    # Where only the ghost object is, what lies behind it shows through its red tint.
    only_ghost = _dynamic_silhouette(moved, 0) & ~_grow(first, 2)
    assert only_ghost.sum() > 50
    redness = [image[only_ghost, 0].astype(int) - image[only_ghost, 1] for image in (solo, ghost)]
    assert (redness[1] > redness[0]).mean() > 0.95


def test_sequences_of_different_objects_are_refused(box, tmp_path):
    bottle = bundled_sequences("bottle")[0]
    first = tmp_path / "box.npz"
    save_sequence(box, first)
    with pytest.raises(SequenceError, match="object") as info:
        render_strip([first, bottle], tmp_path / "s.png", frames=(0, 5))
    assert str(bottle) in str(info.value) and str(first) in str(info.value)


def test_frames_must_be_common_to_all_sequences(box, tmp_path):
    longer = load_sequence(bundled_sequences("box")[0]).slice_frames(0, 20)
    config = RenderConfig(width=WIDTH, height=HEIGHT)
    with pytest.raises(SequenceError, match="12 frames"):
        render_strip([longer, box], tmp_path / "s.png", config=config)
    with pytest.raises(SequenceError, match="frames"):
        render_comparison([longer, box], tmp_path / "v.mp4", frames=(5, 15), config=config)
    assert not (tmp_path / "v.mp4").exists()
    path = render_strip([longer, box], tmp_path / "s.png", frames=(5, 12), count=2, config=config)
    assert np.asarray(Image.open(path)).shape == (2 * HEIGHT, 2 * WIDTH, 3)


def test_odd_video_size_is_refused(box, tmp_path):
    with pytest.raises(ConfigError, match="even"):
        render_comparison([box], tmp_path / "v.mp4", config=RenderConfig(width=161))


def test_cli_render_video_and_strip(box, moved, tmp_path, capsys):
    first, second = tmp_path / "input.npz", tmp_path / "moved.npz"
    save_sequence(box, first)
    save_sequence(moved, second)
    out = tmp_path / "cmp.mp4"
    size = ["--width", str(WIDTH), "--height", str(HEIGHT)]
    common = ["render", "--input", str(first), "--compare", str(second), "--out", str(out)]
    assert main([*common, "--frames", "2:8", "--view", "both", *size]) == 0
    assert np.asarray(imageio.mimread(out, memtest=False)).shape == (6, 2 * HEIGHT, 2 * WIDTH, 3)
    assert main([*common, "--png", "--count", "3", "--layout", "ghost", *size]) == 0
    strip = np.asarray(Image.open(out.with_suffix(".png")))
    assert strip.shape == (HEIGHT, 3 * WIDTH, 3)
    assert f"wrote {out.with_suffix('.png')}" in capsys.readouterr().out


def test_cli_render_reports_bad_input(box, tmp_path, capsys):
    first = tmp_path / "input.npz"
    save_sequence(box, first)
    bottle = str(bundled_sequences("bottle")[0])
    out = str(tmp_path / "cmp.mp4")
    assert main(["render", "--input", str(first), "--compare", bottle, "--out", out]) == 2
    assert "object" in capsys.readouterr().err
    assert main(["render", "--input", str(first), "--out", out, "--frames", "0:99"]) == 2
    error = capsys.readouterr().err
    assert "frames" in error and "12 frames" in error
    assert main(["render", "--input", str(first), "--out", out, "--frames", "x"]) == 2


def _hand_silhouette(sequence, t: int) -> np.ndarray:
    """Mask (HEIGHT, WIDTH) of the pixels where the hand is the nearest surface in frame t."""
    from hoic.scene import frame_state, set_state

    scene = sequence_scene(sequence, WIDTH, HEIGHT)
    set_state(scene, frame_state(sequence, t))
    with mujoco.Renderer(scene.model, height=HEIGHT, width=WIDTH) as renderer:
        renderer.enable_segmentation_rendering()
        renderer.update_scene(scene.data, camera=scene.index.camera)
        seg = renderer.render()
    return np.isin(seg[..., 0], scene.index.hand_geoms) & (seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM)


def test_input_and_refinement_have_their_roles_colours(box, tmp_path):
    refined = dataclasses.replace(box, meta={**box.meta, "refinement": {}})
    config = RenderConfig(width=WIDTH, height=HEIGHT, annotate=False)
    strip = np.asarray(
        Image.open(render_strip([box, refined], tmp_path / "s.png", count=1, config=config))
    ).astype(int)
    hand = _hand_silhouette(box, 0) & ~_grow(~_hand_silhouette(box, 0), 1)  # no edge pixels
    input_rgb = np.median(strip[:HEIGHT][hand], axis=0)
    refined_rgb = np.median(strip[HEIGHT:][hand], axis=0)
    assert input_rgb[0] > input_rgb[1] > input_rgb[2]  # orange
    assert refined_rgb[2] > refined_rgb[1] > refined_rgb[0]  # blue


def test_truth_is_drawn_as_a_green_ghost(box, moved, tmp_path):
    config = RenderConfig(width=WIDTH, height=HEIGHT, annotate=False)
    alone = np.asarray(Image.open(render_strip([box], tmp_path / "a.png", count=1, config=config)))
    ghosted = np.asarray(
        Image.open(render_strip([box], tmp_path / "b.png", count=1, config=config, truth=moved))
    )
    first = _grow(_dynamic_silhouette(box, 0), 1)
    changed = np.any(ghosted != alone, axis=-1)
    assert not changed[~(first | _grow(_dynamic_silhouette(moved, 0), 2))].any()
    only_truth = _dynamic_silhouette(moved, 0) & ~_grow(first, 2)
    assert only_truth.sum() > 50
    greenness = [i[only_truth, 1].astype(int) - i[only_truth, 0] for i in (alone, ghosted)]
    assert (greenness[1] > greenness[0]).mean() > 0.95
    with pytest.raises(SequenceError, match="truth has 5 frames"):
        render_strip([box], tmp_path / "c.png", config=config, truth=moved.slice_frames(0, 5))


def test_grasp_camera_stands_beside_the_palm_and_turns_with_it(box):
    still = dataclasses.replace(
        box,
        hand_root_quat=np.repeat(box.hand_root_quat[:1], box.num_frames, axis=0),
    )
    turn = quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), np.radians(40.0))
    turned = dataclasses.replace(still, hand_root_quat=quat_multiply(turn, still.hand_root_quat))
    config = RenderConfig(grasp_smoothing=0.0)  # each frame's own palm and target
    frames = range(0, box.num_frames)
    looks = []
    for sequence in (still, turned):
        target, azimuth, elevation = grasp_track(sequence, frames, config)
        az, el = np.radians(azimuth), np.radians(elevation)
        forward = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], -1)
        looks.append(-forward)  # from the target towards the camera
        np.testing.assert_allclose(target, 0.5 * (sequence.hand_root_pos + sequence.obj_pos))
    palm = quat_to_matrix(still.hand_root_quat[0])
    np.testing.assert_allclose(looks[0] @ palm, np.tile(GRASP_DIRECTION_PALM, (12, 1)), atol=1e-6)
    turn_matrix = quat_to_matrix(turn)
    np.testing.assert_allclose(looks[1], looks[0] @ turn_matrix.T, atol=1e-6)
