"""Offscreen rendering through the tracker camera (EGL)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from PIL import Image

from hoic.render.offscreen import render_png
from hoic.scene import build_scene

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
