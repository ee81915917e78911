"""hoic's compiled dual active-set solver of the surface-contact dual.

Goldfarb–Idnani written for the 6-variable dual ``min_y ¼‖y‖² + wᵀy s.t. Gᵀy ≥ −c`` (Hessian ½I):
an orthogonal J and an upper triangular R updated by Givens rotations. `assemble_and_solve` fuses
the assembly of `hoic.physics.dual_problem` with the solve in one compiled call, so that no Python
runs between them.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

from hoic.physics.dual_problem import SQRT_TORQUE_WEIGHT, assemble, primal_solution
from hoic.physics.surface_contact import NUM_EDGES

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

EXIT_OK, EXIT_ITERATION_LIMIT, EXIT_INFEASIBLE = 0, 1, 2
"""Exit codes of the solver."""


@numba.njit(cache=True)
def _rotate_columns(matrix: FloatArray, a: int, b: int, c: float, s: float) -> None:
    """Columns (a, b) ← (c·a + s·b, −s·a + c·b)."""
    for i in range(matrix.shape[0]):
        u, v = matrix[i, a], matrix[i, b]
        matrix[i, a] = c * u + s * v
        matrix[i, b] = -s * u + c * v


@numba.njit(cache=True)
def _drop(
    position: int, q: int, active: IntArray, u: FloatArray, r_mat: FloatArray, j_mat: FloatArray
) -> int:
    """Removes the active constraint at `position`; returns the new active count."""
    for k in range(position, q - 1):
        active[k] = active[k + 1]
        u[k] = u[k + 1]
        for i in range(q):
            r_mat[i, k] = r_mat[i, k + 1]
    u[q - 1] = u[q]
    u[q] = 0.0
    for i in range(q):
        r_mat[i, q - 1] = 0.0
    q -= 1
    # R is upper Hessenberg from `position` on: rotate rows k, k+1 to clear R[k+1, k].
    for k in range(position, q):
        a, b = r_mat[k, k], r_mat[k + 1, k]
        h = math.hypot(a, b)
        if h == 0.0:
            continue
        c, s = a / h, b / h
        for col in range(k, q):
            x, y = r_mat[k, col], r_mat[k + 1, col]
            r_mat[k, col] = c * x + s * y
            r_mat[k + 1, col] = -s * x + c * y
        r_mat[k + 1, k] = 0.0
        _rotate_columns(j_mat, k, k + 1, c, s)
    for col in range(6):
        r_mat[q, col] = 0.0
    return q


@numba.njit(cache=True)
def _dual_active_set(
    columns: FloatArray, lower: FloatArray, num: int, wrench: FloatArray, multipliers: FloatArray
) -> tuple[FloatArray, int, int]:
    """Solves min ¼‖y‖² + wᵀy s.t. Gᵀy ≥ lower (Goldfarb–Idnani, Hessian ½I).

    Works on u = y/√2, where the problem reads min ½‖u‖² + √2 wᵀu s.t. √2 Gᵀu ≥ lower; J is
    orthogonal and R upper triangular with Jᵀ N_A = [R; 0] for the active normals N_A. Writes
    the multipliers (λ) into `multipliers[:num]`; returns y, the iterations and an exit code.
    """
    sq = math.sqrt(2.0)
    x = np.empty(6)
    scale = 0.0
    for i in range(6):
        x[i] = -sq * wrench[i]
        scale = max(scale, abs(x[i]))
    tol = 1e-12 * (1.0 + scale)
    j_mat = np.eye(6)
    r_mat = np.zeros((6, 6))
    active = np.zeros(7, dtype=np.int64)
    u = np.zeros(7)
    d = np.empty(6)
    z = np.empty(6)
    r = np.empty(6)
    n_p = np.empty(6)
    slack = np.empty(num)
    q = 0
    iterations = 0
    max_iterations = 10 * num + 100
    code = EXIT_OK
    while True:
        # Step 1: the most violated constraint.
        for j in range(num):
            slack[j] = -lower[j]
        for i in range(6):
            xi = sq * x[i]
            for j in range(num):
                slack[j] += columns[i, j] * xi
        p = -1
        worst = -tol
        for j in range(num):
            if slack[j] < worst:
                worst = slack[j]
                p = j
        if p < 0:
            break
        for i in range(6):
            n_p[i] = sq * columns[i, p]
        violation = worst
        u[q] = 0.0
        while True:
            # Step 2: primal direction z in the null space of the active normals, dual r.
            iterations += 1
            if iterations > max_iterations:
                code = EXIT_ITERATION_LIMIT
                break
            norm_d = 0.0
            for i in range(6):
                acc = 0.0
                for k in range(6):
                    acc += j_mat[k, i] * n_p[k]
                d[i] = acc
                norm_d += acc * acc
            zz = 0.0
            for i in range(q, 6):
                zz += d[i] * d[i]
            for k in range(6):
                acc = 0.0
                for i in range(q, 6):
                    acc += j_mat[k, i] * d[i]
                z[k] = acc
            for i in range(q - 1, -1, -1):
                acc = d[i]
                for k in range(i + 1, q):
                    acc -= r_mat[i, k] * r[k]
                r[i] = acc / r_mat[i, i]
            t1 = math.inf
            drop_at = -1
            for k in range(q):
                if r[k] > 0.0:
                    ratio = u[k] / r[k]
                    if ratio < t1:
                        t1 = ratio
                        drop_at = k
            t2 = -violation / zz if zz > 1e-24 * norm_d else math.inf
            t = min(t1, t2)
            if t == math.inf:
                code = EXIT_INFEASIBLE
                break
            for k in range(q):
                u[k] -= t * r[k]
            u[q] += t
            if t2 == math.inf:
                q = _drop(drop_at, q, active, u, r_mat, j_mat)
                continue
            for i in range(6):
                x[i] += t * z[i]
            violation += t * zz
            if t == t2:
                # Full step: p joins the active set; rotate d to zero below position q.
                for i in range(5, q, -1):
                    a, b = d[i - 1], d[i]
                    if b == 0.0:
                        continue
                    h = math.hypot(a, b)
                    c, s = a / h, b / h
                    d[i - 1], d[i] = h, 0.0
                    _rotate_columns(j_mat, i - 1, i, c, s)
                for i in range(q + 1):
                    r_mat[i, q] = d[i]
                active[q] = p
                q += 1
                break
            q = _drop(drop_at, q, active, u, r_mat, j_mat)
        if code != EXIT_OK:
            break
    for j in range(num):
        multipliers[j] = 0.0
    for k in range(q):
        multipliers[active[k]] = u[k]
    y = np.empty(6)
    for i in range(6):
        y[i] = sq * x[i]
    return y, iterations, code


@numba.njit(cache=True)
def assemble_and_solve(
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
    multipliers: FloatArray,
    solve: bool,
) -> tuple[int, int, int, FloatArray, FloatArray, FloatArray, float, FloatArray]:
    """Assembles and (if `solve`) solves; returns (rows, exit code, iterations, y, λ, forces,
    objective, residual). rows is −1 for a non-finite input, 0 for no contacts."""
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
    if num <= 0 or not solve:
        return num, EXIT_OK, 0, empty, np.zeros((0, NUM_EDGES)), np.zeros((0, 3)), 0.0, empty
    y, iterations, code = _dual_active_set(columns, lower, num, wrench, multipliers)
    if code != EXIT_OK:
        return num, code, iterations, y, np.zeros((0, NUM_EDGES)), np.zeros((0, 3)), 0.0, empty
    lam, forces, objective, residual = primal_solution(
        columns, lower, multipliers, num, y, params[SQRT_TORQUE_WEIGHT]
    )
    return num, code, iterations, y, lam, forces, objective, residual
