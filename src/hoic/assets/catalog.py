"""Finding objects by name: the built-in ones and those imported by the user."""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import trimesh

from hoic.assets import decompose, importer
from hoic.assets.meshes import banana_mesh, bottle_mesh, box_mesh
from hoic.assets.objects import BUILTIN_MASSES, ObjectAsset, box_asset, mesh_asset
from hoic.config import DecompositionConfig
from hoic.constants import BUILTIN_OBJECTS
from hoic.errors import AssetError
from hoic.paths import imported_object_names, known_object_names

logger = logging.getLogger(__name__)

_BUILTIN_MESHES: dict[str, Callable[[], trimesh.Trimesh]] = {
    "box": box_mesh,
    "bottle": bottle_mesh,
    "banana": banana_mesh,
}
_PRIMITIVE_BOXES = frozenset({"box"})
"""Built-ins that collide through a primitive box rather than convex parts."""


@dataclass(frozen=True)
class ObjectInfo:
    """A row of the object listing.

    Attributes:
        name: Object name.
        kind: ``"builtin"`` or ``"imported"``.
        mass: Mass (kg).
        extents: Bounding-box size along x, y, z (m).
        collision: How the object collides, e.g. ``"box primitive"`` or ``"4 convex parts"``.
    """

    name: str
    kind: str
    mass: float
    extents: tuple[float, float, float]
    collision: str


def load_object(name: str, config: DecompositionConfig | None = None) -> ObjectAsset:
    """Loads a built-in or imported object; convex parts come from the decomposition cache.

    Args:
        name: Object name, see `hoic.paths.known_object_names`.
        config: Decomposition parameters (unused for the primitive box); None means the
            defaults for built-ins and the parameters recorded at import for imported objects.

    Raises:
        AssetError: If no object has this name, or its files are unreadable.
    """
    if name in BUILTIN_OBJECTS:
        mesh = _BUILTIN_MESHES[name]()
        mass = BUILTIN_MASSES[name]
        if name in _PRIMITIVE_BOXES:
            return box_asset(name, mesh, mass, source="builtin")
        parts = decompose.decompose(
            mesh.vertices, mesh.faces, config or DecompositionConfig()
        ).parts
        return mesh_asset(name, mesh, mass, parts, source="builtin")
    if name in imported_object_names():
        return importer.load_imported(name, config)
    raise AssetError(
        f"object: {name!r} is not a known object (known: {', '.join(known_object_names())}). "
        "Fix: use one of those names, or import a mesh with hoic assets import."
    )


def list_objects(
    config: DecompositionConfig = DecompositionConfig(),  # noqa: B008 (frozen dataclass)
) -> list[ObjectInfo]:
    """Describes every known object, built-in first, without running a decomposition.

    Args:
        config: Decomposition parameters whose cached part counts are reported for built-ins.
    """
    infos = [_builtin_info(name, config) for name in BUILTIN_OBJECTS]
    for name in imported_object_names():
        if name in BUILTIN_OBJECTS:
            continue
        try:
            record = importer.read_record(name)
            extents = tuple(float(e) for e in record["extents"])
            info = ObjectInfo(
                name=name,
                kind="imported",
                mass=float(record["mass"]),
                extents=(extents[0], extents[1], extents[2]),
                collision=_parts_description(int(record["part_count"])),
            )
        except (AssetError, KeyError, TypeError, ValueError, IndexError) as error:
            logger.warning("skipped imported object %r: %s", name, error)
            continue
        infos.append(info)
    return infos


def format_object_table(infos: Sequence[ObjectInfo]) -> str:
    """Formats an object listing as a fixed-width text table (mass in g, extents in mm)."""
    header = ("name", "kind", "mass (g)", "extents x × y × z (mm)", "collision")
    rows = [
        (
            info.name,
            info.kind,
            f"{info.mass * 1000:.1f}",
            " × ".join(f"{e * 1000:.1f}" for e in info.extents),
            info.collision,
        )
        for info in infos
    ]
    widths = [max(len(row[i]) for row in [header, *rows]) for i in range(len(header))]
    right_aligned = {2, 3}

    def line(cells: Sequence[str]) -> str:
        padded = [
            cell.rjust(width) if i in right_aligned else cell.ljust(width)
            for i, (cell, width) in enumerate(zip(cells, widths, strict=True))
        ]
        return "  ".join(padded).rstrip()

    return "\n".join([line(header), *(line(row) for row in rows)])


def _builtin_info(name: str, config: DecompositionConfig) -> ObjectInfo:
    """Describes a built-in object; reports a part count only when the decomposition is cached."""
    mesh = _BUILTIN_MESHES[name]()
    extents = mesh.extents
    if name in _PRIMITIVE_BOXES:
        collision = "box primitive"
    else:
        cached = decompose.lookup(mesh.vertices, mesh.faces, config)
        collision = (
            f"CoACD, {_parts_description(len(cached.parts))}"
            if cached is not None
            else "CoACD convex parts (not computed yet)"
        )
    return ObjectInfo(
        name=name,
        kind="builtin",
        mass=BUILTIN_MASSES[name],
        extents=(float(extents[0]), float(extents[1]), float(extents[2])),
        collision=collision,
    )


def _parts_description(count: int) -> str:
    """Returns e.g. ``"1 convex part"`` or ``"4 convex parts"``."""
    return f"{count} convex part" if count == 1 else f"{count} convex parts"
