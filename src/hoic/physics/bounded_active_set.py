"""hoic's compiled solver of the bounded surface-contact QP (`PhysicsModel.BOUNDED`), which
`hoic.physics.grounded` also uses for the grounded model:

    min_λ  ‖G λ − w‖² + cᵀ λ    s.t.   λ ≥ 0,   Σ_{e ∈ i} λ_e ≤ U_i  for every contact i.

Method: a primal active-set method in the manner of Lawson and Hanson's NNLS, which stays exact
and small because G has 6 rows. The working set is the free edges F (the others are at 0) and
the saturated contacts S (Σ λ_e = U_i held with equality). In a saturated contact one free edge,
the reference r, takes up the balance, ``λ_r = U_i − Σ_{e ≠ r} λ_e``, so its other free edges
enter with the columns g_e − g_r. These effective columns are kept linearly independent, at most
6 of them, so each subproblem is an unconstrained least squares in at most 6 variables (solved by
a QR factorisation). Each outer iteration prices every edge with the reduced cost
``s_e = g_eᵀ y + c_e``, y = 2 (G λ − w), against the contact's multiplier κ_i = −s_r (0 when
the contact is not saturated); it then either frees the edge with the most negative s_e + κ_i or
releases the saturated contact with the most negative κ_i, and steps towards the new subproblem's
solution until an edge reaches 0 or a contact reaches U_i. A new column that depends on the
others gives a direction of zero curvature along which the objective falls linearly; the step
then goes to the first bound. At the end the KKT conditions hold to a relative 1e-11: λ ≥ 0, the
bounds hold exactly (to rounding), every edge's s_e + κ_i ≥ 0 and every κ_i ≥ 0. An iteration
limit (10 × 4P + 100) or a numerically infeasible step ends it with `EXIT_ITERATION_LIMIT` or
`EXIT_INFEASIBLE`, never an exception.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

from hoic.physics.dual_active_set import EXIT_INFEASIBLE, EXIT_ITERATION_LIMIT, EXIT_OK

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

_MAX_COLUMNS = 7
"""Effective columns of a subproblem: at most 6 independent ones, plus the one being added."""
_DEPENDENT = 1e-9
"""A column is dependent when its part orthogonal to the others is below this fraction of it."""
_OPTIMALITY = 1e-11
"""Reduced costs above −_OPTIMALITY · (1 + scale) count as non-negative."""


@numba.njit(cache=True)
def _effective(
    columns: FloatArray,
    lower: FloatArray,
    wrench: FloatArray,
    free: IntArray,
    nfree: int,
    group: IntArray,
    saturated: BoolArray,
    reference: IntArray,
    capacity: FloatArray,
    basis: FloatArray,
    cost: FloatArray,
    position: IntArray,
    target: FloatArray,
) -> int:
    """Writes the subproblem ``min_z ‖B z − target‖² + costᵀ z`` into `basis` (6, m), `cost`
    (m,) and `target` (6,), with `position` (m,) each variable's place in `free`; returns m, or
    −1 when there are more than `_MAX_COLUMNS` columns."""
    for j in range(6):
        target[j] = wrench[j]
    m = 0
    for p in range(nfree):
        e = free[p]
        i = group[e]
        if saturated[i] and reference[i] == e:
            for j in range(6):
                target[j] -= capacity[i] * columns[j, e]
            continue
        if m == _MAX_COLUMNS:
            return -1
        cost[m] = -lower[e]
        for j in range(6):
            basis[j, m] = columns[j, e]
        if saturated[i]:
            r = reference[i]
            cost[m] += lower[r]
            for j in range(6):
                basis[j, m] -= columns[j, r]
        position[m] = p
        m += 1
    return m


@numba.njit(cache=True)
def _factor(basis: FloatArray, m: int, q_mat: FloatArray, r_mat: FloatArray, v: FloatArray) -> int:
    """QR of `basis[:, :m]` by Gram–Schmidt with re-orthogonalisation (`v` (6,) scratch);
    returns the index of the first column that depends on those before it (R then holds its
    coefficients), or −1."""
    for k in range(m):
        size = 0.0
        for j in range(6):
            v[j] = basis[j, k]
            size += v[j] * v[j]
        for i in range(k):
            r_mat[i, k] = 0.0
        for _ in range(2):
            for i in range(k):
                h = 0.0
                for j in range(6):
                    h += q_mat[j, i] * v[j]
                r_mat[i, k] += h
                for j in range(6):
                    v[j] -= h * q_mat[j, i]
        norm = 0.0
        for j in range(6):
            norm += v[j] * v[j]
        norm = math.sqrt(norm)
        if norm <= _DEPENDENT * math.sqrt(size) or norm == 0.0:
            return k
        r_mat[k, k] = norm
        for j in range(6):
            q_mat[j, k] = v[j] / norm
    return -1


@numba.njit(cache=True)
def _least_squares(
    q_mat: FloatArray,
    r_mat: FloatArray,
    m: int,
    target: FloatArray,
    cost: FloatArray,
    h: FloatArray,
    z: FloatArray,
) -> None:
    """Writes into `z[:m]` the z minimising ‖Q R z − target‖² + costᵀ z, from
    R z = Qᵀ target − R⁻ᵀ cost/2 (`h` (≥ m,) scratch)."""
    for k in range(m):
        acc = 0.5 * cost[k]
        for i in range(k):
            acc -= r_mat[i, k] * h[i]
        h[k] = acc / r_mat[k, k]
    for k in range(m):
        acc = 0.0
        for j in range(6):
            acc += q_mat[j, k] * target[j]
        z[k] = acc - h[k]
    for k in range(m - 1, -1, -1):
        acc = z[k]
        for i in range(k + 1, m):
            acc -= r_mat[k, i] * z[i]
        z[k] = acc / r_mat[k, k]


@numba.njit(cache=True)
def _to_edges(
    values: FloatArray,
    m: int,
    position: IntArray,
    free: IntArray,
    nfree: int,
    group: IntArray,
    saturated: BoolArray,
    reference: IntArray,
    base: FloatArray,
    out: FloatArray,
    balance: FloatArray,
) -> None:
    """Writes, per position in `free`, the edge values (or a direction, with `base` 0) that the
    effective variables `values` (m,) give: a saturated contact's reference takes up the
    balance, ``out_r = base_i − Σ_{e ≠ r} out_e`` (`balance` (K,) scratch)."""
    for p in range(nfree):
        out[p] = 0.0
        i = group[free[p]]
        balance[i] = base[i]
    for k in range(m):
        out[position[k]] = values[k]
        balance[group[free[position[k]]]] -= values[k]
    for p in range(nfree):
        e = free[p]
        i = group[e]
        if saturated[i] and reference[i] == e:
            out[p] = balance[i]


@numba.njit(cache=True)
def _pick_reference(
    i: int, free: IntArray, nfree: int, group: IntArray, lam: FloatArray, skip: int
) -> int:
    """Returns the free edge of contact i (other than `skip`) with the largest λ, or −1."""
    best, best_value = -1, -1.0
    for p in range(nfree):
        e = free[p]
        if group[e] == i and e != skip and lam[e] > best_value:
            best, best_value = e, lam[e]
    return best


@numba.njit(cache=True)
def _edge_cost(columns: FloatArray, lower: FloatArray, e: int, y: FloatArray) -> float:
    """Returns the reduced cost s_e = g_eᵀ y + c_e of edge e."""
    acc = -lower[e]
    for j in range(6):
        acc += columns[j, e] * y[j]
    return acc


@numba.njit(cache=True)
def _price(
    columns: FloatArray,
    lower: FloatArray,
    y: FloatArray,
    capacity: FloatArray,
    kappa: FloatArray,
    in_free: BoolArray,
    edges_per_contact: int,
    reduced: FloatArray,
) -> tuple[int, float]:
    """Returns the edge (not free, of a contact with capacity > 0) with the most negative
    s_e + κ_i, and that value (−1 and +inf when there is none; `reduced` (4P,) scratch)."""
    num = capacity.shape[0] * edges_per_contact
    for e in range(num):
        reduced[e] = -lower[e]
    for j in range(6):
        yj = y[j]
        for e in range(num):
            reduced[e] += columns[j, e] * yj
    best, best_value = -1, math.inf
    for i in range(capacity.shape[0]):
        if capacity[i] <= 0.0:
            continue
        shift = kappa[i]
        for e in range(i * edges_per_contact, (i + 1) * edges_per_contact):
            value = reduced[e] + shift
            if value < best_value and not in_free[e]:
                best, best_value = e, value
    return best, best_value


@numba.njit(cache=True)
def dual_point(
    columns: FloatArray,
    wrench: FloatArray,
    free: IntArray,
    nfree: int,
    lam: FloatArray,
    y: FloatArray,
) -> None:
    """Writes y = 2 (G λ − w) (6,), λ nonzero on the free edges only."""
    for j in range(6):
        y[j] = -2.0 * wrench[j]
    for p in range(nfree):
        e = free[p]
        for j in range(6):
            y[j] += 2.0 * lam[e] * columns[j, e]


@numba.njit(cache=True)
def _null_direction(
    r_mat: FloatArray, cost: FloatArray, dependent: int, m: int, null: FloatArray
) -> None:
    """Writes into `null` (m,) a direction Δz with B Δz = 0 in which the cost does not rise:
    the dependent column against those before it (R holds its coefficients)."""
    for k in range(dependent - 1, -1, -1):
        acc = r_mat[k, dependent]
        for i in range(k + 1, dependent):
            acc += r_mat[k, i] * null[i]
        null[k] = -acc / r_mat[k, k]
    null[dependent] = 1.0
    slope = cost[dependent]
    for k in range(dependent):
        slope += cost[k] * null[k]
    sign = -1.0 if slope > 0.0 else 1.0
    for k in range(dependent + 1):
        null[k] *= sign
    for k in range(dependent + 1, m):
        null[k] = 0.0


@numba.njit(cache=True)
def _ratio_test(
    current: FloatArray,
    step: FloatArray,
    free: IntArray,
    nfree: int,
    group: IntArray,
    saturated: BoolArray,
    capacity: FloatArray,
    limit: float,
    total: FloatArray,
    rise: FloatArray,
) -> tuple[float, int, int]:
    """Returns the longest step α ≤ `limit` along `step` from `current` (per position in
    `free`) that keeps every edge ≥ 0 and every unsaturated contact within its capacity, with
    the position that reaches 0 there or the contact that fills up (−1 for none; `total` and
    `rise` (K,) scratch)."""
    alpha, drop, fill = limit, -1, -1
    for p in range(nfree):
        if step[p] < 0.0:
            ratio = max(current[p], 0.0) / -step[p]
            if ratio < alpha:
                alpha, drop = ratio, p
    for p in range(nfree):
        i = group[free[p]]
        total[i] = 0.0
        rise[i] = 0.0
    for p in range(nfree):
        i = group[free[p]]
        total[i] += current[p]
        rise[i] += step[p]
    for p in range(nfree):
        i = group[free[p]]
        if not saturated[i] and rise[i] > 0.0:
            ratio = max(capacity[i] - total[i], 0.0) / rise[i]
            if ratio < alpha:
                alpha, drop, fill = ratio, -1, i
    return alpha, drop, fill


@numba.njit(cache=True)
def _rebalance(
    lam: FloatArray,
    free: IntArray,
    nfree: int,
    group: IntArray,
    saturated: BoolArray,
    reference: IntArray,
    capacity: FloatArray,
    total: FloatArray,
) -> None:
    """Sets each saturated contact's reference to its balance, so that its edges add up to
    its capacity exactly (`total` (K,) scratch)."""
    for p in range(nfree):
        total[group[free[p]]] = 0.0
    for p in range(nfree):
        e = free[p]
        i = group[e]
        if saturated[i] and reference[i] != e:
            total[i] += lam[e]
    for p in range(nfree):
        e = free[p]
        i = group[e]
        if saturated[i] and reference[i] == e:
            lam[e] = max(capacity[i] - total[i], 0.0)


@numba.njit(cache=True)
def bounded_active_set(
    columns: FloatArray,
    lower: FloatArray,
    num: int,
    edges_per_contact: int,
    capacity: FloatArray,
    wrench: FloatArray,
    multipliers: FloatArray,
) -> tuple[FloatArray, int, int]:
    """Solves ``min ‖Gλ − w‖² − lowerᵀλ s.t. λ ≥ 0, Σ_{e ∈ i} λ_e ≤ capacity_i``.

    Contacts with capacity 0 are left out. Writes λ into `multipliers[:num]`; returns
    y = 2 (Gλ − w), the iterations and an exit code.
    """
    contacts = capacity.shape[0]
    lam = multipliers
    group = np.empty(num, dtype=np.int64)
    in_free = np.zeros(num, dtype=np.bool_)
    reduced = np.empty(num)
    scale = 0.0
    for i in range(contacts):
        for e in range(i * edges_per_contact, (i + 1) * edges_per_contact):
            group[e] = i
    for e in range(num):
        lam[e] = 0.0
        scale = max(scale, -lower[e])
    for j in range(6):
        scale = max(scale, 2.0 * abs(wrench[j]))
    tol = _OPTIMALITY * (1.0 + scale)
    saturated = np.zeros(contacts, dtype=np.bool_)
    reference = np.full(contacts, -1, dtype=np.int64)
    kappa = np.zeros(contacts)
    total = np.empty(contacts)
    rise = np.empty(contacts)
    zeros = np.zeros(contacts)
    slots = _MAX_COLUMNS + contacts + 1
    free = np.empty(slots, dtype=np.int64)
    current = np.empty(slots)
    step = np.empty(slots)
    basis = np.empty((6, _MAX_COLUMNS))
    q_mat = np.empty((6, _MAX_COLUMNS))
    r_mat = np.zeros((_MAX_COLUMNS, _MAX_COLUMNS))
    cost = np.empty(_MAX_COLUMNS)
    position = np.empty(_MAX_COLUMNS, dtype=np.int64)
    target = np.empty(6)
    null = np.empty(_MAX_COLUMNS)
    z = np.empty(_MAX_COLUMNS)
    h = np.empty(_MAX_COLUMNS)
    v = np.empty(6)
    y = np.empty(6)
    nfree = 0
    iterations = 0
    max_iterations = 10 * num + 100
    code = EXIT_OK
    while True:
        # Price every edge at the current subproblem optimum.
        dual_point(columns, wrench, free, nfree, lam, y)
        for i in range(contacts):
            kappa[i] = -_edge_cost(columns, lower, reference[i], y) if saturated[i] else 0.0
        enter, worst = _price(
            columns, lower, y, capacity, kappa, in_free, edges_per_contact, reduced
        )
        if worst >= -tol:
            enter, worst = -1, -tol
        release = -1
        for i in range(contacts):
            if saturated[i] and kappa[i] < worst:
                worst, release, enter = kappa[i], i, -1
        if enter < 0 and release < 0:
            break
        if enter >= 0:
            free[nfree] = enter
            in_free[enter] = True
            lam[enter] = 0.0
            nfree += 1
        else:
            saturated[release] = False
            reference[release] = -1
        # Move to the optimum of the new working set (Lawson–Hanson's inner loop).
        while True:
            iterations += 1
            if iterations > max_iterations:
                code = EXIT_ITERATION_LIMIT
                break
            m = _effective(
                columns,
                lower,
                wrench,
                free,
                nfree,
                group,
                saturated,
                reference,
                capacity,
                basis,
                cost,
                position,
                target,
            )
            if m < 0:
                code = EXIT_INFEASIBLE
                break
            for p in range(nfree):
                current[p] = lam[free[p]]
            dependent = _factor(basis, m, q_mat, r_mat, v)
            if dependent < 0:
                _least_squares(q_mat, r_mat, m, target, cost, h, z)
                _to_edges(
                    z, m, position, free, nfree, group, saturated, reference, capacity, step, total
                )
                for p in range(nfree):
                    step[p] -= current[p]
                limit = 1.0
            else:
                # A dependent column: a direction of zero curvature, followed to the first bound.
                _null_direction(r_mat, cost, dependent, m, null)
                _to_edges(
                    null, m, position, free, nfree, group, saturated, reference, zeros, step, total
                )
                limit = math.inf
            alpha, drop, fill = _ratio_test(
                current, step, free, nfree, group, saturated, capacity, limit, total, rise
            )
            if alpha == math.inf:
                code = EXIT_INFEASIBLE
                break
            for p in range(nfree):
                lam[free[p]] = max(current[p] + alpha * step[p], 0.0)
            if drop < 0 and fill < 0:
                break  # the subproblem's optimum is feasible
            if fill >= 0:
                saturated[fill] = True
                reference[fill] = _pick_reference(fill, free, nfree, group, lam, -1)
                if reference[fill] < 0:
                    saturated[fill] = False
            else:
                e = free[drop]
                lam[e] = 0.0
                in_free[e] = False
                for p in range(drop, nfree - 1):
                    free[p] = free[p + 1]
                nfree -= 1
                i = group[e]
                if saturated[i] and reference[i] == e:
                    reference[i] = _pick_reference(i, free, nfree, group, lam, e)
                    if reference[i] < 0:
                        saturated[i] = False
            _rebalance(lam, free, nfree, group, saturated, reference, capacity, total)
        if code != EXIT_OK:
            break
    dual_point(columns, wrench, free, nfree, lam, y)
    return y, iterations, code
