"""The hand and object of a hoic scene as meshes, posed frame by frame by MuJoCo.

The browser viewer draws what MuJoCo computes: each drawn geom (the hand's boxes and capsules,
the object's visual mesh) is sent once as a mesh in its own frame, and every frame moves it to
the pose that MuJoCo's kinematics give (`hoic.scene.set_state`: the state's joint positions,
then `mj_forward`). The same call finds the posed scene's geometric contacts between hand and
object (`data.contact`), which the viewer shows where a file stores none.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import trimesh
from numpy.typing import NDArray

from hoic.config import HandConfig, SceneConfig
from hoic.errors import AssetError
from hoic.scene import HandObjectState, build_scene, set_state
from hoic.scene.build import Scene

FloatArray = NDArray[np.float64]

_CAPSULE_SEGMENTS = (6, 12)
"""trimesh's capsule resolution (latitude, longitude): smooth enough at a hand's size."""


@dataclass(frozen=True)
class GeomMesh:
    """One drawn geom as a triangle mesh in the geom's own frame.

    Attributes:
        name: The geom's name in the model.
        part: ``"hand"`` or ``"object"``.
        vertices: Vertex positions (V, 3), m, geom frame.
        faces: Triangles (F, 3), vertex indices.
    """

    name: str
    part: str
    vertices: NDArray[np.float32]
    faces: NDArray[np.uint32]


@dataclass(frozen=True)
class FramePose:
    """Where the drawn geoms are in one frame.

    Attributes:
        positions: Geom origins (G, 3), m, world, in `PosedScene.meshes` order.
        quats: Geom orientations (G, 4), wxyz, world.
        object_com: The object's centre of mass (3,), m, world: where forces act.
        contacts: Hand–object contact points (K, 3), m, world: the posed scene's geometric
            contacts (MuJoCo's collision detection; penetrating pairs included).
    """

    positions: FloatArray
    quats: FloatArray
    object_com: FloatArray
    contacts: FloatArray


def _geom_mesh(model: mujoco.MjModel, geom: int, part: str) -> GeomMesh:
    """The mesh of a box, capsule or mesh geom in its frame (MuJoCo's capsules lie along z)."""
    kind, size = model.geom_type[geom], model.geom_size[geom]
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        shape = trimesh.creation.box(extents=2.0 * size)
        vertices, faces = shape.vertices, shape.faces
    elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        shape = trimesh.creation.capsule(
            height=2.0 * size[1], radius=size[0], count=_CAPSULE_SEGMENTS
        )
        vertices, faces = shape.vertices, shape.faces
    elif kind == mujoco.mjtGeom.mjGEOM_MESH:
        mesh = model.geom_dataid[geom]
        first, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        face, faces_count = model.mesh_faceadr[mesh], model.mesh_facenum[mesh]
        vertices = model.mesh_vert[first : first + count]
        faces = model.mesh_face[face : face + faces_count]
    else:
        raise AssetError(
            f"geom {model.geom(geom).name!r} has type {kind}; the viewer draws boxes, capsules "
            "and meshes (build the scene with hoic.scene.build_scene)"
        )
    return GeomMesh(
        name=model.geom(geom).name,
        part=part,
        vertices=np.asarray(vertices, dtype=np.float32),
        faces=np.asarray(faces, dtype=np.uint32),
    )


class PosedScene:
    """A scene of one object and hand size that poses its drawn geoms.

    Not thread-safe: one caller at a time (the scene's `MjData` is shared).

    Args:
        object_name: A built-in or imported object.
        hand_scale: Size of the hand relative to hoic's (a sequence's `hand_scale`).

    Raises:
        AssetError: If the object is unknown.
    """

    def __init__(self, object_name: str, hand_scale: float = 1.0) -> None:
        self.scene: Scene = build_scene(object_name, SceneConfig(hand=HandConfig(scale=hand_scale)))
        index, model = self.scene.index, self.scene.model
        self._geoms = np.array([*index.hand_geoms, index.object_visual_geom], dtype=np.int64)
        parts = ["hand"] * len(index.hand_geoms) + ["object"]
        self.meshes: tuple[GeomMesh, ...] = tuple(
            _geom_mesh(model, int(g), part) for g, part in zip(self._geoms, parts, strict=True)
        )
        self._hand_geoms = index.hand_geoms
        self._object_geoms = index.object_geoms

    @property
    def object_mass(self) -> float:
        """The object's mass (kg)."""
        return float(self.scene.model.body_mass[self.scene.index.object_body])

    def pose(self, state: HandObjectState) -> FramePose:
        """Poses the scene in `state` (`set_state`: joint positions, `mj_forward`) and returns
        where its drawn geoms, the object's centre of mass and the hand–object contacts are."""
        set_state(self.scene, state)
        data = self.scene.data
        quats = np.empty((len(self._geoms), 4))
        for k, geom in enumerate(self._geoms):
            mujoco.mju_mat2Quat(quats[k], data.geom_xmat[geom])
        return FramePose(
            positions=data.geom_xpos[self._geoms].copy(),
            quats=quats,
            object_com=data.xipos[self.scene.index.object_body].copy(),
            contacts=self._contacts(),
        )

    def _contacts(self) -> FloatArray:
        """The current contact points between a hand geom and an object collision geom."""
        data = self.scene.data
        count = data.ncon
        if count == 0:
            return np.zeros((0, 3))
        geoms = data.contact.geom[:count]
        hand = np.isin(geoms, self._hand_geoms)
        obj = np.isin(geoms, self._object_geoms)
        between = (hand[:, 0] & obj[:, 1]) | (hand[:, 1] & obj[:, 0])
        return data.contact.pos[:count][between].copy()
