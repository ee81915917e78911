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

import numba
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
        normal_force: The simulator's normal force at each contact (K,), N, ≥ 0 (the normal
            component of MuJoCo's `mj_contactForce`), or None when not read. The grounded
            physics model (`PhysicsModel.GROUNDED`) needs it.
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
    normal_force: FloatArray | None = None

    @property
    def count(self) -> int:
        """Number of contacts K."""
        return int(self.dist.shape[0])

    @classmethod
    def empty(cls) -> Contacts:
        """Returns a set of zero contacts (with an empty `normal_force`)."""
        vec = np.zeros((0, 3))
        ids = np.zeros(0, dtype=np.int64)
        return cls(vec, vec, vec, vec, np.zeros(0), ids, ids, vec, vec, np.zeros(0))


def geom_roles(scene: Scene) -> IntArray:
    """Returns, per geom of the scene's model, `HAND_ROLE`, `OBJECT_ROLE` or 0 (ngeom,)."""
    roles = np.zeros(scene.model.ngeom, dtype=np.int64)
    roles[scene.index.hand_geoms] = HAND_ROLE
    roles[scene.index.object_geoms] = OBJECT_ROLE
    return roles


def cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """Row-wise cross product of (K, 3) arrays (`np.cross` costs ~15 µs per call)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


@numba.njit(cache=True, nogil=True)
def read_contacts(
    geom: IntArray,
    frame: FloatArray,
    pos: FloatArray,
    dist: FloatArray,
    roles: IntArray,
    geom_bodyid: IntArray,
    body_rootid: IntArray,
    cvel: FloatArray,
    subtree_com: FloatArray,
    velocity: bool,
):  # pragma: no cover
    """The hand–object rows of MuJoCo's contact arrays, oriented from the hand into the object.

    Args:
        geom, frame, pos, dist: ``data.contact``'s fields (ncon rows).
        roles: `geom_roles` (ngeom,).
        geom_bodyid, body_rootid: The model's arrays.
        cvel, subtree_com: ``data.cvel`` (nbody, 6) and ``data.subtree_com`` (nbody, 3).
        velocity: Whether to compute the relative velocities (zeros otherwise).

    Returns:
        The fields of `Contacts`, in its order: (pos, normal, tangent1, tangent2, dist,
        hand_geom, object_geom, v_rel, omega_rel), K rows each.
    """
    ncon = geom.shape[0]
    keep = np.empty(ncon, dtype=np.int64)
    sign = np.empty(ncon)
    k = 0
    for i in range(ncon):
        r0, r1 = roles[geom[i, 0]], roles[geom[i, 1]]
        if r0 == HAND_ROLE and r1 == OBJECT_ROLE:
            keep[k] = i
            sign[k] = 1.0
            k += 1
        elif r0 == OBJECT_ROLE and r1 == HAND_ROLE:
            keep[k] = i
            sign[k] = -1.0
            k += 1
    p = np.empty((k, 3))
    n = np.empty((k, 3))
    t1 = np.empty((k, 3))
    t2 = np.empty((k, 3))
    d = np.empty(k)
    hg = np.empty(k, dtype=np.int64)
    og = np.empty(k, dtype=np.int64)
    v = np.zeros((k, 3))
    w = np.zeros((k, 3))
    for j in range(k):
        i = keep[j]
        s = sign[j]
        if s > 0:
            hg[j], og[j] = geom[i, 0], geom[i, 1]
        else:
            hg[j], og[j] = geom[i, 1], geom[i, 0]
        d[j] = dist[i]
        for m in range(3):
            p[j, m] = pos[i, m]
            n[j, m] = s * frame[i, m]
            t1[j, m] = frame[i, 3 + m]
            t2[j, m] = s * frame[i, 6 + m]
        if not velocity:
            continue
        # cvel is (ω, v) about the subtree centre of mass of the body's kinematic root.
        bo, bh = geom_bodyid[og[j]], geom_bodyid[hg[j]]
        co, ch = subtree_com[body_rootid[bo]], subtree_com[body_rootid[bh]]
        vo, vh = cvel[bo], cvel[bh]
        ao = np.empty(3)
        ah = np.empty(3)
        for m in range(3):
            ao[m] = p[j, m] - co[m]
            ah[m] = p[j, m] - ch[m]
        v[j, 0] = (vo[3] + vo[1] * ao[2] - vo[2] * ao[1]) - (vh[3] + vh[1] * ah[2] - vh[2] * ah[1])
        v[j, 1] = (vo[4] + vo[2] * ao[0] - vo[0] * ao[2]) - (vh[4] + vh[2] * ah[0] - vh[0] * ah[2])
        v[j, 2] = (vo[5] + vo[0] * ao[1] - vo[1] * ao[0]) - (vh[5] + vh[0] * ah[1] - vh[1] * ah[0])
        for m in range(3):
            w[j, m] = vo[m] - vh[m]
    return p, n, t1, t2, d, hg, og, v, w


def hand_object_contacts(
    scene: Scene, *, velocity: bool = True, roles: IntArray | None = None
) -> Contacts:
    """Returns the current hand–object contacts of a scene.

    Contacts between the hand and anything else (the table, itself) and between the object and
    the table are left out. `Contacts.normal_force` is not read (None; empty without contacts).

    Args:
        scene: A scene after `mj_forward` or `mj_step`.
        velocity: Whether to compute `v_rel_w` and `omega_rel_w` (zeros otherwise).
        roles: The output of `geom_roles(scene)`, to skip recomputing it in a loop.

    Returns:
        The contacts, in MuJoCo's contact order.
    """
    model, data = scene.model, scene.data
    if data.ncon == 0:
        return Contacts.empty()
    roles = geom_roles(scene) if roles is None else roles
    contact = data.contact
    return Contacts(
        *read_contacts(
            contact.geom,
            contact.frame,
            contact.pos,
            contact.dist,
            roles,
            model.geom_bodyid,
            model.body_rootid,
            data.cvel,
            data.subtree_com,
            velocity,
        )
    )


def concatenate_contacts(parts: Sequence[Contacts]) -> Contacts:
    """Returns all contacts of several sets in one (e.g. the substeps of a policy step).

    `normal_force` is kept when every non-empty set has it, and None otherwise.
    """
    parts = [p for p in parts if p.count]
    if not parts:
        return Contacts.empty()
    forces = [p.normal_force for p in parts]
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
        normal_force=None if any(f is None for f in forces) else np.concatenate(forces),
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
            normal, tangents rebuilt from it; its normal force is the geom's total over its
            contacts, averaged over the substeps.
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
    force = None
    if every.normal_force is not None:
        force = np.bincount(group, every.normal_force, minlength=geoms.size) / len(parts)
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
        normal_force=force,
    )
