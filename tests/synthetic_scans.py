"""Synthetic tracker scans for the tests: a clean mesh made noisy and broken as reconstructions
are (vertex noise, stray fragments, duplicate faces, small holes), with what was done to it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh


@dataclass(frozen=True)
class Scan:
    """A broken scan and the solid it was made from.

    Attributes:
        mesh: The scan, as a tracker would write it.
        body: The noisy solid alone (what a repair should give back).
        fragments: Stray fragments added (fins, loose triangles, torn patches).
        fragment_faces: Their faces.
    """

    mesh: trimesh.Trimesh
    body: trimesh.Trimesh
    fragments: int
    fragment_faces: int


def make_scan(
    clean: trimesh.Trimesh,
    seed: int = 0,
    noise: float = 0.0007,
    fins: int = 3,
    loose: int = 2,
    patches: int = 1,
    duplicates: int = 3,
    holes: int = 2,
) -> Scan:
    """Breaks a clean, watertight mesh (m) the way a reconstruction does.

    Args:
        clean: The solid.
        seed: Random seed.
        noise: Standard deviation of the vertex noise (m), cut off at twice that.
        fins: Triangles folded over the surface, each on two of its edges and open on the third
            (they make edges shared by three faces).
        loose: Loose triangles a few millimetres off the surface.
        patches: Torn patches (two triangles sharing an edge) off the surface.
        duplicates: Faces repeated, every other one with the opposite winding.
        holes: Single triangles removed (holes that trimesh closes).
    """
    rng = np.random.default_rng(seed)
    offsets = np.clip(rng.normal(scale=noise, size=clean.vertices.shape), -2 * noise, 2 * noise)
    vertices = clean.vertices + offsets
    faces = np.asarray(clean.faces, dtype=np.int64)
    body = trimesh.Trimesh(vertices, faces, process=False)
    assert body.is_watertight and body.volume > 0

    used = np.zeros(len(vertices), dtype=bool)  # fins and holes on separate vertices
    fin_faces = []
    for pair in rng.permutation(body.face_adjacency):
        if len(fin_faces) == fins:
            break
        corners = np.unique(faces[pair])
        if used[corners].any():
            continue
        shared = np.intersect1d(faces[pair[0]], faces[pair[1]])
        a = np.setdiff1d(faces[pair[0]], shared)[0]
        d = np.setdiff1d(faces[pair[1]], shared)[0]
        fin_faces.append([a, shared[0], d])
        used[corners] = True
    removed = []
    for index in rng.permutation(len(faces)):
        if len(removed) == holes:
            break
        if not used[faces[index]].any():
            removed.append(index)
            used[faces[index]] = True

    extra_vertices, extra_faces = [], []
    top = body.bounds[1]
    for k in range(loose + patches):
        corner = top + 0.003 + 0.004 * k  # off the surface, beyond its bounding box
        base = len(vertices) + sum(len(v) for v in extra_vertices)
        if k < loose:
            extra_vertices.append(corner + rng.normal(scale=0.001, size=(3, 3)))
            extra_faces.append(base + np.array([[0, 1, 2]]))
        else:
            extra_vertices.append(corner + rng.normal(scale=0.001, size=(4, 3)))
            extra_faces.append(base + np.array([[0, 1, 2], [0, 2, 3]]))
    repeated = faces[rng.choice(len(faces), duplicates, replace=False)]
    repeated[::2] = repeated[::2, ::-1]

    kept = np.delete(faces, removed, axis=0)
    folded = np.asarray(fin_faces, dtype=np.int64).reshape(-1, 3)
    scan_faces = np.concatenate([kept, folded, repeated, *extra_faces])
    scan_vertices = np.concatenate([vertices, *extra_vertices])
    mesh = trimesh.Trimesh(scan_vertices, scan_faces, process=False)
    return Scan(
        mesh=mesh,
        body=body,
        fragments=len(fin_faces) + loose + patches,
        fragment_faces=len(fin_faces) + loose + 2 * patches,
    )
