"""Procedural, watertight stand-ins for the built-in objects.

Every mesh is in metres, has its bounding-box centre at the origin and its long axis along z, like
the authors' objects. The shapes are analytic (no scanned data), deterministic and small: a few
thousand triangles at most.
"""

from __future__ import annotations

import numpy as np
import trimesh

BOX_SIZE: tuple[float, float, float] = (0.033, 0.053, 0.098)
"""Default box size along x, y, z (m): the authors' collision box."""

BOTTLE_DIAMETER = 0.065
"""Diameter of the bottle's body (m)."""
BOTTLE_HEIGHT = 0.131
"""Height of the bottle (m)."""
BANANA_EXTENTS: tuple[float, float, float] = (0.040, 0.073, 0.191)
"""Bounding-box size of the banana along x, y, z (m)."""


def box_mesh(size: tuple[float, float, float] = BOX_SIZE) -> trimesh.Trimesh:
    """Builds a box centred at the origin.

    Args:
        size: Edge lengths along x, y, z (m).

    Returns:
        A watertight mesh of 8 vertices and 12 triangles.
    """
    return trimesh.creation.box(extents=np.asarray(size, dtype=np.float64))


def _bottle_profile() -> np.ndarray:
    """Returns the bottle's half profile as (radius, height) points (m), from the bottom centre
    outwards, up the wall and back to the axis at the top; shape (P, 2)."""
    radius = BOTTLE_DIAMETER / 2
    fillet = 0.006  # rounded bottom edge
    shoulder_start, shoulder_end = 0.085, 0.112  # heights (m)
    neck_radius, lip_radius, lip_start = 0.013, 0.0145, 0.125

    points = [(0.0, 0.0)]
    phi = np.linspace(0.0, np.pi / 2, 7)
    points += [(radius - fillet + fillet * np.sin(a), fillet - fillet * np.cos(a)) for a in phi]
    # Shoulder: a cosine blend from the wall to the neck, vertical tangents at both ends.
    t = np.linspace(0.0, 1.0, 13)
    points += [
        (
            neck_radius + (radius - neck_radius) * (1 + np.cos(np.pi * s)) / 2,
            shoulder_start + (shoulder_end - shoulder_start) * s,
        )
        for s in t
    ]
    points += [
        (neck_radius, lip_start),
        (lip_radius, lip_start),
        (lip_radius, BOTTLE_HEIGHT),
        (0.0, BOTTLE_HEIGHT),
    ]
    return np.asarray(points, dtype=np.float64)


def bottle_mesh(sections: int = 48) -> trimesh.Trimesh:
    """Builds a bottle: a body with a rounded bottom edge, a shoulder, a neck and a lip.

    About 65 mm in diameter and 131 mm tall; a closed surface of revolution about z.

    Args:
        sections: Number of sections around the axis; a multiple of 4 keeps the x and y extents
            equal to the diameter.

    Returns:
        A watertight mesh centred on its bounding box.
    """
    mesh = trimesh.creation.revolve(_bottle_profile(), sections=sections)
    mesh.merge_vertices()
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.remove_unreferenced_vertices()
    return _centred(mesh)


def banana_mesh(rings: int = 48, ring_points: int = 24) -> trimesh.Trimesh:
    """Builds a banana: a tapering tube swept along a circular arc in the y–z plane.

    The cross-section is an ellipse that is slightly wider along x than in the bending plane; both
    ends are closed by a fan around a tip vertex. The result is scaled per axis so that its
    bounding box is `BANANA_EXTENTS` (40 × 73 × 191 mm).

    Args:
        rings: Number of cross-sections along the arc.
        ring_points: Number of vertices per cross-section.

    Returns:
        A watertight mesh centred on its bounding box, concave side towards +y.
    """
    arc_radius, arc_angle = 0.11, np.deg2rad(110.0)
    max_radius, ellipticity = 0.02, 0.9  # in-plane semi-axis = ellipticity × x semi-axis

    u = np.linspace(0.0, 1.0, rings)
    theta = (u - 0.5) * arc_angle
    # Radius along the arc: thick in the middle, thinner towards the ends, never zero.
    radius = max_radius * (0.3 + 0.7 * np.sin(np.pi * u) ** 0.6)

    # Centre line on a circle about (y, z) = (arc_radius, 0); the radial direction points
    # away from that centre, the tangent along increasing theta.
    radial = np.stack([np.zeros_like(theta), -np.cos(theta), np.sin(theta)], axis=1)
    tangent = np.stack([np.zeros_like(theta), np.sin(theta), np.cos(theta)], axis=1)
    centre = np.array([0.0, arc_radius, 0.0]) + arc_radius * radial
    binormal = np.array([1.0, 0.0, 0.0])

    phi = np.linspace(0.0, 2 * np.pi, ring_points, endpoint=False)
    cos_phi, sin_phi = np.cos(phi), np.sin(phi)
    ring_vertices = (
        centre[:, None, :]
        + (radius[:, None] * cos_phi[None, :])[..., None] * binormal
        + (ellipticity * radius[:, None] * sin_phi[None, :])[..., None] * radial[:, None, :]
    )
    tips = np.stack(
        [
            centre[0] - 0.6 * radius[0] * tangent[0],
            centre[-1] + 0.6 * radius[-1] * tangent[-1],
        ]
    )
    vertices = np.concatenate([ring_vertices.reshape(-1, 3), tips])

    # binormal × radial = −tangent: the rings turn clockwise about the tangent, so (a, d, b)
    # below faces outwards.
    ring = np.arange(ring_points)
    nxt = (ring + 1) % ring_points
    starts = np.arange(rings - 1)[:, None] * ring_points
    a, b = starts + ring, starts + nxt
    c, d = a + ring_points, b + ring_points
    side = np.concatenate(
        [np.stack([a, d, b], axis=-1).reshape(-1, 3), np.stack([a, c, d], axis=-1).reshape(-1, 3)]
    )
    first_tip, last_tip = rings * ring_points, rings * ring_points + 1
    last = (rings - 1) * ring_points
    start_cap = np.stack([np.full(ring_points, first_tip), ring, nxt], axis=1)
    end_cap = np.stack([np.full(ring_points, last_tip), last + nxt, last + ring], axis=1)
    faces = np.concatenate([side, start_cap, end_cap])

    mesh = trimesh.Trimesh(vertices, faces, process=False)
    mesh = _centred(mesh)
    mesh.apply_scale(np.asarray(BANANA_EXTENTS) / mesh.extents)
    return _centred(mesh)


def _centred(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Translates a mesh in place so that its bounding-box centre is the origin; returns it."""
    mesh.apply_translation(-mesh.bounds.mean(axis=0))
    return mesh
