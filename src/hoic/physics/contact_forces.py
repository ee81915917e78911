"""The simulator's own contact forces on the object, read in a compiled loop.

MuJoCo's `mj_contactForce` gives one contact's force in its contact frame; calling it from
Python for every contact of every step would cost more than the rest of an env step.
`object_contact_forces` decodes the same constraint forces (`data.efc_force`) for all contacts
at once: with a pyramidal cone, the normal force is the sum of the contact's pyramid forces and
the j-th frictional force is μ_j times the difference of its two opposing pyramid forces; with an
elliptic cone the constraint forces already are the contact-frame components. Forces act on
`geom[1]` along `frame[:3]` (which points from `geom[0]` to `geom[1]`) and oppositely on
`geom[0]`.

After `mj_step` the contacts and constraint forces are those of the last substep; after
`mj_forward`, those of the current state.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

from hoic.physics.contacts import HAND_ROLE, OBJECT_ROLE

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

TOTAL_FORCE, TOTAL_TORQUE, OTHER_FORCE, OTHER_TORQUE = 0, 3, 6, 9
"""Offsets in the `totals` output of `object_contact_forces`: the force (N) and torque about the
centre of mass (N·m) of all contacts on the object, then of its contacts with anything but the
hand (the table), world frame."""
TOTALS_SIZE = 12


@numba.njit(cache=True, nogil=True)
def object_contact_forces(
    geom: IntArray,
    frame: FloatArray,
    pos: FloatArray,
    efc_address: IntArray,
    dim: IntArray,
    friction: FloatArray,
    efc_force: FloatArray,
    roles: IntArray,
    pyramidal: bool,
    com: FloatArray,
    hand_normal: FloatArray,
    totals: FloatArray,
) -> int:  # pragma: no cover
    """Reads the contact forces on the object.

    Args:
        geom, frame, pos, efc_address, dim, friction: ``data.contact``'s fields (ncon rows).
        efc_force: ``data.efc_force`` (nefc,).
        roles: `hoic.physics.contacts.geom_roles` (ngeom,).
        pyramidal: Whether the model's friction cone is pyramidal (else elliptic).
        com: The object's centre of mass (3,), m, world frame.
        hand_normal: Out: the normal force (N, ≥ 0) of each hand–object contact, in the order of
            `hoic.physics.contacts.read_contacts` (≥ ncon,).
        totals: Out (12,): see `TOTAL_FORCE` and the other offsets.

    Returns:
        The number of hand–object contacts written to `hand_normal`.
    """
    totals[:] = 0.0
    local = np.empty(6)
    k = 0
    for i in range(geom.shape[0]):
        r0, r1 = roles[geom[i, 0]], roles[geom[i, 1]]
        if r0 != OBJECT_ROLE and r1 != OBJECT_ROLE:
            continue
        is_hand = r0 == HAND_ROLE or r1 == HAND_ROLE
        local[:] = 0.0
        adr, n = efc_address[i], dim[i]
        if adr >= 0:  # excluded or inactive contacts (beyond the margin) carry no force
            if not pyramidal or n == 1:
                for j in range(n):
                    local[j] = efc_force[adr + j]
            else:
                for j in range(2 * (n - 1)):
                    local[0] += efc_force[adr + j]
                for j in range(n - 1):
                    local[j + 1] = (efc_force[adr + 2 * j] - efc_force[adr + 2 * j + 1]) * friction[
                        i, j
                    ]
        if is_hand:
            hand_normal[k] = local[0]
            k += 1
        sign = 1.0 if r1 == OBJECT_ROLE else -1.0
        f = np.zeros(3)
        t = np.zeros(3)
        for row in range(3):  # contact frame → world: rows of `frame` are the frame's axes
            for m in range(3):
                f[m] += sign * local[row] * frame[i, 3 * row + m]
                t[m] += sign * local[3 + row] * frame[i, 3 * row + m]
        arm = pos[i] - com
        t[0] += arm[1] * f[2] - arm[2] * f[1]
        t[1] += arm[2] * f[0] - arm[0] * f[2]
        t[2] += arm[0] * f[1] - arm[1] * f[0]
        for m in range(3):
            totals[TOTAL_FORCE + m] += f[m]
            totals[TOTAL_TORQUE + m] += t[m]
            if not is_hand:
                totals[OTHER_FORCE + m] += f[m]
                totals[OTHER_TORQUE + m] += t[m]
    return k
