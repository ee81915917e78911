"""Builds the simulation scene: the hand, one object on a free joint, a table and the camera."""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from hoic import constants as C
from hoic.assets.catalog import load_object
from hoic.assets.hand import (
    HAND_COLLISION_BIT,
    OBJECT_COLLISION_BIT,
    STATIC_COLLISION_BIT,
    build_hand_spec,
    set_contact_parameters,
)
from hoic.assets.objects import ObjectAsset
from hoic.config import CameraConfig, FrictionCone, SceneConfig
from hoic.rotations import quat_from_axis_angle
from hoic.scene.index import SceneIndex
from hoic.scene.state import HandObjectState, set_state

OBJECT_RGBA: dict[str, tuple[float, float, float, float]] = {
    "box": (0.25, 0.45, 0.85, 1.0),
    "bottle": (0.30, 0.70, 0.55, 1.0),
    "banana": (0.95, 0.80, 0.20, 1.0),
}
IMPORTED_RGBA = (0.85, 0.45, 0.25, 1.0)
COLLISION_GROUP = 3
"""Geom group of the object's collision parts; MuJoCo's renderer hides groups ≥ 3 by default."""

# MuJoCo cameras look along their −z with +y up; the tracker looks along world +y, image up = +z.
_CAMERA_QUAT = (math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0)
_MUJOCO_TO_OPENCV = np.diag([1.0, -1.0, -1.0])
_CONES = {
    FrictionCone.PYRAMIDAL: mujoco.mjtCone.mjCONE_PYRAMIDAL,
    FrictionCone.ELLIPTIC: mujoco.mjtCone.mjCONE_ELLIPTIC,
}


@dataclass
class Scene:
    """A compiled scene and everything needed to address it.

    Attributes:
        model: The compiled model.
        data: Its simulation state.
        index: Ids resolved by name.
        object: The object asset the scene was built with.
        config: The configuration the scene was built with.
    """

    model: mujoco.MjModel
    data: mujoco.MjData
    index: SceneIndex
    object: ObjectAsset
    config: SceneConfig

    @property
    def camera_K(self) -> NDArray[np.float64]:  # noqa: N802 (the conventional name)
        """OpenCV intrinsics (3, 3) of the tracker camera (px)."""
        return camera_intrinsics(self.config.camera)

    @property
    def camera_T_cw(self) -> NDArray[np.float64]:  # noqa: N802
        """World-to-camera transform (4, 4), OpenCV axes (x right, y down, z forward), m."""
        cam = self.index.camera
        rotation_wc = self.data.cam_xmat[cam].reshape(3, 3) @ _MUJOCO_TO_OPENCV
        transform = np.eye(4)
        transform[:3, :3] = rotation_wc.T
        transform[:3, 3] = -rotation_wc.T @ self.data.cam_xpos[cam]
        return transform

    @property
    def image_size(self) -> NDArray[np.int64]:
        """(width, height) of the tracker camera's image (px)."""
        return np.array([self.config.camera.width, self.config.camera.height], dtype=np.int64)


def camera_intrinsics(camera: CameraConfig) -> NDArray[np.float64]:
    """Returns the OpenCV intrinsic matrix (3, 3) of a camera configuration (px)."""
    return np.array([[camera.fx, 0.0, camera.cx], [0.0, camera.fy, camera.cy], [0.0, 0.0, 1.0]])


def _add_object(spec: mujoco.MjSpec, asset: ObjectAsset, config: SceneConfig) -> None:
    body = spec.worldbody.add_body(name=C.OBJECT_BODY, pos=config.workspace)
    body.add_freejoint(name=C.OBJECT_JOINT)
    body.explicitinertial = True
    body.mass = asset.mass
    body.ipos = asset.com
    i = asset.inertia
    body.fullinertia = [i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]]
    rgba = OBJECT_RGBA.get(asset.name, IMPORTED_RGBA)

    spec.add_mesh(
        name="object_visual_mesh",
        uservert=asset.visual_vertices.ravel().tolist(),
        userface=asset.visual_faces.ravel().tolist(),
    )
    body.add_geom(
        name=C.OBJECT_VISUAL_GEOM,
        type=mujoco.mjtGeom.mjGEOM_MESH,
        meshname="object_visual_mesh",
        contype=0,
        conaffinity=0,
        group=1,
        rgba=rgba,
    )
    collision_rgba = (*rgba[:3], 0.5)
    if asset.box_half_size is not None:
        geoms = [
            body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=list(asset.box_half_size)),
        ]
    else:
        geoms = []
        for k, part in enumerate(asset.convex_parts):
            mesh_name = f"object_part_{k}"
            spec.add_mesh(
                name=mesh_name,
                uservert=part.vertices.ravel().tolist(),
                userface=part.faces.ravel().tolist(),
            )
            geoms.append(body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mesh_name))
    for k, geom in enumerate(geoms):
        geom.name = f"{C.OBJECT_COLLISION_PREFIX}{k}"
        geom.contype = OBJECT_COLLISION_BIT
        geom.conaffinity = HAND_COLLISION_BIT | STATIC_COLLISION_BIT
        geom.group = COLLISION_GROUP
        geom.rgba = collision_rgba
        set_contact_parameters(geom, config.object_contact)


def _add_table(spec: mujoco.MjSpec, config: SceneConfig) -> None:
    """A solid block from the floor to the table top: thin slabs let deep contacts tunnel."""
    if config.table_height is None:
        return
    half_height = config.table_height / 2
    x, y, _ = config.workspace
    geom = spec.worldbody.add_geom(
        name=C.TABLE_GEOM,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.4, 0.3, half_height],
        pos=[x, y + 0.1, half_height],
        rgba=(0.68, 0.55, 0.42, 1.0),
        contype=STATIC_COLLISION_BIT,
        conaffinity=HAND_COLLISION_BIT | OBJECT_COLLISION_BIT,
    )
    set_contact_parameters(geom, config.object_contact)


def _add_camera_and_lights(spec: mujoco.MjSpec, config: SceneConfig) -> None:
    camera = config.camera
    cam = spec.worldbody.add_camera(name=C.CAMERA, pos=camera.position, quat=_CAMERA_QUAT)
    # Pinhole intrinsics in pixels; MuJoCo needs a sensor size to use them instead of fovy.
    # MuJoCo 4's principal-point offset counts from the image centre towards the lower left,
    # hence the sign (checked against a rendered silhouette in tests/test_render.py; MuJoCo 3.3
    # used the opposite sign in y, so hoic needs MuJoCo ≥ 4).
    cam.resolution = [camera.width, camera.height]
    cam.sensor_size = [camera.width * 1e-5, camera.height * 1e-5]
    cam.focal_pixel = [camera.fx, camera.fy]
    cam.principal_pixel = [camera.width / 2 - camera.cx, camera.height / 2 - camera.cy]
    spec.visual.global_.offwidth = max(camera.width, 640)
    spec.visual.global_.offheight = max(camera.height, 480)
    # Offscreen rendering on the CPU: no multisampling (shadows are off in the renderer).
    spec.visual.quality.offsamples = 0
    spec.visual.headlight.ambient = [0.3, 0.3, 0.3]
    spec.visual.headlight.diffuse = [0.35, 0.35, 0.35]
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]
    spec.add_texture(
        name="sky",
        type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=[0.75, 0.82, 0.9],
        rgb2=[0.25, 0.3, 0.38],
        width=256,
        height=256,
    )
    x, y, z = config.workspace
    spec.worldbody.add_light(
        name="key",
        pos=[x - 0.3, y - 0.6, z + 0.8],
        dir=[0.3, 0.6, -0.8],
        diffuse=[0.45, 0.45, 0.45],
        specular=[0.1, 0.1, 0.1],
        castshadow=False,
    )


def _build_spec(asset: ObjectAsset, config: SceneConfig) -> mujoco.MjSpec:
    spec = build_hand_spec(config.hand, config.timestep, config.solver_iterations)
    spec.modelname = f"hoic_{asset.name}"
    spec.option.cone = _CONES[config.cone]
    spec.option.impratio = config.impratio
    _add_object(spec, asset, config)
    _add_table(spec, config)
    _add_camera_and_lights(spec, config)
    return spec


def build_scene_spec(object_name: str, config: SceneConfig | None = None) -> mujoco.MjSpec:
    """Builds the uncompiled scene: hand, object, table, camera, lights.

    Args:
        object_name: A built-in or imported object (see `hoic assets list`).
        config: Scene configuration; defaults to `SceneConfig()`.

    Raises:
        AssetError: If the object is unknown.
    """
    return _build_spec(load_object(object_name), config or SceneConfig())


_mujoco_logger = logging.getLogger("hoic.mujoco")


def _log_mujoco_warning(text: str) -> None:
    """MuJoCo's warnings (an unstable step, a full contact buffer) go to the ``hoic.mujoco``
    logger: the env counts and handles them (`HOImitationEnv.sim_failures`), and MuJoCo's
    default writes a ``MUJOCO_LOG.TXT`` into the working directory."""
    _mujoco_logger.debug("%s", text)


if mujoco.get_mju_user_warning() is None:  # leave an application's own handler alone
    mujoco.set_mju_user_warning(_log_mujoco_warning)


def build_scene(
    object_name: str, config: SceneConfig | None = None, model: mujoco.MjModel | None = None
) -> Scene:
    """Builds and compiles the scene, with the hand in its home pose above the object.

    Args:
        object_name: A built-in or imported object (see `hoic assets list`).
        config: Scene configuration; defaults to `SceneConfig()`.
        model: The compiled model of an earlier `build_scene` with the same object and config,
            to share instead of compiling again (the new scene gets its own data; several
            scenes stepped in one process run faster on one model, whose arrays then stay in
            the caches). The caller vouches that it matches.

    Returns:
        The scene after `mj_forward`, with actuator targets equal to the home pose.

    Raises:
        AssetError: If the object is unknown.
    """
    config = config or SceneConfig()
    asset = load_object(object_name)
    if model is None:
        model = _build_spec(asset, config).compile()
    scene = Scene(model, mujoco.MjData(model), SceneIndex.from_model(model), asset, config)
    set_state(scene, home_state(scene))
    return scene


def home_state(scene: Scene) -> HandObjectState:
    """Returns the home pose: object upright at the workspace centre, the open hand above it,
    palm down, fingers pointing along world +x."""
    centre = np.asarray(scene.config.workspace, dtype=np.float64)
    top = float(np.max(scene.object.visual_vertices[:, 2]))
    yaw = quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), -np.pi / 2)
    return HandObjectState(
        hand_root_pos=centre + np.array([-0.13, 0.0, top + 0.04]),
        hand_root_quat=yaw,
        hand_joints=np.zeros(C.NUM_FINGER_JOINTS),
        obj_pos=centre,
        obj_quat=np.array([1.0, 0.0, 0.0, 0.0]),
    )
