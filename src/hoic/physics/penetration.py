"""Penetration of the hand into the object's visual mesh.

MuJoCo's contacts are computed against the object's collision proxy (a box, or convex parts), and
`contact.pos` is the midpoint between the two surfaces: half-way into the overlap. The depth here
is taken at the hand surface's deepest point instead, ``pos − dist/2 · n`` (n from hand to object,
dist < 0 when overlapping), and measured against the *visual* mesh: the signed distance of that
point to the mesh, negative inside. For the box, whose proxy is its visual mesh, the depth equals
−dist exactly.

The signed distance is exact in magnitude (the closest point on the mesh, found through a
bounding-volume hierarchy) and takes its sign from the angle-weighted pseudo-normal of the closest
feature (face, edge or vertex; Bærentzen & Aanæs 2005). The pseudo-normal needs consistently
oriented faces but not a closed mesh: at a boundary edge the pseudo-normal is the one face's
normal, so points beside a hole get the sign of the surface they are closest to.
"""

from __future__ import annotations

import math
import weakref
from typing import TYPE_CHECKING

import numba
import numpy as np
from numpy.typing import NDArray

from hoic.physics.contacts import Contacts

if TYPE_CHECKING:
    from hoic.assets.objects import ObjectAsset
    from hoic.scene.build import Scene

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

_LEAF_SIZE = 4
_STACK_SIZE = 128


class MeshSDF:
    """Signed distance to a triangle mesh (negative inside), in the mesh's own frame.

    Args:
        vertices: Vertices (V, 3), m.
        faces: Triangles (F, 3), consistently oriented (counter-clockwise seen from outside).
    """

    def __init__(self, vertices: NDArray, faces: NDArray) -> None:
        vertices = np.ascontiguousarray(vertices, dtype=np.float64)
        faces = np.asarray(faces, dtype=np.int64)
        a, b, c = (vertices[faces[:, k]] for k in range(3))
        cross = np.cross(b - a, c - a)
        area2 = np.linalg.norm(cross, axis=1)
        keep = area2 > 1e-18
        faces, cross, area2 = faces[keep], cross[keep], area2[keep]
        self.vertices = vertices
        self.faces = np.ascontiguousarray(faces)
        self.face_normals = np.ascontiguousarray(cross / area2[:, None])
        self.edge_normals = _edge_normals(self.faces, self.face_normals)
        self.vertex_normals = _vertex_normals(vertices, self.faces, self.face_normals)
        tree = _build_bvh(vertices, self.faces)
        self._node_min, self._node_max, self._node_child, self._node_range, order = tree
        self.faces = np.ascontiguousarray(self.faces[order])
        self.face_normals = np.ascontiguousarray(self.face_normals[order])
        self.edge_normals = np.ascontiguousarray(self.edge_normals[order])

    def __call__(self, points: NDArray) -> FloatArray:
        """Returns the signed distance (N,) of points (N, 3), m; negative inside."""
        points = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3))
        out = np.empty(points.shape[0])
        if self.faces.shape[0] == 0:
            out[:] = np.inf
            return out
        _signed_distances(
            points,
            self.vertices,
            self.faces,
            self.face_normals,
            self.edge_normals,
            self.vertex_normals,
            self._node_min,
            self._node_max,
            self._node_child,
            self._node_range,
            out,
        )
        return out


def _edge_normals(faces: IntArray, face_normals: FloatArray) -> FloatArray:
    """Per face and edge (ab, bc, ca), the normalised sum of the normals of the edge's faces."""
    num = faces.shape[0]
    starts = faces
    ends = np.roll(faces, -1, axis=1)
    keys = np.sort(np.stack([starts, ends], axis=-1).reshape(-1, 2), axis=1)
    _, inverse = np.unique(keys, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    sums = np.zeros((inverse.max() + 1, 3))
    np.add.at(sums, inverse, np.repeat(face_normals, 3, axis=0))
    normals = sums[inverse]
    norms = np.linalg.norm(normals, axis=1, keepdims=True)
    own = np.repeat(face_normals, 3, axis=0)
    normals = np.where(norms > 1e-12, normals / np.maximum(norms, 1e-300), own)
    return np.ascontiguousarray(normals.reshape(num, 3, 3))


def _vertex_normals(vertices: FloatArray, faces: IntArray, face_normals: FloatArray) -> FloatArray:
    """Angle-weighted vertex pseudo-normals (V, 3)."""
    normals = np.zeros_like(vertices)
    for k in range(3):
        p = vertices[faces[:, k]]
        e1 = vertices[faces[:, (k + 1) % 3]] - p
        e2 = vertices[faces[:, (k + 2) % 3]] - p
        cosine = np.einsum("ij,ij->i", e1, e2) / (
            np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1)
        )
        angle = np.arccos(np.clip(cosine, -1.0, 1.0))
        np.add.at(normals, faces[:, k], angle[:, None] * face_normals)
    norms = np.linalg.norm(normals, axis=1, keepdims=True)
    return np.ascontiguousarray(normals / np.maximum(norms, 1e-300))


def _build_bvh(
    vertices: FloatArray, faces: IntArray
) -> tuple[FloatArray, FloatArray, IntArray, IntArray, IntArray]:
    """Builds an axis-aligned bounding-box tree by median splits along the widest axis.

    Returns per node its box (min, max), children (−1 for leaves) and face range, and the face
    order the ranges refer to.
    """
    tri = vertices[faces]
    tri_min, tri_max = tri.min(axis=1), tri.max(axis=1)
    centroid = tri.mean(axis=1)
    order = np.arange(faces.shape[0])
    node_min, node_max, child, ranges = [], [], [], []
    stack = [(0, faces.shape[0], -1, 0)]
    while stack:
        start, stop, parent, side = stack.pop()
        node = len(node_min)
        if parent >= 0:
            child[parent][side] = node
        idx = order[start:stop]
        node_min.append(tri_min[idx].min(axis=0))
        node_max.append(tri_max[idx].max(axis=0))
        child.append([-1, -1])
        ranges.append((start, stop))
        if stop - start <= _LEAF_SIZE:
            continue
        spread = centroid[idx].max(axis=0) - centroid[idx].min(axis=0)
        axis = int(np.argmax(spread))
        sorted_idx = idx[np.argsort(centroid[idx, axis], kind="stable")]
        order[start:stop] = sorted_idx
        mid = (start + stop) // 2
        stack.append((mid, stop, node, 1))
        stack.append((start, mid, node, 0))
    return (
        np.ascontiguousarray(node_min),
        np.ascontiguousarray(node_max),
        np.asarray(child, dtype=np.int64),
        np.asarray(ranges, dtype=np.int64),
        order,
    )


@numba.njit(cache=True)
def _closest_on_triangle(
    px: float, py: float, pz: float, a: FloatArray, b: FloatArray, c: FloatArray
) -> tuple[float, float, float, int]:
    """Closest point on triangle abc (Ericson, Real-Time Collision Detection 5.1.5) and its
    feature: 0 face, 1/2/3 vertex a/b/c, 4/5/6 edge ab/bc/ca."""
    abx, aby, abz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    acx, acy, acz = c[0] - a[0], c[1] - a[1], c[2] - a[2]
    apx, apy, apz = px - a[0], py - a[1], pz - a[2]
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return a[0], a[1], a[2], 1
    bpx, bpy, bpz = px - b[0], py - b[1], pz - b[2]
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return b[0], b[1], b[2], 2
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return a[0] + v * abx, a[1] + v * aby, a[2] + v * abz, 4
    cpx, cpy, cpz = px - c[0], py - c[1], pz - c[2]
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return c[0], c[1], c[2], 3
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return a[0] + w * acx, a[1] + w * acy, a[2] + w * acz, 6
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return (
            b[0] + w * (c[0] - b[0]),
            b[1] + w * (c[1] - b[1]),
            b[2] + w * (c[2] - b[2]),
            5,
        )
    denom = 1.0 / (va + vb + vc)
    v = vb * denom
    w = vc * denom
    return a[0] + abx * v + acx * w, a[1] + aby * v + acy * w, a[2] + abz * v + acz * w, 0


@numba.njit(cache=True)
def _signed_distances(
    points: FloatArray,
    vertices: FloatArray,
    faces: IntArray,
    face_normals: FloatArray,
    edge_normals: FloatArray,
    vertex_normals: FloatArray,
    node_min: FloatArray,
    node_max: FloatArray,
    node_child: IntArray,
    node_range: IntArray,
    out: FloatArray,
) -> None:
    stack = np.empty(_STACK_SIZE, dtype=np.int64)
    for n in range(points.shape[0]):
        px, py, pz = points[n, 0], points[n, 1], points[n, 2]
        best = math.inf
        best_face = 0
        best_feature = 0
        bx = by = bz = 0.0
        top = 0
        stack[0] = 0
        top = 1
        while top > 0:
            top -= 1
            node = stack[top]
            dist2 = 0.0
            for j, value in enumerate((px, py, pz)):
                if value < node_min[node, j]:
                    dist2 += (node_min[node, j] - value) ** 2
                elif value > node_max[node, j]:
                    dist2 += (value - node_max[node, j]) ** 2
            if dist2 >= best:
                continue
            left, right = node_child[node, 0], node_child[node, 1]
            if left < 0:
                for f in range(node_range[node, 0], node_range[node, 1]):
                    qx, qy, qz, feature = _closest_on_triangle(
                        px,
                        py,
                        pz,
                        vertices[faces[f, 0]],
                        vertices[faces[f, 1]],
                        vertices[faces[f, 2]],
                    )
                    d2 = (px - qx) ** 2 + (py - qy) ** 2 + (pz - qz) ** 2
                    if d2 < best:
                        best, best_face, best_feature = d2, f, feature
                        bx, by, bz = qx, qy, qz
                continue
            if top + 2 > _STACK_SIZE:
                continue
            # Visit the nearer child first (pushed last).
            cl = 0.0
            cr = 0.0
            for j, value in enumerate((px, py, pz)):
                cl += (value - 0.5 * (node_min[left, j] + node_max[left, j])) ** 2
                cr += (value - 0.5 * (node_min[right, j] + node_max[right, j])) ** 2
            if cl < cr:
                stack[top] = right
                stack[top + 1] = left
            else:
                stack[top] = left
                stack[top + 1] = right
            top += 2
        if best_feature == 0:
            nx = face_normals[best_face, 0]
            ny = face_normals[best_face, 1]
            nz = face_normals[best_face, 2]
        elif best_feature <= 3:
            v = faces[best_face, best_feature - 1]
            nx, ny, nz = vertex_normals[v, 0], vertex_normals[v, 1], vertex_normals[v, 2]
        else:
            e = best_feature - 4
            nx = edge_normals[best_face, e, 0]
            ny = edge_normals[best_face, e, 1]
            nz = edge_normals[best_face, e, 2]
        side = (px - bx) * nx + (py - by) * ny + (pz - bz) * nz
        distance = math.sqrt(best)
        out[n] = -distance if side < 0.0 else distance


_SDF_CACHE: dict[int, tuple[weakref.ref, MeshSDF]] = {}


def object_sdf(asset: ObjectAsset) -> MeshSDF:
    """Returns the signed distance to an object's visual mesh (body frame), built once per
    asset object."""
    cached = _SDF_CACHE.get(id(asset))
    if cached is not None and cached[0]() is asset:
        return cached[1]
    sdf = MeshSDF(asset.visual_vertices, asset.visual_faces)
    key = id(asset)
    _SDF_CACHE[key] = (weakref.ref(asset, lambda _: _SDF_CACHE.pop(key, None)), sdf)
    return sdf


def hand_surface_points(contacts: Contacts) -> FloatArray:
    """Returns the hand surface's deepest point of each contact (K, 3), m, world:
    ``pos − dist/2 · n``, which lies |dist| deep in the object's collision proxy."""
    return contacts.pos_w - 0.5 * contacts.dist[:, None] * contacts.normal_w


def penetration_depths(scene: Scene, contacts: Contacts) -> FloatArray:
    """Returns how deep each contact's hand point lies inside the visual mesh (K,), m, ≥ 0.

    Args:
        scene: The scene the contacts were read from (its object pose is used).
        contacts: Hand–object contacts.
    """
    if contacts.count == 0:
        return np.zeros(0)
    body = scene.index.object_body
    rot = scene.data.xmat[body].reshape(3, 3)
    points_b = (hand_surface_points(contacts) - scene.data.xpos[body]) @ rot
    return np.maximum(-object_sdf(scene.object)(points_b), 0.0)
