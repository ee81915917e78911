"""Hand–object contacts read from MuJoCo's contact list.

Every contact is oriented from the hand into the object, whichever of MuJoCo's two geoms the hand
is: MuJoCo's `contact.frame[:3]` points from `geom[0]` to `geom[1]`, so contacts whose hand geom is
`geom[1]` get their normal (and, to keep the frame right-handed, their second tangent) flipped.

Velocities come from `data.cvel` (6-D body velocities, rotation then translation, world axes,
about the subtree centre of mass of the body's kinematic root; MuJoCo's `mj_comVel`), so contacts
and velocities always belong to the same positions: after `mj_forward` both describe the current
state, after `mj_step` both describe the state before the last integration.
"""

from __future__ import annotations

import enum
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from hoic.scene.build import Scene

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

HAND_ROLE = 1
OBJECT_ROLE = 2


@dataclass(frozen=True)
class Contacts:
    """K hand–object contacts, all arrays in the world frame.

    Attributes:
        pos_w: Contact points (K, 3), MuJoCo's midpoint between the two surfaces, m.
        normal_w: Unit normals (K, 3), pointing from the hand geom into the object.
        tangent1_w: First unit tangent (K, 3).
        tangent2_w: Second unit tangent (K, 3); (normal, tangent1, tangent2) is right-handed.
        dist: Signed distance between the surfaces (K,), m; negative means penetration.
        hand_geom: Geom id of the hand side (K,).
        object_geom: Geom id of the object side (K,).
        v_rel_w: Velocity of the object's material point minus that of the hand's at `pos_w`
            (K, 3), m/s; zeros when read with ``velocity=False``.
        omega_rel_w: Angular velocity of the object minus that of the hand body (K, 3), rad/s,
            or None when unknown (read as zeros). With it, the relative velocity at a point
            p near a contact is ``v_rel_w + omega_rel_w × (p − pos_w)``.
    """

    pos_w: FloatArray
    normal_w: FloatArray
    tangent1_w: FloatArray
    tangent2_w: FloatArray
    dist: FloatArray
    hand_geom: IntArray
    object_geom: IntArray
    v_rel_w: FloatArray
    omega_rel_w: FloatArray | None = None

    @property
    def count(self) -> int:
        """Number of contacts K."""
        return int(self.dist.shape[0])

    @classmethod
    def empty(cls) -> Contacts:
        """Returns a set of zero contacts."""
        vec = np.zeros((0, 3))
        ids = np.zeros(0, dtype=np.int64)
        return cls(vec, vec, vec, vec, np.zeros(0), ids, ids, vec, vec)


def geom_roles(scene: Scene) -> IntArray:
    """Returns, per geom of the scene's model, `HAND_ROLE`, `OBJECT_ROLE` or 0 (ngeom,)."""
    roles = np.zeros(scene.model.ngeom, dtype=np.int64)
    roles[scene.index.hand_geoms] = HAND_ROLE
    roles[scene.index.object_geoms] = OBJECT_ROLE
    return roles


def point_velocities(scene: Scene, bodies: IntArray, points_w: FloatArray) -> FloatArray:
    """Returns the world velocity (K, 3) of material points of bodies, m/s.

    Args:
        scene: A scene whose `data.cvel` is current (after `mj_forward` or `mj_step`).
        bodies: Body id per point (K,).
        points_w: Points in the world frame (K, 3), m.
    """
    model, data = scene.model, scene.data
    cvel = data.cvel[bodies]
    origin = data.subtree_com[model.body_rootid[bodies]]
    return cvel[:, 3:] + cross(cvel[:, :3], points_w - origin)


def cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """Row-wise cross product of (K, 3) arrays (`np.cross` costs ~15 µs per call)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def hand_object_contacts(
    scene: Scene, *, velocity: bool = True, roles: IntArray | None = None
) -> Contacts:
    """Returns the current hand–object contacts of a scene.

    Contacts between the hand and anything else (the table, itself) and between the object and
    the table are left out.

    Args:
        scene: A scene after `mj_forward` or `mj_step`.
        velocity: Whether to compute `v_rel_w` (zeros otherwise).
        roles: The output of `geom_roles(scene)`, to skip recomputing it in a loop.

    Returns:
        The contacts, in MuJoCo's contact order.
    """
    data = scene.data
    ncon = int(data.ncon)
    if ncon == 0:
        return Contacts.empty()
    roles = geom_roles(scene) if roles is None else roles
    contact = data.contact
    geoms = np.asarray(contact.geom[:ncon], dtype=np.int64).reshape(ncon, 2)
    role = roles[geoms]
    hand_first = (role[:, 0] == HAND_ROLE) & (role[:, 1] == OBJECT_ROLE)
    hand_second = (role[:, 1] == HAND_ROLE) & (role[:, 0] == OBJECT_ROLE)
    keep = np.flatnonzero(hand_first | hand_second)
    if keep.size == 0:
        return Contacts.empty()
    frame = np.asarray(contact.frame[:ncon]).reshape(ncon, 9)[keep]
    sign = np.where(hand_first[keep], 1.0, -1.0)[:, None]
    pos = np.array(np.asarray(contact.pos[:ncon]).reshape(ncon, 3)[keep])
    hand_geom = np.where(hand_first[keep], geoms[keep, 0], geoms[keep, 1])
    object_geom = np.where(hand_first[keep], geoms[keep, 1], geoms[keep, 0])
    if velocity:
        body = scene.model.geom_bodyid
        object_body, hand_body = body[object_geom], body[hand_geom]
        v_rel = point_velocities(scene, object_body, pos) - point_velocities(scene, hand_body, pos)
        omega_rel = data.cvel[object_body, :3] - data.cvel[hand_body, :3]
    else:
        v_rel = np.zeros_like(pos)
        omega_rel = np.zeros_like(pos)
    return Contacts(
        pos_w=pos,
        normal_w=frame[:, 0:3] * sign,
        tangent1_w=np.array(frame[:, 3:6]),
        tangent2_w=frame[:, 6:9] * sign,
        dist=np.array(np.asarray(contact.dist[:ncon])[keep]),
        hand_geom=hand_geom,
        object_geom=object_geom,
        v_rel_w=v_rel,
        omega_rel_w=omega_rel,
    )


def concatenate_contacts(parts: Sequence[Contacts]) -> Contacts:
    """Returns all contacts of several sets in one (e.g. the substeps of a policy step)."""
    parts = [p for p in parts if p.count]
    if not parts:
        return Contacts.empty()
    return Contacts(
        pos_w=np.concatenate([p.pos_w for p in parts]),
        normal_w=np.concatenate([p.normal_w for p in parts]),
        tangent1_w=np.concatenate([p.tangent1_w for p in parts]),
        tangent2_w=np.concatenate([p.tangent2_w for p in parts]),
        dist=np.concatenate([p.dist for p in parts]),
        hand_geom=np.concatenate([p.hand_geom for p in parts]),
        object_geom=np.concatenate([p.object_geom for p in parts]),
        v_rel_w=np.concatenate([p.v_rel_w for p in parts]),
        omega_rel_w=np.concatenate([_omega(p) for p in parts]),
    )


def _omega(contacts: Contacts) -> FloatArray:
    if contacts.omega_rel_w is None:
        return np.zeros_like(contacts.v_rel_w)
    return contacts.omega_rel_w


class Aggregation(enum.Enum):
    """How the contacts of a policy step's substeps become one set.

    Attributes:
        LAST: The contacts of the last substep only.
        ALL: Every substep's contacts together (about substeps × more).
        MEAN_PER_GEOM: One contact per hand geom, averaged over its contacts in all substeps
            (the authors' choice): mean position, distance and velocities, normalised mean
            normal, tangents rebuilt from it.
    """

    LAST = "last"
    ALL = "all"
    MEAN_PER_GEOM = "mean_per_geom"


def tangent_frame(normal: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Returns unit tangents (K, 3) each completing unit normals (K, 3) to a right-handed frame.

    tangent1 is the normal crossed with whichever world axis is least aligned with it.
    """
    axis = np.zeros_like(normal)
    axis[np.arange(normal.shape[0]), np.argmin(np.abs(normal), axis=1)] = 1.0
    tangent1 = cross(normal, axis)
    tangent1 /= np.linalg.norm(tangent1, axis=1, keepdims=True)
    return tangent1, cross(normal, tangent1)


def aggregate_contacts(parts: Sequence[Contacts], mode: Aggregation) -> Contacts:
    """Returns one set of contacts for several substeps (see `Aggregation`).

    Args:
        parts: The contacts of each substep, in time order.
        mode: How to combine them.
    """
    if mode is Aggregation.LAST:
        return parts[-1] if parts else Contacts.empty()
    every = concatenate_contacts(parts)
    if mode is Aggregation.ALL or every.count == 0:
        return every
    geoms, group = np.unique(every.hand_geom, return_inverse=True)
    counts = np.bincount(group).astype(np.float64)[:, None]

    def mean(values: FloatArray) -> FloatArray:
        out = np.zeros((geoms.size, values.shape[1]))
        np.add.at(out, group, values)
        return out / counts

    normal = mean(every.normal_w)
    length = np.linalg.norm(normal, axis=1, keepdims=True)
    # Opposite normals on one geom (a finger pinching a thin part) average to nothing: keep
    # the first one's direction then.
    first = np.array([np.flatnonzero(group == g)[0] for g in range(geoms.size)])
    normal = np.where(length > 1e-9, normal / np.maximum(length, 1e-300), every.normal_w[first])
    tangent1, tangent2 = tangent_frame(normal)
    return Contacts(
        pos_w=mean(every.pos_w),
        normal_w=normal,
        tangent1_w=tangent1,
        tangent2_w=tangent2,
        dist=mean(every.dist[:, None])[:, 0],
        hand_geom=geoms.astype(np.int64),
        object_geom=every.object_geom[first],
        v_rel_w=mean(every.v_rel_w),
        omega_rel_w=mean(_omega(every)),
    )
