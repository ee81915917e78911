"""Offscreen rendering of a scene through the tracker camera: RGB images and geom segmentation.

MuJoCo picks its OpenGL backend when it is first imported, from the ``MUJOCO_GL`` environment
variable. The ``hoic`` command sets ``MUJOCO_GL=egl`` for itself; library users on a machine
without a display must set it before importing mujoco (``MUJOCO_GL=egl python ...``).
Shadows and multisampling are off: on a CPU renderer they cost 18× the time of a plain frame.

`scene_with_camera` builds a scene whose tracker camera is an arbitrary OpenCV camera (a sequence's
``camera_K``, ``camera_T_cw``, ``image_size``): `hoic.config.CameraConfig` holds the intrinsics and
the camera centre but always looks along world +y, so the orientation is written into the compiled
model.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray
from PIL import Image

from hoic.config import CameraConfig, SceneConfig
from hoic.errors import ConfigError, RenderError, SequenceError
from hoic.io_utils import atomic_path
from hoic.rotations import matrix_to_quat
from hoic.scene.build import Scene, build_scene

OFFSCREEN_BACKENDS = ("egl", "osmesa")
_OPENCV_TO_MUJOCO = np.diag([1.0, -1.0, -1.0])
"""OpenCV camera axes (x right, y down, z forward) to MuJoCo's (x right, y up, z backward)."""


def _check_backend() -> None:
    backend = os.environ.get("MUJOCO_GL", "").lower()
    if backend not in OFFSCREEN_BACKENDS and not os.environ.get("DISPLAY"):
        raise RenderError(
            f"MUJOCO_GL={backend!r} and no display: offscreen rendering needs MUJOCO_GL=egl "
            "(or osmesa) set before mujoco is imported, e.g. `MUJOCO_GL=egl python ...`; "
            "the EGL libraries come from the Debian packages libegl1 libegl-mesa0 libgl1-mesa-dri"
        )


@dataclass(frozen=True)
class Ghost:
    """A second scene whose hand and object are drawn, semi-transparent, into another scene's
    image (its table, lights and camera are not drawn).

    Attributes:
        scene: A scene of the same object as the rendered one (the hand may have another
            scale); its current `data` is drawn.
        rgba: Colour and opacity (0–1 each) of every ghost geom; None keeps each geom's own
            colour and opacity (a scene painted with `hoic.render.palette.paint`).
    """

    scene: Scene
    rgba: tuple[float, float, float, float] | None


def _check_ghost(scene: Scene, ghost: Ghost) -> None:
    """Ghost geoms are drawn with the rendered scene's meshes, so the meshes must be the same."""
    model, other = scene.model, ghost.scene.model
    same = model.nmesh == other.nmesh and np.array_equal(model.mesh_vertnum, other.mesh_vertnum)
    if not same or ghost.scene.object.name != scene.object.name:
        raise RenderError(
            f"ghost scene of object {ghost.scene.object.name!r} cannot be drawn into a scene of "
            f"{scene.object.name!r}; build both with hoic.scene.build_scene and the same object"
        )


class SceneRenderer:
    """Renders RGB images and geom segmentations of a scene from its tracker camera.

    One renderer holds one OpenGL context (slow to make): create it once and render every frame
    with it. Use as a context manager, or call `close()`, to release the context.

    Args:
        scene: The scene to render; its current `data` is drawn.
        ghosts: Scenes whose hand and object are drawn into every image as well, blended over
            this scene's (depth-tested: the nearer surface wins, ghosts never hide what is in
            front of them).
        scale: Image size relative to the tracker camera's (0 < scale ≤ 1): the same view at a
            lower resolution.

    Raises:
        ConfigError: If `scale` is outside (0, 1].
        RenderError: If no OpenGL context can be made, or a ghost is of another object.
    """

    def __init__(self, scene: Scene, ghosts: Sequence[Ghost] = (), scale: float = 1.0) -> None:
        if not 0.0 < scale <= 1.0:
            raise ConfigError(
                f"scale={scale!r}: the offscreen buffer holds at most the camera's image; "
                "choose 0 < scale <= 1"
            )
        _check_backend()
        for ghost in ghosts:
            _check_ghost(scene, ghost)
        self._scene = scene
        self._ghosts = tuple(ghosts)
        self._option = mujoco.MjvOption()
        self._perturb = mujoco.MjvPerturb()
        self._no_sites = mujoco.MjvOption()
        self._no_sites.sitegroup[:] = 0
        camera = scene.config.camera
        width, height = max(1, round(camera.width * scale)), max(1, round(camera.height * scale))
        try:
            self._renderer = mujoco.Renderer(scene.model, height=height, width=width)
        except Exception as err:  # MuJoCo raises several types when no GL context can be made
            raise RenderError(
                f"could not create an offscreen OpenGL context ({err}); install libegl1 "
                "libegl-mesa0 libgl1-mesa-dri and set MUJOCO_GL=egl"
            ) from err
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False

    def render(
        self, camera: mujoco.MjvCamera | None = None, out: NDArray[np.uint8] | None = None
    ) -> NDArray[np.uint8]:
        """Renders the current frame, with the ghosts' current frames.

        Args:
            camera: The view; the tracker camera when None (e.g. one from `orbit_camera`).
            out: An (H, W, 3) uint8 array (a view into a larger image works) to render into
                instead of a new array.

        Returns:
            The (H, W, 3) RGB image: `out` when given.
        """
        view = self._scene.index.camera if camera is None else camera
        self._renderer.update_scene(self._scene.data, camera=view, scene_option=self._option)
        mjv_scene = self._renderer.scene
        for ghost in self._ghosts:
            first = mjv_scene.ngeom
            mujoco.mjv_addGeoms(
                ghost.scene.model,
                ghost.scene.data,
                self._option,
                self._perturb,
                mujoco.mjtCatBit.mjCAT_DYNAMIC,
                mjv_scene,
            )
            if ghost.rgba is not None:
                for k in range(first, mjv_scene.ngeom):
                    mjv_scene.geoms[k].rgba[:] = ghost.rgba
        mjv_scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        return self._renderer.render(out=out)

    def segment(self, camera: mujoco.MjvCamera | None = None) -> NDArray[np.int32]:
        """Returns the id of the scene's geom seen at each pixel, (H, W), −1 where none is (the
        background); sites and ghosts are not drawn.

        Args:
            camera: The view; the tracker camera when None.
        """
        view = self._scene.index.camera if camera is None else camera
        self._renderer.update_scene(self._scene.data, camera=view, scene_option=self._no_sites)
        self._renderer.enable_segmentation_rendering()
        try:
            ids = self._renderer.render()
        finally:
            self._renderer.disable_segmentation_rendering()
        return np.where(ids[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), ids[..., 0], -1)

    def geom_mask(self, geom_id: int, camera: mujoco.MjvCamera | None = None) -> NDArray[np.bool_]:
        """Returns where one geom of the model is the nearest surface, (H, W); sites and ghosts
        are not drawn.

        The same segmentation rendering as `segment`, compared with the geom's id colour
        directly: decoding every pixel's id, as `segment` does, costs more than the rendering.

        Args:
            geom_id: The model's geom id.
            camera: The view; the tracker camera when None.
        """
        view = self._scene.index.camera if camera is None else camera
        self._renderer.update_scene(self._scene.data, camera=view, scene_option=self._no_sites)
        mjv_scene = self._renderer.scene
        segid = next(
            (
                g.segid
                for g in mjv_scene.geoms[: mjv_scene.ngeom]
                if g.objtype == mujoco.mjtObj.mjOBJ_GEOM and g.objid == geom_id
            ),
            None,
        )
        if segid is None or segid < 0:  # not in the scene: culled or invisible
            return np.zeros((self._renderer.height, self._renderer.width), dtype=bool)
        # `render` restores the scene flags afterwards.
        mjv_scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = True
        mjv_scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = True
        rgb = self._renderer.render()
        code = segid + 1  # the id colour: segid + 1 in 24 bits, 0 being the background
        return (
            (rgb[..., 0] == code & 0xFF)
            & (rgb[..., 1] == (code >> 8) & 0xFF)
            & (rgb[..., 2] == (code >> 16) & 0xFF)
        )

    def close(self) -> None:
        """Releases the OpenGL context."""
        self._renderer.close()

    def __enter__(self) -> SceneRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def scene_with_camera(
    object_name: str,
    camera_K: ArrayLike,  # noqa: N803 (the sequence field's name)
    camera_T_cw: ArrayLike,  # noqa: N803
    image_size: ArrayLike,
    config: SceneConfig | None = None,
) -> Scene:
    """Builds a scene whose tracker camera is an OpenCV pinhole camera.

    The intrinsics, image size and centre go into `SceneConfig.camera`; the orientation, which
    `CameraConfig` cannot hold, is written into the compiled model. `Scene.camera_K`,
    `Scene.camera_T_cw` and `Scene.image_size` then return the given camera.

    Args:
        object_name: A built-in or imported object.
        camera_K: Intrinsics (3, 3), px, without skew.
        camera_T_cw: World-to-camera transform (4, 4), OpenCV axes, m.
        image_size: (width, height), px.
        config: The rest of the scene (hand, table); its camera is replaced.

    Raises:
        SequenceError: If `camera_K` has skew or `camera_T_cw` is not a rigid transform.
        AssetError: If the object is unknown.
    """
    intrinsics = np.asarray(camera_K, dtype=np.float64)
    transform = np.asarray(camera_T_cw, dtype=np.float64)
    width, height = (int(v) for v in np.asarray(image_size))
    (fx, _, cx), (_, fy, cy) = intrinsics[:2]
    pinhole = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    if not (np.allclose(intrinsics, pinhole) and fx > 0 and fy > 0):
        raise SequenceError(
            "camera_K",
            f"is {intrinsics.tolist()}, not a pinhole camera without skew",
            "store [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0",
        )
    rotation_cw = transform[:3, :3]
    if not (
        np.allclose(rotation_cw @ rotation_cw.T, np.eye(3), atol=1e-6)
        and np.linalg.det(rotation_cw) > 0
    ):
        raise SequenceError(
            "camera_T_cw",
            f"has rotation block {rotation_cw.tolist()}, not a rotation",
            "store [[R, t], [0, 0, 0, 1]] with R orthonormal and det(R) = +1",
        )
    centre = -rotation_cw.T @ transform[:3, 3]
    camera = CameraConfig(
        width=width,
        height=height,
        fx=float(fx),
        fy=float(fy),
        cx=float(cx),
        cy=float(cy),
        position=(float(centre[0]), float(centre[1]), float(centre[2])),
    )
    scene = build_scene(object_name, dataclasses.replace(config or SceneConfig(), camera=camera))
    scene.model.cam_quat[scene.index.camera] = matrix_to_quat(rotation_cw.T @ _OPENCV_TO_MUJOCO)
    mujoco.mj_forward(scene.model, scene.data)
    return scene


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
