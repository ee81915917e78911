"""Offscreen rendering through the tracker camera (EGL)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from PIL import Image

from hoic.data import load_sequence
from hoic.data.bundled import bundled_sequences
from hoic.render.offscreen import SceneRenderer, render_png
from hoic.render.video import sequence_scene
from hoic.scene import build_scene
from hoic.scene.state import frame_state, set_state

pytestmark = pytest.mark.render


@pytest.fixture(scope="module")
def banana():
    return build_scene("banana")


def _segmentation(scene) -> np.ndarray:
    with mujoco.Renderer(scene.model, height=480, width=640) as renderer:
        renderer.enable_segmentation_rendering()
        renderer.update_scene(scene.data, camera=scene.index.camera)
        return renderer.render()


def test_png_shows_hand_and_object(banana, tmp_path):
    path = render_png(banana, tmp_path / "scene.png")
    image = np.asarray(Image.open(path))
    assert image.shape == (480, 640, 3) and image.dtype == np.uint8
    assert image.std() > 10.0
    seg = _segmentation(banana)
    is_geom = seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM
    hand_pixels = np.isin(seg[..., 0], banana.index.hand_geoms) & is_geom
    object_pixels = (seg[..., 0] == banana.index.object_visual_geom) & is_geom
    assert hand_pixels.sum() > 2000 and object_pixels.sum() > 2000


def test_rendered_silhouette_matches_the_pinhole_projection(banana):
    data, index = banana.data, banana.index
    data.qpos[index.hand_qpos[:3]] = [1.5, 1.5, 1.5]  # out of view
    mujoco.mj_forward(banana.model, data)
    seg = _segmentation(banana)
    mask = (seg[..., 0] == index.object_visual_geom) & (seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM)
    rows, cols = np.nonzero(mask)

    rotation = data.xmat[index.object_body].reshape(3, 3)
    vertices_w = banana.object.visual_vertices @ rotation.T + data.xpos[index.object_body]
    camera = (banana.camera_T_cw @ np.c_[vertices_w, np.ones(len(vertices_w))].T)[:3]
    u, v, _ = (banana.camera_K @ camera) / camera[2]
    # Pixel centres sit at integer + 0.5 in OpenCV's continuous image coordinates.
    assert abs(cols.min() + 0.5 - u.min()) < 1.5 and abs(cols.max() + 0.5 - u.max()) < 1.5
    assert abs(rows.min() + 0.5 - v.min()) < 1.5 and abs(rows.max() + 0.5 - v.max()) < 1.5


@pytest.fixture(scope="module")
def box_clip():
    """A bundled box sequence and its scene (the sequence's camera and hand size)."""
    sequence = load_sequence(bundled_sequences("box")[0])
    return sequence, sequence_scene(sequence)


@pytest.mark.parametrize("scale", [1.0, 0.5])
def test_geom_masks_are_the_segmentation_pixel_for_pixel(box_clip, scale):
    sequence, scene = box_clip
    with SceneRenderer(scene, scale=scale) as renderer:
        for t in (0, 150, 300):
            set_state(scene, frame_state(sequence, t))
            segmentation = renderer.segment()
            assert segmentation.shape == (round(480 * scale), round(640 * scale))
            drawn = np.unique(segmentation[segmentation >= 0])
            assert scene.index.object_visual_geom in drawn and len(drawn) > 10
            for geom in drawn:
                mask = renderer.geom_mask(int(geom))
                assert mask.dtype == bool
                np.testing.assert_array_equal(mask, segmentation == geom, err_msg=f"geom {geom}")


def test_a_geom_out_of_view_or_not_drawn_has_an_empty_mask(box_clip):
    sequence, scene = box_clip
    index = scene.index
    set_state(scene, frame_state(sequence, 0))
    with SceneRenderer(scene) as renderer:
        empty = np.zeros((480, 640), dtype=bool)
        # the collision parts (group 3) are not drawn, even where the visual mesh is seen
        assert renderer.geom_mask(index.object_visual_geom).sum() > 1000
        for geom in index.object_geoms:
            np.testing.assert_array_equal(renderer.geom_mask(int(geom)), empty)
        np.testing.assert_array_equal(renderer.geom_mask(scene.model.ngeom), empty)
        # behind the camera, which sits at y = -0.55 m looking along +y
        scene.data.qpos[index.object_qpos[:3]] = [0.0, -1.5, 0.72]
        mujoco.mj_forward(scene.model, scene.data)
        assert index.object_visual_geom not in renderer.segment()
        np.testing.assert_array_equal(renderer.geom_mask(index.object_visual_geom), empty)
