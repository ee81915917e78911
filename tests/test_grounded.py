"""The grounded surface-contact model: each contact bounded by its actual normal force.

Checked against a primal interior-point reference with the bound, against the paper model when
the bound is far away, and on cases with known answers.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from types import SimpleNamespace

import mujoco
import numba
import numpy as np
import pytest

from hoic.errors import ConfigError
from hoic.physics.contacts import (
    Aggregation,
    Contacts,
    aggregate_contacts,
    concatenate_contacts,
    hand_object_contacts,
)
from hoic.physics.dual_problem import pack_params
from hoic.physics.grounded import assemble_and_solve_grounded
from hoic.physics.qp import DualSolver, SolverStatus, assemble_problem, solve_residual
from hoic.physics.surface_contact import (
    PHYS_RATIO_CONTACT,
    ContactModel,
    PhysicsModel,
    SurfaceContactConfig,
    TargetWrench,
    random_grasp_problem,
)

qpsolvers = pytest.importorskip("qpsolvers")
sparse = pytest.importorskip("scipy.sparse")

BOUNDED = PhysicsModel.BOUNDED
CONFIGS = {
    "default": SurfaceContactConfig(bound=BOUNDED),
    "metric": dataclasses.replace(PHYS_RATIO_CONTACT, bound=BOUNDED),
    "point": SurfaceContactConfig(
        model=ContactModel.POINT, friction=0.5, torque_weight=100.0, bound=BOUNDED
    ),
}
MASS = 0.1
WEIGHT = MASS * 9.81


def with_normal_force(contacts: Contacts, normal_force) -> Contacts:
    return dataclasses.replace(contacts, normal_force=np.asarray(normal_force, dtype=np.float64))


def contacts_at(pos, normal, tangent1, normal_force) -> Contacts:
    """Contacts at the rows of `pos` with the given frames, at rest relative to the hand."""
    pos = np.atleast_2d(np.asarray(pos, dtype=np.float64))
    k = pos.shape[0]

    def rows(x):
        return np.ascontiguousarray(np.broadcast_to(np.asarray(x, dtype=np.float64), (k, 3)))

    n, t1 = rows(normal), rows(tangent1)
    ids = np.zeros(k, dtype=np.int64)
    zero = np.zeros((k, 3))
    force = np.broadcast_to(np.asarray(normal_force, dtype=np.float64), (k,)).copy()
    return Contacts(pos, n, t1, np.cross(n, t1), np.zeros(k), ids, ids, zero, zero, force)


def wrench(force, torque=(0.0, 0.0, 0.0)) -> TargetWrench:
    return TargetWrench(
        np.asarray(force, dtype=np.float64),
        np.asarray(torque, dtype=np.float64),
        np.zeros(3),
        MASS,
    )


def grounded_reference(
    g: np.ndarray,
    c: np.ndarray,
    w: np.ndarray,
    points_per_contact: int,
    capacity: np.ndarray,
    held: bool = False,
    tolerance: float = 1e-12,
) -> tuple[np.ndarray, float]:
    """Residual w − Gλ* and objective of min ‖Gλ − w‖² + cᵀλ s.t. λ ≥ 0, Σ_{e ∈ i} λ_e ≤ U_i
    (= U_i when `held`), by Clarabel on the problem lifted to (λ, r), r = Gλ − w (as
    `primal_reference` in test_qp.py, plus one row per contact)."""
    m = g.shape[1]
    k = capacity.shape[0]
    p = sparse.block_diag([sparse.csc_matrix((m, m)), 2.0 * sparse.eye(6)]).tocsc()
    q = np.concatenate([c, np.zeros(6)])
    a = sparse.hstack([sparse.csc_matrix(g), -sparse.eye(6)]).tocsc()
    groups = np.arange(m) // (4 * points_per_contact)
    sums = sparse.csc_matrix((np.ones(m), (groups, np.arange(m))), shape=(k, m + 6))
    lb = np.concatenate([np.zeros(m), np.full(6, -np.inf)])
    if held:
        inequalities = {"A": sparse.vstack([a, sums]).tocsc(), "b": np.concatenate([w, capacity])}
    else:
        inequalities = {"G": sums, "h": capacity, "A": a, "b": w}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        x = qpsolvers.solve_qp(
            p,
            q,
            **inequalities,
            lb=lb,
            solver="clarabel",
            tol_gap_abs=tolerance,
            tol_gap_rel=tolerance,
            tol_feas=tolerance,
        )
    assert x is not None
    r = x[m:]
    return -r, float(r @ r + c @ x[:m])


def kkt_violation(
    g: np.ndarray, c: np.ndarray, w: np.ndarray, lam: np.ndarray, groups: np.ndarray, capacity
) -> float:
    """Returns the largest violation of the optimality conditions of λ, relative to the data:
    with y = 2 (Gλ − w), s = Gᵀy + c and κ_i = max(0, −min_{e ∈ i} s_e), every s_e + κ_i ≥ 0,
    λ_e (s_e + κ_i) = 0 and κ_i (U_i − Σ_{e ∈ i} λ_e) = 0 (λ ≥ 0 and Σ λ ≤ U checked apart)."""
    s = c + g.T @ (2.0 * (g @ lam - w))
    kappa = np.zeros(capacity.shape[0])
    np.maximum.at(kappa, groups, -s)
    kappa = np.where(capacity > 0.0, kappa, 0.0)
    v = s + kappa[groups]
    active = capacity[groups] > 0.0
    scale = 1.0 + 2.0 * np.abs(w).max() + c.max()
    slack = capacity - np.bincount(groups, lam, minlength=capacity.shape[0])
    return max(
        -v[active].min() / scale,
        np.abs(lam * v).max() / scale,
        np.abs(kappa * slack).max() / (scale * (1.0 + capacity.max())),
    )


def random_normal_forces(
    rng: np.random.Generator, contacts: Contacts, target: TargetWrench, config
) -> np.ndarray:
    """Normal forces around those of the paper model's solution: each contact's normal total
    times a factor in [0.2, 1.5], a tenth of the contacts at 0."""
    paper = solve_residual(contacts, target, dataclasses.replace(config, bound=PhysicsModel.PAPER))
    per_contact = paper.edge_forces.reshape(contacts.count, -1).sum(axis=1)
    totals = per_contact / math.sqrt(1.0 + config.friction**2)
    factors = rng.uniform(0.2, 1.5, size=contacts.count) * (rng.random(contacts.count) > 0.1)
    return totals * factors


@pytest.mark.parametrize("name", list(CONFIGS))
def test_grounded_matches_the_primal_reference(name):
    config = CONFIGS[name]
    rng = np.random.default_rng(10 + list(CONFIGS).index(name))
    solver = DualSolver()
    scale = math.sqrt(config.torque_weight)
    mu_factor = math.sqrt(1.0 + config.friction**2)
    saturated = 0
    for instance in range(150):
        contacts, target = random_grasp_problem(rng, int(rng.integers(1, 21)))
        if instance % 3 == 0:  # forces unrelated to the motion
            force = rng.uniform(0.0, 0.5, size=contacts.count)
        else:
            force = random_normal_forces(rng, contacts, target, config)
        contacts = with_normal_force(contacts, force)
        result = solver.solve(contacts, target, config)
        if not np.any(force > 0):
            assert result.status is SolverStatus.NO_CONTACTS
            continue
        assert result.status is SolverStatus.OPTIMAL
        g, c, w = assemble_problem(contacts, target, config)
        reference, objective = grounded_reference(
            g, c, w, config.points_per_contact, force * mu_factor
        )
        mine = np.concatenate([result.residual_force_w, scale * result.residual_torque_w])
        # Clarabel is good to about 1e-7 here; the objective shows which one is the better.
        np.testing.assert_allclose(mine, reference, rtol=0, atol=1e-6)
        assert result.objective == pytest.approx(objective, rel=1e-7, abs=1e-12)
        assert result.objective <= objective + 1e-12 * (1.0 + objective)
        lam = result.edge_forces.ravel()
        assert lam.min() >= 0.0
        groups = np.arange(lam.size) // (4 * config.points_per_contact)
        assert kkt_violation(g, c, w, lam, groups, force * mu_factor) < 1e-10
        # The bound: the normal components of each contact's forces add up to at most N_i.
        normal = np.repeat(contacts.normal_w, config.points_per_contact, axis=0)
        totals = np.einsum("pj,pj->p", result.forces_w, normal).reshape(contacts.count, -1)
        totals = totals.sum(axis=1)
        assert np.all(totals <= force + 1e-9 * (1.0 + force))
        saturated += int(np.sum(totals > force - 1e-9 * (1.0 + force)))
        # The edge forces reproduce the residual and the objective.
        np.testing.assert_allclose(w - g @ lam, mine, atol=1e-9)
        assert result.objective == pytest.approx(mine @ mine + c @ lam, rel=1e-9, abs=1e-14)
    assert saturated > 20  # the bound was active, not only satisfied


def test_large_normal_forces_give_the_paper_residual():
    rng = np.random.default_rng(20)
    paper, grounded = SurfaceContactConfig(), SurfaceContactConfig(bound=BOUNDED)
    for _ in range(100):
        contacts, target = random_grasp_problem(rng, int(rng.integers(1, 31)))
        a = solve_residual(contacts, target, paper)
        b = solve_residual(
            with_normal_force(contacts, np.full(contacts.count, 1e6)), target, grounded
        )
        assert b.status is SolverStatus.OPTIMAL
        np.testing.assert_allclose(b.residual_force_w, a.residual_force_w, atol=1e-9)
        np.testing.assert_allclose(b.residual_torque_w, a.residual_torque_w, atol=1e-11)
        assert b.objective == pytest.approx(a.objective, rel=1e-8, abs=1e-14)


def _side_grasp(normal_force: float) -> Contacts:
    """Two fingers on opposite faces of a 4 cm box centred at the origin, normals ±x into it."""
    return contacts_at(
        [[-0.02, 0.0, 0.0], [0.02, 0.0, 0.0]],
        [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]],
        [0.0, 1.0, 0.0],
        normal_force,
    )


def test_compensation_alone_is_not_explained():
    """A box hangs between two touching fingers that do not push (N_i = 0): its weight is
    carried by the compensation wrench. The paper model explains the weight by friction at an
    arbitrary squeeze; the grounded model explains nothing. With a small real squeeze N per
    finger, friction carries at most μN per finger: the residual is m g − 2 μ N."""
    target = wrench([0.0, 0.0, WEIGHT])
    config = SurfaceContactConfig(rel_weight=0.0)
    grounded = dataclasses.replace(config, bound=BOUNDED)
    paper = solve_residual(_side_grasp(0.0), target, config)
    assert paper.residual_force_norm < 1e-9 and paper.residual_torque_norm < 1e-9
    floating = solve_residual(_side_grasp(0.0), target, grounded)
    assert floating.status is SolverStatus.NO_CONTACTS
    np.testing.assert_array_equal(floating.residual_force_w, target.force_w)
    np.testing.assert_array_equal(floating.residual_torque_w, target.torque_w)
    squeeze = 0.1 * WEIGHT
    held = solve_residual(_side_grasp(squeeze), target, grounded)
    assert held.status is SolverStatus.OPTIMAL
    expected = WEIGHT - 2.0 * config.friction * squeeze
    np.testing.assert_allclose(held.residual_force_w, [0.0, 0.0, expected], atol=1e-9)
    np.testing.assert_allclose(held.residual_torque_w, 0.0, atol=1e-11)


@pytest.mark.parametrize("friction", [0.5, 1.0])
@pytest.mark.parametrize("fraction", [0.0, 0.5, 0.99, 1.5, 3.0])
def test_pinch_explains_torsion_up_to_the_friction_bound(friction, fraction):
    """A pinch: two opposite contacts with normals ±x, each pressing with f_n, squeezing so that
    the net force is 0, and a torque τ about the pinch axis x.

    Derivation of the bound: at a point d = ±r t (t ⊥ n, |t| = 1, r the offset) the unit edge
    x = (n + μ s)/√(1 + μ²), s ∈ {±t1, ±t2}, has the normal component n·x = 1/√(1 + μ²) and
    the torque about the axis (d × x)·n = μ (d × s)·n/√(1 + μ²), at most μ r/√(1 + μ²) (for
    s ⊥ d); the centre point gives none. Per unit normal force a point therefore gives at
    most μ r of torsion, and a contact with normal total ≤ f_n at most μ f_n r; splitting the
    load between opposite points (±r t1 with ±t2 edges) cancels their friction forces and the
    moments of their normal forces. Zero net force needs equal normal totals n ≤ f_n at the two
    contacts, so the pinch explains |τ| ≤ 2 μ f_n r exactly, and beyond that leaves
    |τ| − 2 μ f_n r (the bound holds for every λ, and is reached with no other residual).
    The paper model explains any τ.
    """
    f_n = 2.0
    config = SurfaceContactConfig(friction=friction, rel_weight=0.0, torque_weight=1e6)
    bound = 2.0 * friction * f_n * config.offset
    tau = fraction * bound
    target = wrench([0.0, 0.0, 0.0], [tau, 0.0, 0.0])
    grounded = dataclasses.replace(config, bound=BOUNDED)
    result = solve_residual(_side_grasp(f_n), target, grounded)
    assert result.status is SolverStatus.OPTIMAL
    np.testing.assert_allclose(result.residual_force_w, 0.0, atol=1e-9)
    np.testing.assert_allclose(
        result.residual_torque_w, [max(tau - bound, 0.0), 0.0, 0.0], rtol=0, atol=1e-12
    )
    # Beyond the bound both contacts press with exactly f_n: the edges' normal part is
    # 1/√(1 + μ²), so the edge forces of each contact add up to f_n √(1 + μ²).
    if fraction > 1.0:
        edges = result.edge_forces.reshape(2, -1).sum(axis=1)
        np.testing.assert_allclose(edges, f_n * math.sqrt(1.0 + friction**2), rtol=1e-12)
        normal = np.repeat(_side_grasp(f_n).normal_w, 5, axis=0)
        pressed = np.einsum("pj,pj->p", result.forces_w, normal).reshape(2, 5).sum(axis=1)
        np.testing.assert_allclose(pressed, f_n, rtol=1e-12)
    paper = solve_residual(_side_grasp(f_n), target, config)
    assert paper.residual_torque_norm < 1e-12 and paper.residual_force_norm < 1e-9


@pytest.mark.parametrize("share", [1.0, 0.5, 0.0])
def test_resting_box_is_explained_by_its_normal_force(share):
    """A box on one contact 2 cm below its centre of mass: with N = m g the weight is explained
    exactly; with N = ½ m g half of it is left (N = 0: all of it)."""
    below = contacts_at([0.0, 0.0, -0.02], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0], share * WEIGHT)
    target = wrench([0.0, 0.0, WEIGHT])
    for model in (ContactModel.SURFACE, ContactModel.POINT):
        config = SurfaceContactConfig(model=model, rel_weight=0.0, bound=BOUNDED)
        result = solve_residual(below, target, config)
        np.testing.assert_allclose(
            result.residual_force_w, [0.0, 0.0, (1.0 - share) * WEIGHT], atol=1e-12
        )
        np.testing.assert_allclose(result.residual_torque_w, 0.0, atol=1e-12)


def test_box_resting_in_the_simulator():
    """A box settles on a fixed plate in MuJoCo: its contacts' normal forces carry its weight,
    and the grounded model explains the weight with them; without them nothing."""
    spec = mujoco.MjSpec()
    box = mujoco.mjtGeom.mjGEOM_BOX
    spec.worldbody.add_geom(name="plate", type=box, size=[0.05, 0.05, 0.01], pos=[0, 0, -0.01])
    body = spec.worldbody.add_body(name="object", pos=[0.003, -0.002, 0.02])
    body.add_freejoint()
    body.add_geom(name="object", type=box, size=[0.02, 0.02, 0.02], mass=MASS)
    model = spec.compile()
    data = mujoco.MjData(model)
    for _ in range(500):
        mujoco.mj_step(model, data)
    mujoco.mj_forward(model, data)
    index = SimpleNamespace(hand_geoms=np.array([0]), object_geoms=np.array([1]))
    scene = SimpleNamespace(model=model, data=data, index=index)
    forces = np.zeros((data.ncon, 6))
    for i in range(data.ncon):
        mujoco.mj_contactForce(model, data, i, forces[i])  # the normal component first
    # Every contact is between the plate and the box: MuJoCo's order is that of the contacts.
    contacts = with_normal_force(hand_object_contacts(scene), forces[:, 0])
    assert contacts.count == 4 and np.all(contacts.normal_force > 0.0)
    assert contacts.normal_force.sum() == pytest.approx(WEIGHT, rel=1e-6)
    weight = TargetWrench(np.array([0.0, 0.0, WEIGHT]), np.zeros(3), data.xipos[1].copy(), MASS)
    config = SurfaceContactConfig(bound=BOUNDED)
    result = solve_residual(contacts, weight, config)
    assert result.status is SolverStatus.OPTIMAL
    assert result.residual_force_norm < 1e-5 * WEIGHT and result.residual_torque_norm < 1e-7
    half = solve_residual(with_normal_force(contacts, 0.5 * contacts.normal_force), weight, config)
    assert half.residual_force_w[2] == pytest.approx(0.5 * WEIGHT, rel=1e-5)


def test_contacts_without_force_add_nothing():
    rng = np.random.default_rng(21)
    config = SurfaceContactConfig(bound=BOUNDED)
    contacts, target = random_grasp_problem(rng, 8)
    force = random_normal_forces(rng, contacts, target, config)
    force[[1, 4]] = 0.0
    force[6] = -1.0  # read as 0
    full = solve_residual(with_normal_force(contacts, force), target, config)
    keep = force > 0.0
    fields = {f.name: getattr(contacts, f.name) for f in dataclasses.fields(Contacts)}
    fields["normal_force"] = force
    fewer = Contacts(**{name: value[keep] for name, value in fields.items()})
    part = solve_residual(fewer, target, config)
    np.testing.assert_allclose(full.residual_force_w, part.residual_force_w, atol=1e-12)
    np.testing.assert_allclose(full.residual_torque_w, part.residual_torque_w, atol=1e-14)
    lam = full.edge_forces.reshape(8, -1)
    np.testing.assert_array_equal(lam[~keep], 0.0)


def test_grounded_needs_the_normal_force():
    rng = np.random.default_rng(22)
    contacts, target = random_grasp_problem(rng, 3)
    config = SurfaceContactConfig(bound=BOUNDED)
    with pytest.raises(ValueError, match="normal_force"):
        solve_residual(contacts, target, config)
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        solve_residual(with_normal_force(contacts, [1.0, 2.0]), target, config)
    # No contacts need no forces.
    assert solve_residual(Contacts.empty(), target, config).status is SolverStatus.NO_CONTACTS
    bad = with_normal_force(contacts, [1.0, np.nan, 1.0])
    assert solve_residual(bad, target, config).status is SolverStatus.INVALID_INPUT
    with pytest.raises(ConfigError, match="bound"):
        SurfaceContactConfig(bound="grounded")  # type: ignore[arg-type]


def test_normal_force_survives_concatenation_and_aggregation():
    rng = np.random.default_rng(23)
    a = with_normal_force(random_grasp_problem(rng, 3)[0], [1.0, 2.0, 3.0])
    b = with_normal_force(random_grasp_problem(rng, 2)[0], [4.0, 5.0])
    assert Contacts.empty().normal_force.shape == (0,)
    both = concatenate_contacts([a, Contacts.empty(), b])
    np.testing.assert_array_equal(both.normal_force, [1.0, 2.0, 3.0, 4.0, 5.0])
    assert concatenate_contacts([a, dataclasses.replace(b, normal_force=None)]).normal_force is None
    # One contact per hand geom: the geom's total force, averaged over the substeps.
    geoms = {"hand_geom": np.array([7, 7, 9])}
    first = dataclasses.replace(a, **geoms)
    second = dataclasses.replace(a, hand_geom=np.array([9, 9, 9]), normal_force=np.ones(3))
    merged = aggregate_contacts([first, second], Aggregation.MEAN_PER_GEOM)
    np.testing.assert_array_equal(merged.hand_geom, [7, 9])
    np.testing.assert_allclose(merged.normal_force, [(1.0 + 2.0) / 2, (3.0 + 3.0) / 2])


@numba.njit(cache=False)
def _solve_inside_compiled_code(contacts_pos, normal, t1, t2, force, target, params):
    k = contacts_pos.shape[0]
    rows = k * 5 * 4
    zero = np.zeros((k, 3))
    return assemble_and_solve_grounded(
        contacts_pos,
        normal,
        t1,
        t2,
        zero,
        zero,
        False,
        force,
        target,
        np.zeros(3),
        np.zeros(3),
        params,
        np.zeros((6, rows)),
        np.zeros(rows),
        np.zeros((rows // 4, 3)),
        np.zeros(6),
        np.zeros(rows),
        True,
    )


def test_the_compiled_solver_runs_inside_compiled_code():
    squeeze = 0.1 * WEIGHT
    grasp = _side_grasp(squeeze)
    params = pack_params(SurfaceContactConfig(rel_weight=0.0))
    rows, code, _, _, lam, _, _, residual = _solve_inside_compiled_code(
        grasp.pos_w,
        grasp.normal_w,
        grasp.tangent1_w,
        grasp.tangent2_w,
        grasp.normal_force,
        np.array([0.0, 0.0, WEIGHT]),
        params,
    )
    assert rows == 40 and code == 0 and lam.shape == (10, 4)
    np.testing.assert_allclose(residual[:3], [0.0, 0.0, WEIGHT - 2.0 * squeeze], atol=1e-9)


def test_held_normal_totals_match_the_primal_reference():
    """The grounded model (each contact's normal total = N_i) against Clarabel with equality
    rows, on random problems; the totals come out equal to the actual normal forces."""
    config = SurfaceContactConfig(bound=PhysicsModel.GROUNDED)
    rng = np.random.default_rng(30)
    scale = math.sqrt(config.torque_weight)
    mu_factor = math.sqrt(1.0 + config.friction**2)
    for instance in range(120):
        contacts, target = random_grasp_problem(rng, int(rng.integers(1, 16)))
        if instance % 2 == 0:
            force = rng.uniform(0.0, 0.5, size=contacts.count)
        else:
            force = random_normal_forces(rng, contacts, target, config)
        if not np.any(force > 0):
            continue
        contacts = with_normal_force(contacts, force)
        result = solve_residual(contacts, target, config)
        assert result.status is SolverStatus.OPTIMAL
        g, c, w = assemble_problem(contacts, target, config)
        pressing = np.repeat(force > 0, 4 * config.points_per_contact)
        reference, objective = grounded_reference(
            g[:, pressing], c[pressing], w, config.points_per_contact, force[force > 0] * mu_factor,
            held=True, tolerance=1e-10,
        )  # fmt: skip
        mine = np.concatenate([result.residual_force_w, scale * result.residual_torque_w])
        np.testing.assert_allclose(mine, reference, rtol=0, atol=1e-5)
        assert result.objective == pytest.approx(objective, rel=1e-5, abs=1e-9)
        assert result.objective <= objective + 1e-9 * (1.0 + objective)
        normal = np.repeat(contacts.normal_w, config.points_per_contact, axis=0)
        totals = np.einsum("pj,pj->p", result.forces_w, normal).reshape(contacts.count, -1)
        np.testing.assert_allclose(totals.sum(axis=1), force, rtol=1e-9, atol=1e-12)
        lam = result.edge_forces.ravel()
        assert lam.min() >= 0.0
        np.testing.assert_allclose(w - g @ lam, mine, atol=1e-9)


def test_a_squeeze_into_the_fingers_is_not_explained():
    """The compensation presses a still box down onto a finger below it: that finger's actual
    normal force is 3 m g, the box needs m g. The bounded model explains it (the finger could
    push less); the grounded one keeps the 3 m g and leaves 2 m g, less what friction at two
    side fingers (N each, μ = 1, tangents along z) can pull down: 2 μ N."""
    target = wrench([0.0, 0.0, WEIGHT])
    config = SurfaceContactConfig(rel_weight=0.0, model=ContactModel.POINT)
    for side in (0.0, 0.25 * WEIGHT):
        contacts = contacts_at(
            [[0.0, 0.0, -0.02], [-0.02, 0.0, 0.0], [0.02, 0.0, 0.0]],
            [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]],
            [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0]],
            [3.0 * WEIGHT, side, side],
        )
        bounded = solve_residual(contacts, target, dataclasses.replace(config, bound=BOUNDED))
        assert bounded.residual_force_norm < 1e-9
        held = solve_residual(
            contacts, target, dataclasses.replace(config, bound=PhysicsModel.GROUNDED)
        )
        expected = -(2.0 * WEIGHT - 2.0 * config.friction * side)
        np.testing.assert_allclose(held.residual_force_w, [0.0, 0.0, expected], atol=1e-9)
        np.testing.assert_allclose(held.residual_torque_w, 0.0, atol=1e-11)


@pytest.mark.parametrize("bound", [PhysicsModel.BOUNDED, PhysicsModel.GROUNDED])
def test_a_real_hold_is_explained_by_either(bound):
    """A box held up by a finger below pressing with exactly m g: nothing is left."""
    below = contacts_at([0.0, 0.0, -0.02], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0], WEIGHT)
    result = solve_residual(below, wrench([0.0, 0.0, WEIGHT]), SurfaceContactConfig(bound=bound))
    assert result.residual_force_norm < 1e-9 and result.residual_torque_norm < 1e-11
