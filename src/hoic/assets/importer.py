"""Import of user meshes (OBJ, STL, PLY) as objects, and reading them back.

An imported object lives in ``imported_objects_dir()/<name>/`` as ``object.json`` (the record) and
``mesh.npz`` (the normalised mesh: metres, bounding-box centre at the origin). Both are written to
a staging folder and renamed into place, so an object is either complete or absent. The convex
parts are not stored with the object: they come from the decomposition cache, and are recomputed
deterministically when the cache has been cleared.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import math
import os
import re
import shutil
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from hoic.assets.decompose import decompose, mesh_hash
from hoic.assets.objects import ObjectAsset, mesh_asset
from hoic.config import DecompositionConfig
from hoic.constants import BUILTIN_OBJECTS
from hoic.errors import AssetError
from hoic.paths import OBJECT_MANIFEST, imported_objects_dir

logger = logging.getLogger(__name__)

OBJECT_FORMAT = "hoic.object/1"
MESH_FILE = "mesh.npz"
SUPPORTED_SUFFIXES: tuple[str, ...] = (".obj", ".stl", ".ply")
UNITS: dict[str, float] = {"m": 1.0, "mm": 0.001}
"""Length of one file unit in metres."""
MAX_EXTENT = 1.0
"""Largest accepted extent of an object (m)."""
MIN_EXTENT = 0.005
"""Smallest accepted largest extent of an object (m)."""
MIN_THICKNESS = 0.0005
"""Smallest accepted thickness (m): the shortest side of the mesh's oriented bounding box.
Thinner solids are below what the contacts resolve (MuJoCo fails on the convex parts)."""
MAX_FACES = 200_000
"""Default face limit of an import: CoACD's decomposition grows with the faces (a 2 M-face mesh
takes minutes and gigabytes)."""
FRAGMENT_SHARE = 0.05
"""An open connected component with fewer faces than this share of the largest component's is a
stray fragment, dropped by the repair (-); a larger open one is part of the object."""

_NAME_PATTERN = re.compile(r"[a-z0-9_]{1,64}")


@dataclass(frozen=True)
class MeshRepair:
    """What `repair_mesh` dropped: the stray fragments of a scan.

    Attributes:
        components: Connected components of the cleaned mesh (faces joined across edges that
            exactly two faces share).
        dropped_components: Stray fragments dropped: open components with fewer faces than
            `FRAGMENT_SHARE` of the largest component's.
        dropped_faces: Faces of the dropped fragments.
    """

    components: int = 1
    dropped_components: int = 0
    dropped_faces: int = 0

    def describe(self) -> str:
        """The drop in words, e.g. ``"7 stray fragments (7 faces)"``; empty when none."""
        if not self.dropped_components:
            return ""
        plural = "" if self.dropped_components == 1 else "s"
        faces = "" if self.dropped_faces == 1 else "s"
        return (
            f"{self.dropped_components} stray fragment{plural} ({self.dropped_faces:,} face{faces})"
        )


@dataclass(frozen=True)
class ImportResult:
    """The outcome of an import.

    Attributes:
        asset: The imported object.
        cache_hit: Whether its convex decomposition came from the cache.
        object_dir: Folder the object was saved to.
        repair: The stray fragments the repair dropped (none for a clean mesh).
    """

    asset: ObjectAsset
    cache_hit: bool
    object_dir: Path
    repair: MeshRepair = dataclasses.field(default_factory=MeshRepair)


def import_mesh(
    path: str | os.PathLike[str],
    name: str,
    mass: float,
    scale: float = 1.0,
    units: str = "m",
    config: DecompositionConfig = DecompositionConfig(),  # noqa: B008 (frozen dataclass)
    max_faces: int = MAX_FACES,
) -> ImportResult:
    """Imports a mesh file as an object, replacing an imported object of the same name.

    The mesh is converted to metres (``units``, then ``scale``), repaired (merged vertices, no
    degenerate or duplicate faces, stray fragments dropped, small holes closed, consistent outward
    winding: `repair_mesh`), centred on its bounding box and decomposed into convex parts
    (cached). The stray fragments a scan loses are reported in the result (``repair``) and the
    record (``dropped_fragments``, absent when none were dropped).

    Args:
        path: OBJ, STL or PLY file; a file with several meshes is merged into one.
        name: Object name: lower-case letters, digits and underscores, not a built-in name.
        mass: Mass (kg), finite and positive.
        scale: Uniform scale applied after the unit conversion (-).
        units: Unit of the file's coordinates, ``"m"`` or ``"mm"``.
        config: Decomposition parameters.
        max_faces: Refuse a mesh with more faces than this (decimate it first, or raise it).

    Returns:
        The object, whether the decomposition was a cache hit, and the object's folder.

    Raises:
        AssetError: If an argument is invalid, the file cannot be read, the mesh has an
            implausible size or thickness, too many faces, or is not watertight after repair
            (a component too large to be a stray fragment is open, the largest one above all).
    """
    _check_name(name)
    mass = _check_positive("mass", mass, "kg", "give the object's mass in kilograms, e.g. 0.05")
    scale = _check_positive("scale", scale, "", "give a positive factor such as 0.01 or 1")
    if units not in UNITS:
        raise AssetError(
            f"units: {units!r} is not supported. Fix: use one of {', '.join(UNITS)} "
            "(e.g. --units mm)."
        )
    source = Path(path)
    source_bytes = _read_source(source)
    mesh = _load_mesh(source)
    if len(mesh.faces) > max_faces:
        raise AssetError(
            f"{source.name}: {len(mesh.faces):,} faces, more than {max_faces:,}; the convex "
            "decomposition would take minutes and gigabytes. Fix: decimate the mesh (e.g. "
            "Blender's Decimate modifier, or trimesh's simplify_quadric_decimation), or pass "
            "--max-faces to accept it."
        )
    mesh.apply_scale(UNITS[units] * scale)
    _check_size(mesh, source, units)
    repair = repair_mesh(mesh)
    if repair.dropped_components:
        _check_size(mesh, source, units)  # the object without its fragments
    _check_watertight(mesh, source, repair)
    mesh.apply_translation(-mesh.bounds.mean(axis=0))

    decomposition = decompose(mesh.vertices, mesh.faces, config)
    source_sha = hashlib.sha256(source_bytes).hexdigest()
    asset = mesh_asset(name, mesh, mass, decomposition.parts, source=source_sha)
    record = {
        "format": OBJECT_FORMAT,
        "name": name,
        "mass": mass,
        "units": units,
        "scale": scale,
        "source_file": source.name,
        "source_sha256": source_sha,
        "mesh_hash": mesh_hash(mesh.vertices, mesh.faces),
        "extents": asset.extents.tolist(),
        "volume": float(mesh.volume),
        "com": asset.com.tolist(),
        "inertia": asset.inertia.tolist(),
        "decomposition_key": decomposition.key,
        "decomposition_parameters": dataclasses.asdict(config),
        "part_count": len(decomposition.parts),
    }
    if repair.dropped_components:
        record["dropped_fragments"] = {
            "components": repair.dropped_components,
            "faces": repair.dropped_faces,
        }
        logger.info(
            "%s: dropped %s, kept %d faces", source.name, repair.describe(), len(mesh.faces)
        )
    object_dir = _save_object(name, record, mesh)
    logger.info(
        "imported %s from %s: %d convex parts (cache %s)",
        name,
        source.name,
        len(decomposition.parts),
        "hit" if decomposition.cache_hit else "miss",
    )
    return ImportResult(
        asset=asset, cache_hit=decomposition.cache_hit, object_dir=object_dir, repair=repair
    )


def read_record(name: str) -> dict[str, Any]:
    """Reads the ``object.json`` record of an imported object.

    Raises:
        AssetError: If the object does not exist or its record is unreadable.
    """
    path = imported_objects_dir() / name / OBJECT_MANIFEST
    try:
        record = json.loads(path.read_text())
        if record["format"] != OBJECT_FORMAT or record["name"] != name:
            raise ValueError("format or name does not match")
    except (OSError, KeyError, TypeError, ValueError) as error:
        raise AssetError(
            f"object {name!r}: {path} is unreadable ({error}). Fix: import the mesh again with "
            "hoic assets import."
        ) from error
    return record


def load_imported(name: str, config: DecompositionConfig | None = None) -> ObjectAsset:
    """Loads an imported object, with convex parts from the decomposition cache.

    Args:
        name: Name the object was imported under.
        config: Decomposition parameters; None means those recorded at import.

    Raises:
        AssetError: If the object's files are missing or unreadable.
    """
    record = read_record(name)
    path = imported_objects_dir() / name / MESH_FILE
    try:
        with np.load(path, allow_pickle=False) as data:
            vertices = np.asarray(data["vertices"], dtype=np.float64)
            faces = np.asarray(data["faces"], dtype=np.int64)
        mass = float(record["mass"])
        source = str(record["source_sha256"])
        if config is None:
            config = DecompositionConfig(**record["decomposition_parameters"])
    except (OSError, EOFError, KeyError, TypeError, ValueError, zipfile.BadZipFile) as error:
        raise AssetError(
            f"object {name!r}: {path} is unreadable ({error}). Fix: import the mesh again with "
            "hoic assets import."
        ) from error
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    decomposition = decompose(vertices, faces, config)
    return mesh_asset(name, mesh, mass, decomposition.parts, source=source)


def repair_mesh(mesh: trimesh.Trimesh) -> MeshRepair:
    """Repairs a mesh in place with trimesh.

    Merges coincident vertices, removes degenerate and duplicate faces and unused vertices,
    drops stray fragments, makes the winding consistent and outward, and closes triangle and
    quad holes.

    Stray fragments are what a scanner leaves beside the object: loose triangles, fins hanging
    off the surface, torn patches. The mesh is split into connected components, faces joined
    across the edges that exactly two faces share (so a fin that shares edges with the surface
    is a component of its own). A component is dropped when it is open (an edge not shared by
    two of its faces) and has fewer faces than `FRAGMENT_SHARE` of the largest component's.
    Closed components are kept whatever their size (a separate solid is a part, e.g. a cap);
    open ones at or above the share are kept for the hole filling to close (or, still open, for
    the import to refuse). A mesh without fragments is left exactly as the clean-up makes it.

    Returns:
        The components found and the fragments dropped.
    """
    mesh.merge_vertices(merge_tex=True, merge_norm=True)
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.update_faces(mesh.unique_faces())
    mesh.remove_unreferenced_vertices()
    labels, sizes, open_edges = _components(mesh)
    fragment = (open_edges > 0) & (sizes < FRAGMENT_SHARE * sizes.max(initial=0))
    repair = MeshRepair(
        components=len(sizes),
        dropped_components=int(fragment.sum()),
        dropped_faces=int(sizes[fragment].sum()),
    )
    if repair.dropped_components:
        mesh.update_faces(~fragment[labels])
        mesh.remove_unreferenced_vertices()
    trimesh.repair.fix_winding(mesh)
    trimesh.repair.fill_holes(mesh)
    trimesh.repair.fix_inversion(mesh, multibody=True)
    return repair


def _components(mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Splits a mesh into connected components across the edges that exactly two faces share.

    Returns:
        labels: Each face's component; shape (F,), int.
        sizes: Each component's faces; shape (C,), int.
        open_edges: Each component's edges not shared by exactly two of its own faces (open
            or non-manifold); shape (C,), int.
    """
    count = len(mesh.faces)
    if count == 0:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, empty
    labels = np.asarray(
        trimesh.graph.connected_component_labels(mesh.face_adjacency, node_count=count),
        dtype=np.int64,
    )
    sizes = np.bincount(labels)
    edge_labels = labels[mesh.edges_face]
    keyed = np.column_stack([edge_labels, mesh.edges_sorted])
    _, first, inverse = np.unique(keyed, axis=0, return_index=True, return_inverse=True)
    uses = np.bincount(inverse.reshape(-1))
    open_edges = np.bincount(edge_labels[first[uses != 2]], minlength=len(sizes))
    return labels, sizes, open_edges


def _check_name(name: object) -> None:
    """Rejects a name that is not a simple identifier or that is a built-in object's."""
    if not isinstance(name, str) or not _NAME_PATTERN.fullmatch(name):
        raise AssetError(
            f"name: {name!r} is not a simple identifier. Fix: use 1–64 lower-case letters, "
            "digits and underscores, e.g. 'mug_2'."
        )
    if name in BUILTIN_OBJECTS:
        raise AssetError(
            f"name: {name!r} is a built-in object. Fix: choose a name other than "
            f"{', '.join(BUILTIN_OBJECTS)}."
        )


def _check_positive(field: str, value: object, unit: str, fix: str) -> float:
    """Returns a finite positive number as a float, or raises an AssetError naming the field."""
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        number = math.nan
    if isinstance(value, bool) or not math.isfinite(number) or number <= 0:
        shown = f"{value!r} {unit}" if unit else repr(value)
        raise AssetError(f"{field}: {shown} is not a finite positive number. Fix: {fix}.")
    return number


def _read_source(path: Path) -> bytes:
    """Returns the bytes of a supported mesh file, or raises an AssetError."""
    if path.suffix.lower() not in SUPPORTED_SUFFIXES:
        raise AssetError(
            f"path: {str(path)!r} has the unsupported extension {path.suffix!r}. Fix: export "
            f"the mesh as one of {', '.join(SUPPORTED_SUFFIXES)}."
        )
    if not path.is_file():
        raise AssetError(
            f"path: {str(path)!r} does not exist or is not a file. Fix: check the file name."
        )
    return path.read_bytes()


def _load_mesh(path: Path) -> trimesh.Trimesh:
    """Loads a mesh file with trimesh, merging a scene into one mesh."""
    try:
        mesh = trimesh.load(path, force="mesh")
    except Exception as error:  # trimesh's parsers raise many exception types
        raise AssetError(
            f"path: {str(path)!r} could not be read as a mesh ({error}). Fix: export it again "
            f"as {', '.join(SUPPORTED_SUFFIXES)}."
        ) from error
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise AssetError(
            f"path: {str(path)!r} contains no triangles. Fix: export a triangle mesh (or a "
            "polygon mesh, which is triangulated on import)."
        )
    if not np.isfinite(mesh.vertices).all():
        raise AssetError(
            f"path: {str(path)!r} has non-finite vertex coordinates. Fix: clean the mesh in a "
            "modelling tool and export it again."
        )
    return mesh


def _check_size(mesh: trimesh.Trimesh, path: Path, units: str) -> None:
    """Rejects an object whose largest extent (after unit conversion) is implausible."""
    extent = float(mesh.extents.max())
    measured = f"its largest extent is {extent:.4g} m ({extent * 1000:.4g} mm)"
    if extent > MAX_EXTENT:
        if units == "m" and MIN_EXTENT <= extent / 1000 <= MAX_EXTENT:
            fix = (
                "if the file is in millimetres, import it with --units mm; otherwise pass "
                "--scale (e.g. 0.01 for centimetres)"
            )
        else:
            fix = "pass --scale so that the largest extent lies between 5 mm and 1 m"
        raise AssetError(f"{path.name}: {measured}, more than {MAX_EXTENT:g} m. Fix: {fix}.")
    if extent < MIN_EXTENT:
        if units == "mm" and MIN_EXTENT <= extent * 1000 <= MAX_EXTENT:
            fix = "if the file is in metres, import it with --units m"
        else:
            fix = "pass --scale so that the largest extent lies between 5 mm and 1 m"
        raise AssetError(
            f"{path.name}: {measured}, less than {MIN_EXTENT * 1000:g} mm. Fix: {fix}."
        )
    thickness = float(mesh.bounding_box_oriented.extents.min())
    if thickness < MIN_THICKNESS:
        raise AssetError(
            f"{path.name}: it is {thickness * 1000:.3g} mm thick, less than "
            f"{MIN_THICKNESS * 1000:g} mm, too thin to collide with. Fix: give the solid a "
            f"thickness of at least {MIN_THICKNESS * 1000:g} mm (a sheet as a thin box)."
        )


def _check_watertight(mesh: trimesh.Trimesh, path: Path, repair: MeshRepair) -> None:
    """Rejects a mesh that does not bound a solid after repair, saying which check failed and,
    for a mesh of several components, which of them is open."""
    counts = np.bincount(trimesh.grouping.unique_rows(mesh.edges_sorted)[1])
    open_edges = int((counts == 1).sum())
    shared_edges = int((counts > 2).sum())
    problems = []
    if open_edges:
        where = _open_component(mesh, repair)
        problems.append(f"{open_edges} open boundary edges (holes){where}")
    if shared_edges:
        problems.append(f"{shared_edges} edges shared by more than two faces")
    if not problems and not mesh.is_winding_consistent:
        problems.append("inconsistent face winding")
    if not problems and not mesh.volume > 0:
        problems.append(f"a non-positive enclosed volume ({mesh.volume:.3g} m³)")
    if problems:
        if repair.dropped_components:
            problems.append(f"the repair dropped {repair.describe()} but cannot close the rest")
        raise AssetError(
            f"{path.name}: the mesh is not watertight after repair: {'; '.join(problems)}. "
            "Fix: close the mesh in a modelling tool (e.g. MeshLab's 'Close Holes' or Blender's "
            "3D-Print toolbox) and import it again."
        )
    if mesh.body_count > 1:
        logger.warning(
            "%s has %d separate bodies; overlapping bodies would count twice in the mass "
            "properties",
            path.name,
            mesh.body_count,
        )


def _open_component(mesh: trimesh.Trimesh, repair: MeshRepair) -> str:
    """Where a repaired mesh that had several components is open, e.g. ``" in its largest
    component (2,000 faces)"``; empty for a mesh that was one component."""
    _, sizes, open_edges = _components(mesh)
    if repair.components < 2 or not open_edges.any():
        return ""
    largest = int(np.argmax(sizes))
    if open_edges[largest]:
        return f" in its largest component ({sizes[largest]:,} faces)"
    faces = int(sizes[open_edges > 0].max())
    return (
        f" in a component of {faces:,} faces, too large for a stray fragment (at least "
        f"{FRAGMENT_SHARE:.0%} of the largest component's {sizes[largest]:,})"
    )


def _save_object(name: str, record: dict[str, Any], mesh: trimesh.Trimesh) -> Path:
    """Writes an object's folder atomically, replacing an existing one; returns the folder."""
    root = imported_objects_dir()
    staging_root = root.parent / ".objects-staging"
    root.mkdir(parents=True, exist_ok=True)
    staging_root.mkdir(parents=True, exist_ok=True)
    staging = staging_root / f"{name}-{uuid.uuid4().hex}"
    staging.mkdir()
    final = root / name
    retired = staging.with_name(staging.name + "-old")
    try:
        np.savez(
            staging / MESH_FILE,
            vertices=np.asarray(mesh.vertices, dtype=np.float64),
            faces=np.asarray(mesh.faces, dtype=np.int64),
        )
        (staging / OBJECT_MANIFEST).write_text(json.dumps(record, indent=2))
        if final.exists():
            os.rename(final, retired)
        try:
            os.rename(staging, final)
        except OSError:
            if retired.exists():
                os.rename(retired, final)
            raise
    except OSError as error:
        raise AssetError(
            f"object {name!r}: could not write {final} ({error}). Fix: check that the data "
            "folder (HOIC_DATA_DIR) is writable."
        ) from error
    finally:
        for leftover in (staging, retired):
            if leftover.exists():
                shutil.rmtree(leftover, ignore_errors=True)
    return final
