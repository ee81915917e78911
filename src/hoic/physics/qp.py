"""The exact solution of the surface-contact QP through its 6-variable dual.

With G = [F; √w_τ T] (6 × 4P, the force and scaled torque of each unit edge force), the wrench
w = [f*; √w_τ τ*] and the E_rel costs c ≥ 0 (4P,), the primal problem is

    min_{λ ≥ 0}  ‖G λ − w‖² + cᵀ λ.

Its Hessian has rank 6, so its edge forces are not unique, but its Lagrange dual is a strictly
convex 6-variable QP that is always feasible (y = 0, because c ≥ 0):

    min_y  ¼ ‖y‖² + wᵀ y    s.t.  Gᵀ y + c ≥ 0,

with G λ* − w = y*/2 at the optimum and λ* the constraint multipliers. The residual wrench,
``w − G λ* = −y*/2``, is unique.

Two exact solvers of the dual, both dual active-set methods, share one numba assembly of G and c:

- ``Backend.NUMBA`` (default): Goldfarb–Idnani written for this 6-variable problem, fused with
  the assembly into one compiled call (no Python between assembly and solution). When it does not
  converge (an iteration limit, a numerically infeasible step), the solve falls back to DAQP.
- ``Backend.DAQP``: the DAQP library (`daqp.solve`).

Both are checked against a primal interior-point reference in the tests; see docs/physics.md for
the measured costs.
"""

from __future__ import annotations

import enum
import logging
import math
from typing import NamedTuple

import daqp
import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hoic.physics.contacts import Contacts
from hoic.physics.surface_contact import (
    NUM_EDGES,
    ContactModel,
    RelativeVelocity,
    SurfaceContactConfig,
    TargetWrench,
)

logger = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

_INF = 1e30
"""DAQP's infinity: bounds at or beyond it are absent."""
_OK, _ITERATION_LIMIT, _INFEASIBLE = 0, 1, 2
"""Exit codes of the numba solver."""
_DAQP_OK = (1, 2)
"""DAQP exit flags of an optimal solution (2: optimal with soft constraints)."""
_MIN_CAPACITY = 256
_DEFAULT_CONFIG = SurfaceContactConfig()


class Backend(enum.Enum):
    """Which solver solves the dual.

    Attributes:
        NUMBA: hoic's compiled dual active-set method (DAQP as the fallback).
        DAQP: The DAQP library.
    """

    NUMBA = "numba"
    DAQP = "daqp"


class SolverStatus(enum.Enum):
    """How a residual was obtained.

    Attributes:
        OPTIMAL: The QP was solved; the residual is the exact optimum.
        NO_CONTACTS: There were no contacts: the residual is the target wrench.
        NO_MODEL: `ContactModel.NONE`: the residual is the compensation wrench (or the target
            wrench when none was given).
        INVALID_INPUT: A non-finite input: the residual is the target wrench as given.
        FAILED: The solver failed: the residual is the target wrench.
    """

    OPTIMAL = "optimal"
    NO_CONTACTS = "no_contacts"
    NO_MODEL = "no_model"
    INVALID_INPUT = "invalid_input"
    FAILED = "failed"


class ResidualResult(NamedTuple):
    """The solution of the surface-contact model for one object state (immutable).

    Attributes:
        residual_force_w: f_res = f* − Σ f_i, what the contacts cannot explain (3,), N, world.
        residual_torque_w: τ_res about the centre of mass (3,), N·m, world.
        points_w: The model's contact points (P, 3), m, world (5 per contact for the surface model).
        forces_w: Contact force on the object at each point (P, 3), N, world.
        edge_forces: λ, the force along each pyramid edge (P, 4), N, ≥ 0.
        objective: E at the optimum: ‖f_res‖² + w_τ ‖τ_res‖² + E_rel (N²); NaN when no QP
            was solved (see `status`).
        status: How the result was obtained.
        iterations: Active-set iterations of the solver (0 when it did not run).
    """

    residual_force_w: FloatArray
    residual_torque_w: FloatArray
    points_w: FloatArray
    forces_w: FloatArray
    edge_forces: FloatArray
    objective: float
    status: SolverStatus
    iterations: int

    @property
    def residual_force_norm(self) -> float:
        """‖f_res‖ (N)."""
        return float(np.sqrt(self.residual_force_w @ self.residual_force_w))

    @property
    def residual_torque_norm(self) -> float:
        """‖τ_res‖ (N·m)."""
        return float(np.sqrt(self.residual_torque_w @ self.residual_torque_w))


@numba.njit(cache=True)
def _assemble(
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
    mu, offset, per_contact = params[0], params[1], int(params[2])
    torque_scale, rel_weight, tangential = params[3], params[4], params[5] > 0.5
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
    code = _OK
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
                code = _ITERATION_LIMIT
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
                code = _INFEASIBLE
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
        if code != _OK:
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
def _finish(
    columns: FloatArray,
    lower: FloatArray,
    multipliers: FloatArray,
    num: int,
    y: FloatArray,
    scale: float,
) -> tuple[FloatArray, FloatArray, float, FloatArray]:
    """Returns λ (P, 4), the force per point (P, 3), the objective and the residual (6,)."""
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


@numba.njit(cache=True)
def _assemble_and_solve(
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
    num = _assemble(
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
        return num, _OK, 0, empty, np.zeros((0, NUM_EDGES)), np.zeros((0, 3)), 0.0, empty
    y, iterations, code = _dual_active_set(columns, lower, num, wrench, multipliers)
    if code != _OK:
        return num, code, iterations, y, np.zeros((0, NUM_EDGES)), np.zeros((0, 3)), 0.0, empty
    lam, forces, objective, residual = _finish(columns, lower, multipliers, num, y, params[3])
    return num, code, iterations, y, lam, forces, objective, residual


def _vector(value: ArrayLike | None, fallback: FloatArray) -> FloatArray:
    return fallback if value is None else np.asarray(value, dtype=np.float64).reshape(3)


def _params(config: SurfaceContactConfig) -> FloatArray:
    return np.array(
        [
            config.friction,
            config.offset,
            float(config.points_per_contact),
            math.sqrt(config.torque_weight),
            config.rel_weight,
            1.0 if config.rel_velocity is RelativeVelocity.TANGENTIAL else 0.0,
        ]
    )


class DualSolver:
    """Buffers for the surface-contact dual, reused from solve to solve; one per thread.

    Args:
        backend: The solver of the dual.
        daqp_primal_tol: DAQP's feasibility tolerance on Gᵀy + c ≥ 0.
    """

    def __init__(self, backend: Backend = Backend.NUMBA, daqp_primal_tol: float = 1e-9) -> None:
        self.backend = backend
        self._daqp_primal_tol = daqp_primal_tol
        self._hessian = 0.5 * np.eye(6)
        self._params: dict[int, tuple[SurfaceContactConfig, FloatArray]] = {}
        self._allocate(_MIN_CAPACITY)

    def _allocate(self, capacity: int) -> None:
        self._capacity = capacity
        self._columns = np.zeros((6, capacity))
        self._lower = np.zeros(capacity)
        self._upper = np.full(capacity, _INF)
        self._multipliers = np.zeros(capacity)
        self._points = np.zeros((capacity // NUM_EDGES, 3))

    def solve(
        self,
        contacts: Contacts,
        target: TargetWrench,
        config: SurfaceContactConfig | None = None,
        *,
        compensation_force: ArrayLike | None = None,
        compensation_torque: ArrayLike | None = None,
    ) -> ResidualResult:
        """Returns the residual wrench of the target that the contacts cannot explain.

        Never raises on degenerate input: with no contacts the residual is the target wrench,
        with a non-finite input or a failed solve the target wrench too (see `status`).

        Args:
            contacts: The hand–object contacts.
            target: The wrench the object's motion requires.
            config: The contact model; `SurfaceContactConfig()` if None.
            compensation_force: For `ContactModel.NONE` only: the compensation force (3,), N.
            compensation_torque: For `ContactModel.NONE` only: the compensation torque (3,), N·m.
        """
        config = config or _DEFAULT_CONFIG
        force, torque = target.force_w, target.torque_w
        if config.model is ContactModel.NONE:
            return _unexplained(
                _vector(compensation_force, force),
                _vector(compensation_torque, torque),
                SolverStatus.NO_MODEL,
            )
        cached = self._params.get(id(config))
        if cached is None or cached[0] is not config:
            if len(self._params) > 64:
                self._params.clear()
            cached = self._params[id(config)] = (config, _params(config))
        params = cached[1]
        needed = contacts.count * int(params[2]) * NUM_EDGES
        if needed > self._capacity:
            self._allocate(1 << (needed - 1).bit_length())
        omega = contacts.omega_rel_w
        wrench = np.empty(6)
        num, code, iterations, _, lam, forces, objective, residual = _assemble_and_solve(
            contacts.pos_w,
            contacts.normal_w,
            contacts.tangent1_w,
            contacts.tangent2_w,
            contacts.v_rel_w,
            contacts.v_rel_w if omega is None else omega,
            omega is not None,
            np.asarray(force, dtype=np.float64),
            np.asarray(torque, dtype=np.float64),
            np.asarray(target.com_w, dtype=np.float64),
            params,
            self._columns,
            self._lower,
            self._points,
            wrench,
            self._multipliers,
            self.backend is Backend.NUMBA,
        )
        if num < 0:
            return _unexplained(force, torque, SolverStatus.INVALID_INPUT)
        if num == 0:
            return _unexplained(force, torque, SolverStatus.NO_CONTACTS)
        if self.backend is Backend.DAQP or code != _OK:
            if code != _OK:
                logger.debug("dual active set stopped (code %d); solving with DAQP", code)
            solved = self._solve_daqp(wrench, num, params[3])
            if solved is None:
                return _unexplained(force, torque, SolverStatus.FAILED)
            iterations, lam, forces, objective, residual = solved
        return ResidualResult(
            residual_force_w=residual[:3],
            residual_torque_w=residual[3:],
            points_w=self._points[: num // NUM_EDGES].copy(),
            forces_w=forces,
            edge_forces=lam,
            objective=objective,
            status=SolverStatus.OPTIMAL,
            iterations=iterations,
        )

    def _solve_daqp(
        self, wrench: FloatArray, num: int, scale: float
    ) -> tuple[int, FloatArray, FloatArray, float, FloatArray] | None:
        rows = np.ascontiguousarray(self._columns[:, :num].T)
        for nudge in (0.0, 1e-12):
            # The second try nudges the costs off an exact degeneracy.
            y, _, flag, info = daqp.solve(
                self._hessian,
                wrench,
                rows,
                self._upper[:num],
                self._lower[:num] - nudge,
                primal_tol=self._daqp_primal_tol,
            )
            if flag in _DAQP_OK:
                self._multipliers[:num] = -np.asarray(info["lam"])
                lam, forces, objective, residual = _finish(
                    self._columns, self._lower, self._multipliers, num, np.asarray(y), scale
                )
                return int(info["iterations"]), lam, forces, objective, residual
        logger.debug("DAQP failed with exit flag %d on %d rows", flag, num)
        return None


def _unexplained(force: FloatArray, torque: FloatArray, status: SolverStatus) -> ResidualResult:
    empty = np.zeros((0, 3))
    f = np.array(force, dtype=np.float64)
    t = np.array(torque, dtype=np.float64)
    return ResidualResult(f, t, empty, empty, np.zeros((0, NUM_EDGES)), math.nan, status, 0)


_DEFAULT_SOLVER: DualSolver | None = None


def solve_residual(
    contacts: Contacts,
    target: TargetWrench,
    config: SurfaceContactConfig | None = None,
    *,
    compensation_force: ArrayLike | None = None,
    compensation_torque: ArrayLike | None = None,
) -> ResidualResult:
    """`DualSolver.solve` with a shared solver (not thread-safe: use a `DualSolver` per thread)."""
    global _DEFAULT_SOLVER
    if _DEFAULT_SOLVER is None:
        _DEFAULT_SOLVER = DualSolver()
    return _DEFAULT_SOLVER.solve(
        contacts,
        target,
        config,
        compensation_force=compensation_force,
        compensation_torque=compensation_torque,
    )


def assemble_problem(
    contacts: Contacts, target: TargetWrench, config: SurfaceContactConfig | None = None
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Returns the primal problem's data (G, c, w) with G (6, 4P), c (4P,) and w (6,).

    The primal is ``min_{λ ≥ 0} ‖G λ − w‖² + cᵀ λ``; rows 3–5 of G and w carry the torque times
    √w_τ. For references and tests; a non-finite input gives NaN data.
    """
    config = config or _DEFAULT_CONFIG
    rows = contacts.count * config.points_per_contact * NUM_EDGES
    columns = np.zeros((6, rows))
    lower = np.zeros(rows)
    wrench = np.zeros(6)
    omega = contacts.omega_rel_w
    num = _assemble(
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
        _params(config),
        columns,
        lower,
        np.zeros((rows // NUM_EDGES, 3)),
        wrench,
    )
    if num < 0:
        columns[:], lower[:], wrench[:] = np.nan, np.nan, np.nan
    return columns, -lower, wrench
