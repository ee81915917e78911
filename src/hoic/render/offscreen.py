"""Offscreen RGB rendering of a scene through the tracker camera.

MuJoCo picks its OpenGL backend when it is first imported, from the ``MUJOCO_GL`` environment
variable. The ``hoic`` command sets ``MUJOCO_GL=egl`` for itself; library users on a machine
without a display must set it before importing mujoco (``MUJOCO_GL=egl python ...``).
Shadows and multisampling are off: on a CPU renderer they cost 18× the time of a plain frame.
"""

from __future__ import annotations

import os
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray
from PIL import Image

from hoic.errors import RenderError
from hoic.io_utils import atomic_path
from hoic.scene.build import Scene

OFFSCREEN_BACKENDS = ("egl", "osmesa")


def _check_backend() -> None:
    backend = os.environ.get("MUJOCO_GL", "").lower()
    if backend not in OFFSCREEN_BACKENDS and not os.environ.get("DISPLAY"):
        raise RenderError(
            f"MUJOCO_GL={backend!r} and no display: offscreen rendering needs MUJOCO_GL=egl "
            "(or osmesa) set before mujoco is imported, e.g. `MUJOCO_GL=egl python ...`; "
            "the EGL libraries come from the Debian packages libegl1 libegl-mesa0 libgl1-mesa-dri"
        )


class SceneRenderer:
    """Renders RGB images of a scene from its tracker camera.

    Use as a context manager, or call `close()`, to release the OpenGL context.

    Args:
        scene: The scene to render; its current `data` is drawn.
    """

    def __init__(self, scene: Scene) -> None:
        _check_backend()
        self._scene = scene
        camera = scene.config.camera
        try:
            self._renderer = mujoco.Renderer(scene.model, height=camera.height, width=camera.width)
        except Exception as err:  # MuJoCo raises several types when no GL context can be made
            raise RenderError(
                f"could not create an offscreen OpenGL context ({err}); install libegl1 "
                "libegl-mesa0 libgl1-mesa-dri and set MUJOCO_GL=egl"
            ) from err
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False

    def render(self, camera: mujoco.MjvCamera | None = None) -> NDArray[np.uint8]:
        """Returns the current frame as an (H, W, 3) RGB image, through the tracker camera or
        through `camera` (e.g. from `orbit_camera`)."""
        view = self._scene.index.camera if camera is None else camera
        self._renderer.update_scene(self._scene.data, camera=view)
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        return self._renderer.render()

    def close(self) -> None:
        """Releases the OpenGL context."""
        self._renderer.close()

    def __enter__(self) -> SceneRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def orbit_camera(
    target: ArrayLike, distance: float, azimuth: float, elevation: float
) -> mujoco.MjvCamera:
    """A free camera looking at `target` (world, m) from `distance` (m), `azimuth` and
    `elevation` (degrees, MuJoCo's convention: elevation < 0 looks down)."""
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = np.asarray(target, dtype=np.float64)
    camera.distance, camera.azimuth, camera.elevation = distance, azimuth, elevation
    return camera


def save_png(image: NDArray[np.uint8], path: str | os.PathLike[str]) -> Path:
    """Writes an RGB image as PNG, atomically. Returns the path."""
    with atomic_path(path) as tmp:
        Image.fromarray(image).save(tmp, format="PNG")
    return Path(path)


def render_png(scene: Scene, path: str | os.PathLike[str]) -> Path:
    """Renders the scene's current state through the tracker camera into a PNG file."""
    with SceneRenderer(scene) as renderer:
        return save_png(renderer.render(), path)
