"""The dual solve of the surface-contact QP against a primal interior-point reference, and its
behaviour on degenerate input."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from hoic.physics.contacts import Contacts
from hoic.physics.qp import (
    Backend,
    DualSolver,
    SolverStatus,
    assemble_problem,
    solve_residual,
)
from hoic.physics.surface_contact import (
    PHYS_RATIO_CONTACT,
    ContactModel,
    SurfaceContactConfig,
    TargetWrench,
    random_grasp_problem,
)

qpsolvers = pytest.importorskip("qpsolvers")
sparse = pytest.importorskip("scipy.sparse")

CONFIGS = {
    "paper": SurfaceContactConfig(),
    "metric": PHYS_RATIO_CONTACT,
    "point": SurfaceContactConfig(model=ContactModel.POINT, friction=0.5, torque_weight=100.0),
}


def primal_reference(g: np.ndarray, c: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Residual w − Gλ* of min_{λ≥0} ‖Gλ − w‖² + cᵀλ by Clarabel, lifted to a well-posed QP in
    (λ, r) with r = Gλ − w (the primal's own Hessian 2GᵀG is rank 6)."""
    m = g.shape[1]
    p = sparse.block_diag([sparse.csc_matrix((m, m)), 2.0 * sparse.eye(6)]).tocsc()
    q = np.concatenate([c, np.zeros(6)])
    a = sparse.hstack([sparse.csc_matrix(g), -sparse.eye(6)]).tocsc()
    lb = np.concatenate([np.zeros(m), np.full(6, -np.inf)])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        x = qpsolvers.solve_qp(
            p,
            q,
            A=a,
            b=w,
            lb=lb,
            solver="clarabel",
            tol_gap_abs=1e-11,
            tol_gap_rel=1e-11,
            tol_feas=1e-11,
        )
    assert x is not None
    return -x[-6:]


@pytest.mark.parametrize("name", list(CONFIGS))
def test_dual_matches_the_primal_reference(name):
    config = CONFIGS[name]
    rng = np.random.default_rng(list(CONFIGS).index(name))
    solver = DualSolver()
    scale = np.sqrt(config.torque_weight)
    instances = 400 if name != "point" else 200  # 1,000 in all
    worst = 0.0
    for _ in range(instances):
        contacts, target = random_grasp_problem(rng, int(rng.integers(1, 31)))
        result = solver.solve(contacts, target, config)
        assert result.status is SolverStatus.OPTIMAL
        g, c, w = assemble_problem(contacts, target, config)
        reference = primal_reference(g, c, w)
        np.testing.assert_allclose(result.residual_force_w, reference[:3], rtol=0, atol=1e-6)
        np.testing.assert_allclose(
            result.residual_torque_w, reference[3:] / scale, rtol=0, atol=1e-6
        )
        worst = max(worst, float(np.abs(result.residual_force_w - reference[:3]).max()))
        lam = result.edge_forces.ravel()
        assert lam.min() >= -1e-9
        # The edge forces reproduce the residual and the objective.
        mine = np.concatenate([result.residual_force_w, scale * result.residual_torque_w])
        np.testing.assert_allclose(w - g @ lam, mine, atol=1e-9)
        assert result.objective == pytest.approx(mine @ mine + c @ lam, rel=1e-9, abs=1e-14)
        # Per-point forces are the edge forces along the pyramid edges.
        np.testing.assert_allclose(
            result.forces_w, (g[:3] * lam).reshape(3, -1, 4).sum(axis=2).T, atol=1e-12
        )
    assert worst < 1e-6


def test_backends_agree():
    rng = np.random.default_rng(7)
    numba_solver, daqp_solver = DualSolver(Backend.NUMBA), DualSolver(Backend.DAQP)
    for _ in range(100):
        contacts, target = random_grasp_problem(rng, int(rng.integers(1, 25)))
        a = numba_solver.solve(contacts, target)
        b = daqp_solver.solve(contacts, target)
        assert a.status is b.status is SolverStatus.OPTIMAL
        np.testing.assert_allclose(a.residual_force_w, b.residual_force_w, atol=1e-8)
        np.testing.assert_allclose(a.residual_torque_w, b.residual_torque_w, atol=1e-10)
        assert a.objective == pytest.approx(b.objective, rel=1e-6, abs=1e-12)


def test_buffers_grow_for_many_contacts():
    rng = np.random.default_rng(3)
    solver = DualSolver()
    small = solver.solve(*random_grasp_problem(rng, 2))
    contacts, target = random_grasp_problem(rng, 120)  # 2,400 edges, beyond the first buffer
    big = solver.solve(contacts, target)
    assert small.status is big.status is SolverStatus.OPTIMAL
    assert big.edge_forces.shape == (600, 4)
    reference = primal_reference(*assemble_problem(contacts, target))
    np.testing.assert_allclose(big.residual_force_w, reference[:3], atol=1e-6)


def _problem(rng: np.random.Generator, k: int) -> tuple[Contacts, TargetWrench]:
    return random_grasp_problem(rng, k)


def test_coincident_points_and_duplicates():
    rng = np.random.default_rng(5)
    contacts, target = _problem(rng, 1)
    same = Contacts(
        *(
            np.repeat(getattr(contacts, f), 8, axis=0)
            for f in (
                "pos_w",
                "normal_w",
                "tangent1_w",
                "tangent2_w",
                "dist",
                "hand_geom",
                "object_geom",
                "v_rel_w",
                "omega_rel_w",
            )
        )
    )
    one = solve_residual(contacts, target)
    many = solve_residual(same, target)
    assert many.status is SolverStatus.OPTIMAL
    np.testing.assert_allclose(many.residual_force_w, one.residual_force_w, atol=1e-9)
    np.testing.assert_allclose(many.residual_torque_w, one.residual_torque_w, atol=1e-11)
    # Zero offset: the five points of a contact coincide.
    flat = SurfaceContactConfig(offset=0.0)
    point = SurfaceContactConfig(model=ContactModel.POINT)
    a, b = solve_residual(contacts, target, flat), solve_residual(contacts, target, point)
    assert a.status is SolverStatus.OPTIMAL
    np.testing.assert_allclose(a.residual_force_w, b.residual_force_w, atol=1e-9)


def test_zero_mass_and_zero_target():
    rng = np.random.default_rng(6)
    contacts, _ = _problem(rng, 4)
    zero = TargetWrench(np.zeros(3), np.zeros(3), np.zeros(3), 0.0)
    result = solve_residual(contacts, zero)
    assert result.status is SolverStatus.OPTIMAL
    np.testing.assert_allclose(result.residual_force_w, 0.0, atol=1e-15)
    np.testing.assert_allclose(result.edge_forces, 0.0, atol=1e-15)
    assert result.objective == pytest.approx(0.0, abs=1e-20)


@pytest.mark.parametrize("where", ["target", "contacts"])
def test_non_finite_input_is_reported_not_raised(where):
    rng = np.random.default_rng(8)
    contacts, target = _problem(rng, 3)
    if where == "target":
        target = TargetWrench(np.array([np.nan, 0.0, 1.0]), target.torque_w, target.com_w, 0.05)
    else:
        pos = contacts.pos_w.copy()
        pos[1, 2] = np.inf
        contacts = Contacts(
            pos,
            *(
                getattr(contacts, f)
                for f in (
                    "normal_w",
                    "tangent1_w",
                    "tangent2_w",
                    "dist",
                    "hand_geom",
                    "object_geom",
                    "v_rel_w",
                    "omega_rel_w",
                )
            ),
        )
    solver = DualSolver()
    result = solver.solve(contacts, target)
    assert result.status is SolverStatus.INVALID_INPUT
    np.testing.assert_array_equal(result.residual_force_w, target.force_w)
    # The solver still works afterwards.
    good = solver.solve(*_problem(rng, 3))
    assert good.status is SolverStatus.OPTIMAL


def test_contacts_without_angular_velocity():
    rng = np.random.default_rng(9)
    contacts, target = _problem(rng, 6)
    fields = (
        "pos_w",
        "normal_w",
        "tangent1_w",
        "tangent2_w",
        "dist",
        "hand_geom",
        "object_geom",
        "v_rel_w",
    )
    unknown = Contacts(*(getattr(contacts, f) for f in fields))
    zeros = Contacts(*(getattr(contacts, f) for f in fields), np.zeros_like(contacts.v_rel_w))
    a, b = solve_residual(unknown, target), solve_residual(zeros, target)
    np.testing.assert_allclose(a.residual_force_w, b.residual_force_w, atol=1e-12)
    assert a.objective == pytest.approx(b.objective, rel=1e-9, abs=1e-15)
