"""The compiled solve of the surface-contact QPs that use the simulated normal forces.

With G, c and w of `hoic.physics.dual_problem.assemble` and U_i = N_i √(1 + μ²), N_i the
simulator's normal force at contact i:

    min_λ  ‖G λ − w‖² + cᵀ λ    s.t.   λ ≥ 0,   Σ_{e ∈ i} λ_e ≤ U_i   (`PhysicsModel.BOUNDED`)
                                                   Σ_{e ∈ i} λ_e = U_i   (`PhysicsModel.GROUNDED`)

where e runs over the 4 edges of each of contact i's points. A unit edge force has the normal
component 1/√(1 + μ²), so the constraint is on the normal components of contact i's edge
forces. The bounded problem is solved by `hoic.physics.bounded_active_set`; the grounded one is
first turned into a bounded one (`_hold_normal_totals`). `assemble_and_solve_grounded` fuses the
assembly and the solve in one compiled call that other compiled code can call.

Like the paper model, the residual ``w − G λ* = −y*/2`` is unique (the dual is strictly convex in
y), while λ* need not be.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

from hoic.physics.bounded_active_set import bounded_active_set, dual_point
from hoic.physics.dual_active_set import EXIT_OK
from hoic.physics.dual_problem import (
    FRICTION,
    GROUNDED,
    SQRT_TORQUE_WEIGHT,
    assemble,
    primal_solution,
)
from hoic.physics.surface_contact import NUM_EDGES

FloatArray = NDArray[np.float64]


@numba.njit(cache=True)
def assemble_and_solve_grounded(
    pos: FloatArray,
    normal: FloatArray,
    tangent1: FloatArray,
    tangent2: FloatArray,
    v_rel: FloatArray,
    omega_rel: FloatArray,
    has_omega: bool,
    normal_force: FloatArray,
    force: FloatArray,
    torque: FloatArray,
    com: FloatArray,
    params: FloatArray,
    columns: FloatArray,
    lower: FloatArray,
    points: FloatArray,
    wrench: FloatArray,
    multipliers: FloatArray,
    solve: bool,
) -> tuple[int, int, int, FloatArray, FloatArray, FloatArray, float, FloatArray]:
    """Assembles and (if `solve`) solves the grounded problem in one compiled call.

    The arguments are those of `hoic.physics.dual_active_set.assemble_and_solve` plus
    `normal_force`; the buffers are the same caller-owned ones (`columns` (6, ≥ 4P), `lower`,
    `multipliers` (≥ 4P,), `points` (≥ P, 3), `wrench` (6,)), with P = K · points per contact.
    The solver allocates its own scratch: two arrays of 4P numbers and one of 4P flags, and
    about 10K + 150 numbers.

    Args:
        normal_force: N_i, the simulator's normal force at each contact (K,), N; contacts with
            N_i ≤ 0 give nothing.

    Returns:
        (rows, exit code, iterations, y (6,), λ (P, 4), forces (P, 3), objective, residual (6,)),
        as `assemble_and_solve`: rows is 4P, −1 for a non-finite input (or a `normal_force`
        of another length than K), 0 for no contacts or when no contact has N_i > 0. With
        rows 0 the residual is the target wrench (torque unscaled); with −1, an exit code other
        than `EXIT_OK` or `solve` False, λ and the forces are empty and the residual zeros.
    """
    num = assemble(
        pos,
        normal,
        tangent1,
        tangent2,
        v_rel,
        omega_rel,
        has_omega,
        force,
        torque,
        com,
        params,
        columns,
        lower,
        points,
        wrench,
    )
    empty = np.zeros(6)
    contacts = pos.shape[0]
    if normal_force.shape[0] != contacts:
        num = -1
    capacity = np.zeros(contacts)
    scale = math.sqrt(1.0 + params[FRICTION] * params[FRICTION])
    pressing = False
    for i in range(contacts if num > 0 else 0):
        if not math.isfinite(normal_force[i]):
            num = -1
            break
        capacity[i] = max(normal_force[i], 0.0) * scale
        pressing = pressing or capacity[i] > 0.0
    if num > 0 and not pressing:
        num = 0
    if num == 0:
        residual = np.empty(6)
        for j in range(3):
            residual[j] = force[j]
            residual[3 + j] = torque[j]
        return 0, EXIT_OK, 0, empty, np.zeros((0, NUM_EDGES)), np.zeros((0, 3)), 0.0, residual
    if num < 0 or not solve:
        return num, EXIT_OK, 0, empty, np.zeros((0, NUM_EDGES)), np.zeros((0, 3)), 0.0, empty
    per_contact = num // contacts
    held = params.shape[0] > GROUNDED and params[GROUNDED] > 0.5
    if held:
        _hold_normal_totals(columns, lower, wrench, per_contact, capacity)
    y, iterations, code = bounded_active_set(
        columns, lower, num, per_contact, capacity, wrench, multipliers
    )
    if code != EXIT_OK:
        return num, code, iterations, y, np.zeros((0, NUM_EDGES)), np.zeros((0, 3)), 0.0, empty
    if held:  # back to the edge forces and data of the problem as posed
        _release_references(multipliers, per_contact, capacity)
        assemble(
            pos,
            normal,
            tangent1,
            tangent2,
            v_rel,
            omega_rel,
            has_omega,
            force,
            torque,
            com,
            params,
            columns,
            lower,
            points,
            wrench,
        )
        dual_point(columns, wrench, np.arange(num), num, multipliers, y)
    lam, forces, objective, residual = primal_solution(
        columns, lower, multipliers, num, y, params[SQRT_TORQUE_WEIGHT]
    )
    return num, code, iterations, y, lam, forces, objective, residual


@numba.njit(cache=True)
def _hold_normal_totals(
    columns: FloatArray,
    lower: FloatArray,
    wrench: FloatArray,
    per_contact: int,
    capacity: FloatArray,
) -> None:
    """Turns ``Σ_{e ∈ i} λ_e = U_i`` into the bounded form: the first edge r of each pressing
    contact takes the balance, ``λ_r = U_i − Σ_{e ≠ r} λ_e ≥ 0``, so its other edges enter with
    the columns g_e − g_r and the costs c_e − c_r (c_r may exceed c_e: costs can turn
    negative), the target loses U_i g_r, and the reference's own column and cost become 0
    (it never enters; the constant U_i c_r leaves the objective)."""
    for i in range(capacity.shape[0]):
        if capacity[i] <= 0.0:
            continue
        r = i * per_contact
        for j in range(6):
            wrench[j] -= capacity[i] * columns[j, r]
        for e in range(r + 1, r + per_contact):
            for j in range(6):
                columns[j, e] -= columns[j, r]
            lower[e] -= lower[r]
        for j in range(6):
            columns[j, r] = 0.0
        lower[r] = 0.0


@numba.njit(cache=True)
def _release_references(multipliers: FloatArray, per_contact: int, capacity: FloatArray) -> None:
    """Writes each pressing contact's reference edge force, the balance U_i − Σ_{e ≠ r} λ_e."""
    for i in range(capacity.shape[0]):
        r = i * per_contact
        if capacity[i] <= 0.0:
            multipliers[r] = 0.0
            continue
        rest = 0.0
        for e in range(r + 1, r + per_contact):
            rest += multipliers[e]
        multipliers[r] = max(capacity[i] - rest, 0.0)
