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
the measured costs. The assembly lives in `hoic.physics.dual_problem`, the compiled solver in
`hoic.physics.dual_active_set`; this module is their public face.

The grounded model (`PhysicsModel.GROUNDED`: each contact's normal total bounded by its actual
normal force) is solved by the compiled primal active-set method of `hoic.physics.grounded`,
whatever the backend: DAQP did not solve it robustly (its proximal iterations on the singular
Hessians of the primal and of the (y, ν) dual left errors of up to 4e-6 and 2e-4 N, or failed).
"""

from __future__ import annotations

import enum
import logging
import math
from typing import NamedTuple

import daqp
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hoic.physics.contacts import Contacts
from hoic.physics.dual_active_set import EXIT_OK, assemble_and_solve
from hoic.physics.dual_problem import (
    DEFAULT_CONFIG,
    POINTS_PER_CONTACT,
    SQRT_TORQUE_WEIGHT,
    assemble_problem,
    pack_params,
    primal_solution,
)
from hoic.physics.grounded import assemble_and_solve_grounded
from hoic.physics.surface_contact import (
    NUM_EDGES,
    ContactModel,
    SurfaceContactConfig,
    TargetWrench,
)

__all__ = [
    "Backend",
    "DualSolver",
    "ResidualResult",
    "SolverStatus",
    "assemble_problem",
    "solve_residual",
]

logger = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]

_INF = 1e30
"""DAQP's infinity: bounds at or beyond it are absent."""
_DAQP_OK = (1, 2)
"""DAQP exit flags of an optimal solution (2: optimal with soft constraints)."""
_MIN_CAPACITY = 256


class Backend(enum.Enum):
    """Which solver solves the dual.

    Attributes:
        NUMBA: hoic's compiled dual active-set method (DAQP as the fallback).
        DAQP: The DAQP library.

    Both solve the paper model; the grounded model is always solved by
    `hoic.physics.grounded`'s compiled method (no fallback).
    """

    NUMBA = "numba"
    DAQP = "daqp"


class SolverStatus(enum.Enum):
    """How a residual was obtained.

    Attributes:
        OPTIMAL: The QP was solved; the residual is the exact optimum.
        NO_CONTACTS: There were no contacts (grounded model: none with a normal force > 0): the
            residual is the target wrench.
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


def _vector(value: ArrayLike | None, fallback: FloatArray) -> FloatArray:
    return fallback if value is None else np.asarray(value, dtype=np.float64).reshape(3)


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

    def params(self, config: SurfaceContactConfig) -> FloatArray:
        """Returns the packed contact model (`dual_problem.pack_params`), cached per config."""
        cached = self._params.get(id(config))
        if cached is None or cached[0] is not config:
            if len(self._params) > 64:
                self._params.clear()
            cached = self._params[id(config)] = (config, pack_params(config))
        return cached[1]

    def workspace(self, rows: int) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Returns the buffers of the compiled assembly and solve, grown to hold `rows` dual
        constraints: (columns (6, C), lower (C,), points (C/4, 3), multipliers (C,)).

        For callers that run `assemble_and_solve` (or `assemble_and_solve_grounded`, which
        uses the same buffers) inside their own compiled code; a later call with more rows may
        replace the buffers.
        """
        if rows > self._capacity:
            self._allocate(1 << (rows - 1).bit_length())
        return self._columns, self._lower, self._points, self._multipliers

    def solve_assembled(
        self, wrench: FloatArray, rows: int, params: FloatArray
    ) -> tuple[int, FloatArray, FloatArray, float, FloatArray] | None:
        """Solves the paper model's dual already assembled in the `workspace` buffers with DAQP.

        Args:
            wrench: The scaled target wrench (6,) of the assembly.
            rows: The assembled constraints.
            params: The packed contact model of the assembly.

        Returns:
            (iterations, λ, forces, objective, residual (6,)), or None when DAQP fails.
        """
        return self._solve_daqp(wrench, rows, params[SQRT_TORQUE_WEIGHT])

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
            contacts: The hand–object contacts; `PhysicsModel.GROUNDED` needs their
                `normal_force`.
            target: The wrench the object's motion requires.
            config: The contact model; `SurfaceContactConfig()` if None.
            compensation_force: For `ContactModel.NONE` only: the compensation force (3,), N.
            compensation_torque: For `ContactModel.NONE` only: the compensation torque (3,), N·m.

        Raises:
            ValueError: `config.bound` is `PhysicsModel.GROUNDED` and `contacts.normal_force` is
                None or not one value per contact.
        """
        config = config or DEFAULT_CONFIG
        force, torque = target.force_w, target.torque_w
        if config.model is ContactModel.NONE:
            return _unexplained(
                _vector(compensation_force, force),
                _vector(compensation_torque, torque),
                SolverStatus.NO_MODEL,
            )
        params = self.params(config)
        self.workspace(contacts.count * int(params[POINTS_PER_CONTACT]) * NUM_EDGES)
        omega = contacts.omega_rel_w
        wrench = np.empty(6)
        arguments = (
            contacts.pos_w,
            contacts.normal_w,
            contacts.tangent1_w,
            contacts.tangent2_w,
            contacts.v_rel_w,
            contacts.v_rel_w if omega is None else omega,
            omega is not None,
        )
        target_arguments = (
            np.asarray(force, dtype=np.float64),
            np.asarray(torque, dtype=np.float64),
            np.asarray(target.com_w, dtype=np.float64),
            params,
            self._columns,
            self._lower,
            self._points,
            wrench,
            self._multipliers,
        )
        grounded = config.uses_normal_force
        if grounded:
            num, code, iterations, _, lam, forces, objective, residual = (
                assemble_and_solve_grounded(
                    *arguments, _normal_force(contacts), *target_arguments, True
                )
            )
        else:
            num, code, iterations, _, lam, forces, objective, residual = assemble_and_solve(
                *arguments, *target_arguments, self.backend is Backend.NUMBA
            )
        if num < 0:
            return _unexplained(force, torque, SolverStatus.INVALID_INPUT)
        if num == 0:
            return _unexplained(force, torque, SolverStatus.NO_CONTACTS)
        if grounded and code != EXIT_OK:
            logger.debug("grounded active set stopped (code %d) on %d rows", code, num)
            return _unexplained(force, torque, SolverStatus.FAILED)
        if not grounded and (self.backend is Backend.DAQP or code != EXIT_OK):
            if code != EXIT_OK:
                logger.debug("dual active set stopped (code %d); solving with DAQP", code)
            solved = self.solve_assembled(wrench, num, params)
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
                lam, forces, objective, residual = primal_solution(
                    self._columns, self._lower, self._multipliers, num, np.asarray(y), scale
                )
                return int(info["iterations"]), lam, forces, objective, residual
        logger.debug("DAQP failed with exit flag %d on %d rows", flag, num)
        return None


def _normal_force(contacts: Contacts) -> FloatArray:
    """Returns `contacts.normal_force` as a (K,) float array, or raises a ValueError."""
    if contacts.count == 0:
        return np.zeros(0)
    if contacts.normal_force is None:
        raise ValueError(
            "Contacts.normal_force is None, but SurfaceContactConfig.bound = "
            "PhysicsModel.GROUNDED bounds each contact by its actual normal force; give the "
            f"Contacts a normal_force of shape ({contacts.count},), N (the normal component of "
            "MuJoCo's mj_contactForce for each contact), or use PhysicsModel.PAPER"
        )
    values = np.ascontiguousarray(contacts.normal_force, dtype=np.float64)
    if values.shape != (contacts.count,):
        raise ValueError(
            f"Contacts.normal_force has shape {values.shape}; give one normal force per contact, "
            f"shape ({contacts.count},), N"
        )
    return values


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
