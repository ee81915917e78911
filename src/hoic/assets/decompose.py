"""Convex decomposition of a watertight mesh with CoACD, cached on disk.

A cache entry lives in ``cache_dir()/coacd/<key>/``, where the key is the sha256 of the mesh
(vertex bytes as float64, face bytes as int64), the CoACD version and the decomposition
parameters. An entry holds ``parts.npz`` (all parts, no pickles) and ``manifest.json``. Entries are
written to a temporary folder and renamed into place, so a crash never leaves half an entry; an
entry that cannot be read back is recomputed.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.metadata
import json
import logging
import os
import shutil
import time
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import coacd
import numpy as np
import trimesh
from scipy.spatial import QhullError

from hoic.assets.objects import ConvexPart
from hoic.config import DecompositionConfig
from hoic.errors import AssetError
from hoic.paths import cache_dir

logger = logging.getLogger(__name__)

CACHE_FORMAT = "hoic.coacd-cache/1"
"""Layout version of a cache entry; part of the key, so a new layout never reads an old entry."""

MIN_PART_VOLUME_FRACTION = 1e-6
"""Parts whose hull is smaller than this fraction of the mesh volume are dropped as slivers."""

_PARTS_FILE = "parts.npz"
_MANIFEST_FILE = "manifest.json"


@dataclass(frozen=True)
class Decomposition:
    """Convex parts of a mesh and the record of how they were made.

    Attributes:
        parts: Convex hulls in the mesh frame (m).
        manifest: The cache entry's manifest: ``key``, ``source_hash``, ``coacd_version``,
            ``parameters``, ``part_count``, ``part_volumes`` (m³), ``total_part_volume`` (m³),
            ``mesh_volume`` (m³), ``dropped_parts`` and ``seconds`` (time CoACD took, s).
        cache_hit: Whether the parts were read from the cache rather than computed.
    """

    parts: tuple[ConvexPart, ...]
    manifest: dict[str, Any]
    cache_hit: bool

    @property
    def key(self) -> str:
        """The cache key (sha256 hex digest)."""
        return str(self.manifest["key"])


def coacd_version() -> str:
    """Returns the installed CoACD version."""
    return importlib.metadata.version("coacd")


def mesh_hash(vertices: np.ndarray, faces: np.ndarray) -> str:
    """Hashes a triangle mesh.

    Args:
        vertices: Vertex positions (m); shape (V, 3).
        faces: Triangles; shape (F, 3).

    Returns:
        The sha256 hex digest of the shapes, the float64 vertex bytes and the int64 face bytes.
    """
    v, f = _as_mesh_arrays(vertices, faces)
    digest = hashlib.sha256(f"{v.shape[0]},{f.shape[0]};".encode())
    digest.update(v.tobytes())
    digest.update(f.tobytes())
    return digest.hexdigest()


def cache_key(vertices: np.ndarray, faces: np.ndarray, config: DecompositionConfig) -> str:
    """Returns the cache key of a decomposition (sha256 hex digest).

    Args:
        vertices: Vertex positions (m); shape (V, 3).
        faces: Triangles; shape (F, 3).
        config: Decomposition parameters.
    """
    record = {
        "format": CACHE_FORMAT,
        "mesh": mesh_hash(vertices, faces),
        "coacd_version": coacd_version(),
        "parameters": dataclasses.asdict(config),
    }
    return hashlib.sha256(json.dumps(record, sort_keys=True).encode()).hexdigest()


def entry_dir(key: str) -> Path:
    """Returns the folder of a cache entry (which may not exist)."""
    return cache_dir() / "coacd" / key


def lookup(
    vertices: np.ndarray, faces: np.ndarray, config: DecompositionConfig
) -> Decomposition | None:
    """Reads a decomposition from the cache without ever running CoACD.

    Args:
        vertices: Vertex positions (m); shape (V, 3).
        faces: Triangles; shape (F, 3).
        config: Decomposition parameters.

    Returns:
        The cached decomposition, or None when there is no readable entry.
    """
    key = cache_key(vertices, faces, config)
    return _read_entry(entry_dir(key), key)


def decompose(
    vertices: np.ndarray, faces: np.ndarray, config: DecompositionConfig
) -> Decomposition:
    """Splits a watertight mesh into convex parts, reading and filling the cache.

    Args:
        vertices: Vertex positions (m); shape (V, 3).
        faces: Triangles with outward normals; shape (F, 3).
        config: Decomposition parameters.

    Returns:
        The decomposition; every part's hull encloses a positive volume.

    Raises:
        AssetError: If the mesh is malformed or CoACD returns no usable part.
    """
    v, f = _as_mesh_arrays(vertices, faces)
    key = cache_key(v, f, config)
    folder = entry_dir(key)
    cached = _read_entry(folder, key)
    if cached is not None:
        logger.debug("CoACD cache hit %s (%d parts)", key[:12], len(cached.parts))
        return cached

    mesh_volume = float(trimesh.Trimesh(v, f, process=False).volume)
    start = time.perf_counter()
    raw_parts = _run_coacd(v, f, config)
    seconds = time.perf_counter() - start
    parts = _hull_parts(raw_parts, mesh_volume)
    if not parts:
        raise AssetError(
            f"convex decomposition: CoACD returned {len(raw_parts)} parts and none encloses a "
            "volume. Fix: check that the mesh is a closed solid, or change the decomposition "
            "parameters."
        )
    volumes = [float(trimesh.Trimesh(p.vertices, p.faces, process=False).volume) for p in parts]
    manifest = {
        "format": CACHE_FORMAT,
        "key": key,
        "source_hash": mesh_hash(v, f),
        "coacd_version": coacd_version(),
        "parameters": dataclasses.asdict(config),
        "part_count": len(parts),
        "part_volumes": volumes,
        "total_part_volume": sum(volumes),
        "mesh_volume": mesh_volume,
        "dropped_parts": len(raw_parts) - len(parts),
        "seconds": seconds,
    }
    logger.info(
        "CoACD decomposition %s: %d parts in %.2f s (part volume / mesh volume = %.3f)",
        key[:12],
        len(parts),
        seconds,
        sum(volumes) / mesh_volume,
    )
    _write_entry(folder, parts, manifest)
    return Decomposition(parts=parts, manifest=manifest, cache_hit=False)


def _as_mesh_arrays(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Returns C-contiguous float64 vertices (V, 3) and int64 faces (F, 3), checking shapes."""
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    f = np.ascontiguousarray(faces, dtype=np.int64)
    if v.ndim != 2 or v.shape[1] != 3 or not np.isfinite(v).all():
        raise AssetError(
            f"mesh vertices: shape {v.shape} or values are invalid. Fix: pass finite (V, 3) "
            "positions."
        )
    if f.ndim != 2 or f.shape[1] != 3 or f.size == 0 or f.min() < 0 or f.max() >= len(v):
        raise AssetError(
            f"mesh faces: shape {f.shape} or indices are invalid. Fix: pass (F, 3) vertex "
            "indices into the vertex array."
        )
    return v, f


def _run_coacd(
    vertices: np.ndarray, faces: np.ndarray, config: DecompositionConfig
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Runs CoACD quietly; returns its parts as (vertices (V, 3), faces (F, 3)) pairs."""
    coacd.set_log_level("error")
    result = coacd.run_coacd(
        coacd.Mesh(vertices, faces.astype(np.int32)),
        threshold=config.threshold,
        max_convex_hull=config.max_convex_hull,
        preprocess_resolution=config.preprocess_resolution,
        resolution=config.resolution,
        mcts_iterations=config.mcts_iterations,
        seed=config.seed,
    )
    return [(np.asarray(pv, dtype=np.float64), np.asarray(pf)) for pv, pf in result]


def _hull_parts(
    raw_parts: list[tuple[np.ndarray, np.ndarray]], mesh_volume: float
) -> tuple[ConvexPart, ...]:
    """Replaces each part by its convex hull and drops hulls without a real volume."""
    min_volume = MIN_PART_VOLUME_FRACTION * mesh_volume
    parts = []
    for index, (part_vertices, _) in enumerate(raw_parts):
        try:
            # A flat hull has zero volume; trimesh divides by it while orienting the faces.
            with np.errstate(divide="ignore", invalid="ignore"):
                hull = trimesh.convex.convex_hull(part_vertices)
                volume = hull.volume
        except (QhullError, ValueError):
            logger.info("dropped CoACD part %d: its points span no volume", index)
            continue
        if not volume > min_volume:
            logger.info("dropped CoACD part %d: hull volume %.3g m³ is a sliver", index, volume)
            continue
        parts.append(
            ConvexPart(
                vertices=np.asarray(hull.vertices, dtype=np.float64),
                faces=np.asarray(hull.faces, dtype=np.int32),
            )
        )
    return tuple(parts)


def _write_entry(folder: Path, parts: tuple[ConvexPart, ...], manifest: dict[str, Any]) -> None:
    """Writes a cache entry through a temporary folder renamed into place.

    A cache that cannot be written only costs a recomputation later, so failures are logged.
    """
    staging: Path | None = None
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
        staging = folder.parent / f".{folder.name[:12]}-{uuid.uuid4().hex}"
        staging.mkdir()
        np.savez(
            staging / _PARTS_FILE,
            vertices=np.concatenate([p.vertices for p in parts]),
            faces=np.concatenate([p.faces for p in parts]).astype(np.int64),
            vertex_counts=np.array([len(p.vertices) for p in parts], dtype=np.int64),
            face_counts=np.array([len(p.faces) for p in parts], dtype=np.int64),
        )
        (staging / _MANIFEST_FILE).write_text(json.dumps(manifest, indent=2, sort_keys=True))
        if folder.exists():
            if _read_entry(folder, manifest["key"], warn=False) is not None:
                return  # a concurrent writer published the same entry meanwhile
            shutil.rmtree(folder)  # an unreadable entry: replace it
        os.rename(staging, folder)
    except OSError as error:
        # A concurrent writer may have published the same entry first; that one is as good.
        if _read_entry(folder, manifest["key"], warn=False) is None:
            logger.warning("could not write CoACD cache entry %s: %s", folder, error)
    finally:
        if staging is not None and staging.exists():
            shutil.rmtree(staging, ignore_errors=True)


def _read_entry(folder: Path, key: str, warn: bool = True) -> Decomposition | None:
    """Reads a cache entry; returns None when it is missing or unreadable (logged if `warn`)."""
    if not folder.exists():
        return None
    try:
        manifest = json.loads((folder / _MANIFEST_FILE).read_text())
        if manifest["key"] != key or manifest["format"] != CACHE_FORMAT:
            raise ValueError("manifest does not match its key")
        with np.load(folder / _PARTS_FILE, allow_pickle=False) as data:
            parts = _split_parts(
                data["vertices"], data["faces"], data["vertex_counts"], data["face_counts"]
            )
        if len(parts) != manifest["part_count"]:
            raise ValueError("part count differs from the manifest")
    except (OSError, EOFError, KeyError, TypeError, ValueError, zipfile.BadZipFile) as error:
        if warn:
            logger.warning("CoACD cache entry %s is unreadable (%s); recomputing", folder, error)
        return None
    return Decomposition(parts=parts, manifest=manifest, cache_hit=True)


def _split_parts(
    vertices: np.ndarray, faces: np.ndarray, vertex_counts: np.ndarray, face_counts: np.ndarray
) -> tuple[ConvexPart, ...]:
    """Splits concatenated part arrays, checking their consistency (ValueError otherwise)."""
    if (
        vertices.ndim != 2
        or vertices.shape[1] != 3
        or faces.ndim != 2
        or faces.shape[1] != 3
        or len(vertex_counts) != len(face_counts)
        or len(vertex_counts) == 0
        or int(vertex_counts.sum()) != len(vertices)
        or int(face_counts.sum()) != len(faces)
        or not np.isfinite(vertices).all()
    ):
        raise ValueError("part arrays are inconsistent")
    v_split = np.split(vertices.astype(np.float64), np.cumsum(vertex_counts)[:-1])
    f_split = np.split(faces, np.cumsum(face_counts)[:-1])
    parts = []
    for part_vertices, part_faces in zip(v_split, f_split, strict=True):
        if part_faces.size == 0 or part_faces.min() < 0 or part_faces.max() >= len(part_vertices):
            raise ValueError("face indices out of range")
        parts.append(ConvexPart(vertices=part_vertices, faces=part_faces.astype(np.int32)))
    return tuple(parts)
