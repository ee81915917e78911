"""Object assets: a visual mesh, a collision proxy and the mass properties of a rigid object.

The collision proxy is either a primitive box (the built-in box) or a set of convex parts from
CoACD. Unlike the authors, hoic does not shrink the collision proxy relative to the visual mesh:
their collision box was 7–16 % smaller than the visual box along each axis and their bottle and
banana pieces were scaled by 0.95, so hand and visual object interpenetrated even where the
simulated contacts did not, which inflated the penetration they measured.

Mass properties assume a uniform density (mass / volume of the watertight visual mesh).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from hoic.errors import AssetError

BUILTIN_MASSES: dict[str, float] = {"box": 0.02143, "bottle": 0.0498, "banana": 0.0283}
"""Masses of the built-in objects (kg), from the authors' object files."""


@dataclass(frozen=True)
class ConvexPart:
    """One convex collision piece of an object.

    Attributes:
        vertices: Hull vertices in the body frame (m); shape (V, 3), float64.
        faces: Hull triangles, outward-facing; shape (F, 3), int32.
    """

    vertices: np.ndarray
    faces: np.ndarray


@dataclass(frozen=True)
class ObjectAsset:
    """A rigid object ready to be placed in a scene.

    Attributes:
        name: Asset name (built-in or imported).
        mass: Mass (kg).
        visual_vertices: Visual mesh vertices in the body frame (m), bounding-box centre at the
            origin; shape (V, 3), float64.
        visual_faces: Visual mesh triangles; shape (F, 3), int32.
        box_half_size: Half edge lengths (m) of a primitive collision box centred at the origin,
            or None when the object collides through `convex_parts`.
        convex_parts: Convex collision pieces in the body frame; empty for a primitive box.
        com: Centre of mass in the body frame (m); shape (3,).
        inertia: Inertia tensor about the centre of mass, body-frame axes (kg·m²); shape (3, 3).
        source: ``"builtin"``, or the sha256 of the imported source file.
    """

    name: str
    mass: float
    visual_vertices: np.ndarray
    visual_faces: np.ndarray
    box_half_size: tuple[float, float, float] | None
    convex_parts: tuple[ConvexPart, ...]
    com: np.ndarray
    inertia: np.ndarray
    source: str

    @property
    def extents(self) -> np.ndarray:
        """Bounding-box size of the visual mesh along x, y, z (m); shape (3,)."""
        return self.visual_vertices.max(axis=0) - self.visual_vertices.min(axis=0)


def mesh_mass_properties(mesh: trimesh.Trimesh, mass: float) -> tuple[np.ndarray, np.ndarray]:
    """Computes the centre of mass and inertia of a uniform-density solid.

    Args:
        mesh: A watertight mesh with outward normals (m).
        mass: Total mass (kg).

    Returns:
        com: Centre of mass (m); shape (3,).
        inertia: Inertia tensor about the centre of mass, mesh axes (kg·m²); shape (3, 3).

    Raises:
        AssetError: If the mesh does not enclose a positive volume.
    """
    volume = float(mesh.volume)
    if not np.isfinite(volume) or volume <= 0:
        raise AssetError(
            f"mesh volume: {volume:.3g} m³ is not positive. Fix: provide a closed mesh with "
            "outward-facing normals."
        )
    # trimesh integrates with unit density: scale by the actual density mass / volume.
    density = mass / volume
    com = np.asarray(mesh.center_mass, dtype=np.float64)
    inertia = np.asarray(mesh.moment_inertia, dtype=np.float64) * density
    return com, 0.5 * (inertia + inertia.T)


def box_inertia(size: tuple[float, float, float] | np.ndarray, mass: float) -> np.ndarray:
    """Returns the inertia of a solid box about its centre (kg·m²); shape (3, 3).

    Args:
        size: Edge lengths along x, y, z (m).
        mass: Mass (kg).
    """
    sx, sy, sz = (float(s) for s in size)
    return np.diag([sy**2 + sz**2, sx**2 + sz**2, sx**2 + sy**2]) * (mass / 12.0)


def mesh_asset(
    name: str,
    mesh: trimesh.Trimesh,
    mass: float,
    convex_parts: tuple[ConvexPart, ...],
    source: str,
) -> ObjectAsset:
    """Builds an asset that collides through convex parts, with mass properties from its mesh.

    Args:
        name: Asset name.
        mesh: Watertight visual mesh in the body frame (m).
        mass: Mass (kg).
        convex_parts: Convex collision pieces in the body frame.
        source: ``"builtin"`` or the sha256 of the imported source file.
    """
    com, inertia = mesh_mass_properties(mesh, mass)
    return ObjectAsset(
        name=name,
        mass=mass,
        visual_vertices=np.asarray(mesh.vertices, dtype=np.float64),
        visual_faces=np.asarray(mesh.faces, dtype=np.int32),
        box_half_size=None,
        convex_parts=convex_parts,
        com=com,
        inertia=inertia,
        source=source,
    )


def box_asset(name: str, mesh: trimesh.Trimesh, mass: float, source: str) -> ObjectAsset:
    """Builds an asset that collides through a primitive box matching its (box) mesh exactly.

    Args:
        name: Asset name.
        mesh: Box mesh centred at the origin, edges along the axes (m).
        mass: Mass (kg).
        source: ``"builtin"`` or the sha256 of the imported source file.
    """
    size = np.asarray(mesh.extents, dtype=np.float64)
    half = (float(size[0]) / 2, float(size[1]) / 2, float(size[2]) / 2)
    return ObjectAsset(
        name=name,
        mass=mass,
        visual_vertices=np.asarray(mesh.vertices, dtype=np.float64),
        visual_faces=np.asarray(mesh.faces, dtype=np.int32),
        box_half_size=half,
        convex_parts=(),
        com=np.zeros(3),
        inertia=box_inertia(size, mass),
        source=source,
    )
