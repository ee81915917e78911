"""The data of the surface-contact dual, assembled by numba, and the primal solution read back.

`assemble` writes G = [F; √w_τ T] (6 × 4P), the lower bounds −c of the dual's constraints
Gᵀy ≥ −c (4P,) and the wrench w = [f*; √w_τ τ*] (6,) into caller-owned buffers; it is compiled so
that a solver can call it in the same compiled call as the solve (see `hoic.physics.qp` for the
dual and `hoic.physics.dual_active_set` for the fused call). `primal_solution` turns a dual
solution (y and the constraint multipliers) into edge forces, point forces, the objective and the
residual wrench, for every backend.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

from hoic.physics.contacts import Contacts
from hoic.physics.surface_contact import (
    NUM_EDGES,
    PhysicsModel,
    RelativeVelocity,
    SurfaceContactConfig,
    TargetWrench,
)

FloatArray = NDArray[np.float64]

DEFAULT_CONFIG = SurfaceContactConfig()

PARAM_NAMES = (
    "friction",
    "offset",
    "points_per_contact",
    "sqrt_torque_weight",
    "rel_weight",
    "tangential",
    "grounded",
)
"""The packed contact model (`pack_params`): μ, the offset (m), the points per contact, √w_τ,
the E_rel weight, 1 for the tangential relative velocity (0: the full one), and 1 when each
contact's normal total is held at its simulated normal force (the grounded solver)."""
# each parameter's slot, by its name
FRICTION = PARAM_NAMES.index("friction")
OFFSET = PARAM_NAMES.index("offset")
POINTS_PER_CONTACT = PARAM_NAMES.index("points_per_contact")
SQRT_TORQUE_WEIGHT = PARAM_NAMES.index("sqrt_torque_weight")
REL_WEIGHT = PARAM_NAMES.index("rel_weight")
TANGENTIAL = PARAM_NAMES.index("tangential")
GROUNDED = PARAM_NAMES.index("grounded")
"""The contact model used when none is given."""


@numba.njit(cache=True)
def assemble(
    pos: FloatArray,
    normal: FloatArray,
    tangent1: FloatArray,
    tangent2: FloatArray,
    v_rel: FloatArray,
    omega_rel: FloatArray,
    has_omega: bool,
    force: FloatArray,
    torque: FloatArray,
    com: FloatArray,
    params: FloatArray,
    columns: FloatArray,
    lower: FloatArray,
    points: FloatArray,
    wrench: FloatArray,
) -> int:
    """Writes G (6, 4P) into `columns`, −c into `lower`, the points into `points` and
    w = [f*; √w_τ τ*] into `wrench`; returns 4P, or −1 when an input is not finite.

    `params` holds μ, the offset (m), points per contact, √w_τ, the E_rel weight, and 1 for the
    tangential relative velocity (0 for the full one).
    """
    mu, offset, per_contact = params[FRICTION], params[OFFSET], int(params[POINTS_PER_CONTACT])
    torque_scale, rel_weight = params[SQRT_TORQUE_WEIGHT], params[REL_WEIGHT]
    tangential = params[TANGENTIAL] > 0.5
    for j in range(3):
        if not (math.isfinite(force[j]) and math.isfinite(torque[j]) and math.isfinite(com[j])):
            return -1
        wrench[j] = force[j]
        wrench[3 + j] = torque_scale * torque[j]
    inv = 1.0 / math.sqrt(1.0 + mu * mu)
    edge_t = np.empty((NUM_EDGES, 3))
    proj = np.empty(NUM_EDGES)
    row = 0
    for i in range(pos.shape[0]):
        for j in range(3):
            if not (
                math.isfinite(pos[i, j])
                and math.isfinite(normal[i, j])
                and math.isfinite(tangent1[i, j])
                and math.isfinite(tangent2[i, j])
                and math.isfinite(v_rel[i, j])
                and math.isfinite(omega_rel[i, j])
            ):
                return -1
        for j in range(3):
            edge_t[0, j] = tangent1[i, j]
            edge_t[1, j] = -tangent1[i, j]
            edge_t[2, j] = tangent2[i, j]
            edge_t[3, j] = -tangent2[i, j]
        nx, ny, nz = normal[i, 0], normal[i, 1], normal[i, 2]
        if has_omega:
            wx, wy, wz = omega_rel[i, 0], omega_rel[i, 1], omega_rel[i, 2]
        else:
            wx = wy = wz = 0.0
        for e in range(per_contact):
            # Offset of the point from the contact: 0, +t1, −t1, +t2, −t2 (times `offset`).
            if e == 0:
                dx = dy = dz = 0.0
            else:
                s = offset if e % 2 == 1 else -offset
                k = 0 if e <= 2 else 2
                dx, dy, dz = s * edge_t[k, 0], s * edge_t[k, 1], s * edge_t[k, 2]
            px, py, pz = pos[i, 0] + dx, pos[i, 1] + dy, pos[i, 2] + dz
            point = i * per_contact + e
            points[point, 0] = px
            points[point, 1] = py
            points[point, 2] = pz
            rx, ry, rz = px - com[0], py - com[1], pz - com[2]
            # Relative velocity at the point: v + ω × d.
            vx = v_rel[i, 0] + wy * dz - wz * dy
            vy = v_rel[i, 1] + wz * dx - wx * dz
            vz = v_rel[i, 2] + wx * dy - wy * dx
            if tangential:
                vn = vx * nx + vy * ny + vz * nz
                vx, vy, vz = vx - vn * nx, vy - vn * ny, vz - vn * nz
            beta = 0.0
            for k in range(NUM_EDGES):
                xx = (nx + mu * edge_t[k, 0]) * inv
                xy = (ny + mu * edge_t[k, 1]) * inv
                xz = (nz + mu * edge_t[k, 2]) * inv
                r = row + k
                columns[0, r] = xx
                columns[1, r] = xy
                columns[2, r] = xz
                columns[3, r] = torque_scale * (ry * xz - rz * xy)
                columns[4, r] = torque_scale * (rz * xx - rx * xz)
                columns[5, r] = torque_scale * (rx * xy - ry * xx)
                proj[k] = xx * vx + xy * vy + xz * vz
                beta = max(beta, abs(proj[k]))
            for k in range(NUM_EDGES):
                lower[row + k] = -rel_weight * (beta + proj[k])
            row += NUM_EDGES
    return row


def pack_params(config: SurfaceContactConfig) -> FloatArray:
    """Returns the `params` vector (`PARAM_NAMES`) that `assemble` and the grounded solver read.

    Args:
        config: The contact model.
    """
    values = {
        "friction": config.friction,
        "offset": config.offset,
        "points_per_contact": float(config.points_per_contact),
        "sqrt_torque_weight": math.sqrt(config.torque_weight),
        "rel_weight": config.rel_weight,
        "tangential": 1.0 if config.rel_velocity is RelativeVelocity.TANGENTIAL else 0.0,
        "grounded": 1.0 if config.bound is PhysicsModel.GROUNDED else 0.0,
    }
    return np.array([values[name] for name in PARAM_NAMES])


@numba.njit(cache=True)
def primal_solution(
    columns: FloatArray,
    lower: FloatArray,
    multipliers: FloatArray,
    num: int,
    y: FloatArray,
    scale: float,
) -> tuple[FloatArray, FloatArray, float, FloatArray]:
    """Returns λ (P, 4), the force per point (P, 3), the objective and the residual (6,).

    Args:
        columns: G (6, ≥ 4P) as `assemble` wrote it.
        lower: −c (≥ 4P,) as `assemble` wrote it.
        multipliers: λ, the dual's constraint multipliers (≥ 4P,), N.
        num: 4P, the number of edges.
        y: The dual solution (6,).
        scale: √w_τ, which divides the torque rows of the residual.
    """
    points = num // NUM_EDGES
    lam = np.empty((points, NUM_EDGES))
    forces = np.zeros((points, 3))
    objective = 0.0
    for r in range(num):
        value = multipliers[r]
        p, k = r // NUM_EDGES, r % NUM_EDGES
        lam[p, k] = value
        for j in range(3):
            forces[p, j] += value * columns[j, r]
        objective -= lower[r] * value
    residual = np.empty(6)
    for j in range(6):
        objective += 0.25 * y[j] * y[j]
        residual[j] = -0.5 * y[j] if j < 3 else -0.5 * y[j] / scale
    return lam, forces, objective, residual


def assemble_problem(
    contacts: Contacts, target: TargetWrench, config: SurfaceContactConfig | None = None
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Returns the primal problem's data (G, c, w) with G (6, 4P), c (4P,) and w (6,).

    The primal is ``min_{λ ≥ 0} ‖G λ − w‖² + cᵀ λ``; rows 3–5 of G and w carry the torque times
    √w_τ. For references and tests; a non-finite input gives NaN data.
    """
    config = config or DEFAULT_CONFIG
    rows = contacts.count * config.points_per_contact * NUM_EDGES
    columns = np.zeros((6, rows))
    lower = np.zeros(rows)
    wrench = np.zeros(6)
    omega = contacts.omega_rel_w
    num = assemble(
        contacts.pos_w,
        contacts.normal_w,
        contacts.tangent1_w,
        contacts.tangent2_w,
        contacts.v_rel_w,
        contacts.v_rel_w if omega is None else omega,
        omega is not None,
        np.asarray(target.force_w, dtype=np.float64),
        np.asarray(target.torque_w, dtype=np.float64),
        np.asarray(target.com_w, dtype=np.float64),
        pack_params(config),
        columns,
        lower,
        np.zeros((rows // NUM_EDGES, 3)),
        wrench,
    )
    if num < 0:
        columns[:], lower[:], wrench[:] = np.nan, np.nan, np.nan
    return columns, -lower, wrench
