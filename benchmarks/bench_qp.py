"""Cost of the surface-contact QP: hoic's dual solve against primal solvers on the same problems.

For K = 4, 10, 20, 30 contacts, random grasp-like problems
(`hoic.physics.surface_contact.random_grasp_problem`, surface model: 5 points and 4 edges per
contact, so 20·K edge forces). Columns:

- hoic: `DualSolver.solve` with the default backend, assembly of G and c included (µs, median
  over problems of the fastest of 5 solves of each, which filters out preemption on a shared
  machine);
- dual DAQP: the same dual through `daqp.solve` (`Backend.DAQP`), assembly included;
- primal DAQP and Clarabel: `qpsolvers.solve_qp` on the primal min ½λᵀPλ + qᵀλ, λ ≥ 0, with
  P = 2GᵀG + 1e-9·I (DAQP needs a definite P), timing the solver call only (fewer problems);
- max err: the largest deviation, over problems, of hoic's residual wrench [f_res; √w_τ τ_res]
  from a tight Clarabel solve of the exact primal (N).

Two more tables set the paper model beside those that use the contacts' normal forces on the
same problems (`PhysicsModel.BOUNDED`: each contact's normal total at most its normal force;
`PhysicsModel.GROUNDED`: exactly it), for K = 5, 10, 15, 30 contacts of `random_grasp_problem`,
with normal forces of two kinds:

- consistent: contact forces as a simulator could give them (30 % of the edges of each contact
  pushing, normal totals drawn from an exponential law of mean 2 m g/K, a tenth at 0), the target
  wrench theirs, plus in half of the problems a compensation wrench of 30 % of it;
- random: normal forces unrelated to the motion (exponential, mean total 2 ‖f*‖, a tenth at 0).

Columns: µs per call through `DualSolver.solve` (as above), µs per call of the compiled kernels
run in a compiled loop (what the environment pays, without Python), their ratios, the mean
iterations and the share of the contacts at their bound.

    python benchmarks/bench_qp.py [--problems 100] [--primal-problems 10] [--json OUT]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
import warnings

import numba
import numpy as np

from hoic.physics.contacts import Contacts
from hoic.physics.dual_active_set import assemble_and_solve
from hoic.physics.grounded import assemble_and_solve_grounded
from hoic.physics.qp import Backend, DualSolver, assemble_problem
from hoic.physics.surface_contact import (
    PhysicsModel,
    SurfaceContactConfig,
    TargetWrench,
    random_grasp_problem,
)

CONTACT_COUNTS = (4, 10, 20, 30)
GROUNDED_CONTACT_COUNTS = (5, 10, 15, 30)


def _fastest_us(solver: DualSolver, contacts, target, config, repeats: int = 5) -> float:
    """µs of the fastest of `repeats` solves of one problem."""
    times = []
    for _ in range(repeats):
        tic = time.perf_counter()
        solver.solve(contacts, target, config)
        times.append(time.perf_counter() - tic)
    return float(min(times) * 1e6)


@numba.njit(cache=True)
def _compiled_loop(
    pos,
    normal,
    tangent1,
    tangent2,
    v_rel,
    omega_rel,
    normal_force,
    force,
    torque,
    com,
    params,
    grounded,
    repeats,
):
    """Seconds per call of the compiled kernel, `repeats` calls in a compiled loop (fastest of
    5 such loops)."""
    rows = pos.shape[0] * int(params[2]) * 4
    columns, lower = np.zeros((6, rows)), np.zeros(rows)
    points, wrench, multipliers = np.zeros((rows // 4, 3)), np.zeros(6), np.zeros(rows)
    best = np.inf
    for _ in range(5):
        with numba.objmode(tic="float64"):
            tic = time.perf_counter()
        for _ in range(repeats):
            if grounded:
                assemble_and_solve_grounded(
                    pos,
                    normal,
                    tangent1,
                    tangent2,
                    v_rel,
                    omega_rel,
                    True,
                    normal_force,
                    force,
                    torque,
                    com,
                    params,
                    columns,
                    lower,
                    points,
                    wrench,
                    multipliers,
                    True,
                )
            else:
                assemble_and_solve(
                    pos,
                    normal,
                    tangent1,
                    tangent2,
                    v_rel,
                    omega_rel,
                    True,
                    force,
                    torque,
                    com,
                    params,
                    columns,
                    lower,
                    points,
                    wrench,
                    multipliers,
                    True,
                )
        with numba.objmode(toc="float64"):
            toc = time.perf_counter()
        best = min(best, (toc - tic) / repeats)
    return best


def _compiled_us(contacts: Contacts, target: TargetWrench, params, grounded: bool) -> float:
    """µs per call of the compiled kernel inside compiled code (no Python between calls)."""
    seconds = _compiled_loop(
        contacts.pos_w,
        contacts.normal_w,
        contacts.tangent1_w,
        contacts.tangent2_w,
        contacts.v_rel_w,
        contacts.omega_rel_w,
        contacts.normal_force,
        target.force_w,
        target.torque_w,
        target.com_w,
        params,
        grounded,
        20,
    )
    return float(seconds * 1e6)


def _random_forces(rng, contacts: Contacts, target: TargetWrench):
    """Normal forces unrelated to the motion: exponential, mean total 2 ‖f*‖, 10 % at 0."""
    k = contacts.count
    scale = 2.0 * float(np.linalg.norm(target.force_w)) / k
    return rng.exponential(scale, size=k) * (rng.random(k) > 0.1), target


def _consistent_forces(rng, contacts: Contacts, target: TargetWrench, config):
    """Edge forces a simulator could give (see the module docstring), their normal totals and
    the target wrench they (with compensation in half of the problems) produce."""
    g, _, _ = assemble_problem(contacts, target, config)
    k = contacts.count
    lam = (rng.exponential(size=g.shape[1]) * (rng.random(g.shape[1]) < 0.3)).reshape(k, -1)
    sums = lam.sum(axis=1)
    normal = rng.exponential(2.0 * target.mass * 9.81 / k, size=k) * (rng.random(k) > 0.1)
    normal = np.where(sums > 0.0, normal, 0.0)
    lam *= (normal * np.sqrt(1.0 + config.friction**2) / np.maximum(sums, 1e-300))[:, None]
    wrench = g @ lam.ravel()
    if rng.random() < 0.5:
        wrench += rng.normal(size=6) * 0.3 * np.abs(wrench).max()
    scale = np.sqrt(config.torque_weight)
    moved = TargetWrench(wrench[:3].copy(), wrench[3:] / scale, target.com_w, target.mass)
    return normal, moved


def _grounded_rows(args, rng, bound: PhysicsModel) -> list[dict]:
    """The paper model and one that uses the normal forces (`bound`) on the same problems (see
    the module docstring)."""
    paper = SurfaceContactConfig()
    grounded = dataclasses.replace(paper, bound=bound)
    solver = DualSolver()
    params, grounded_params = solver.params(paper), solver.params(grounded)
    rows = []
    print(f"\n{bound.value} model against the paper's:")
    print(
        f"{'K':>3}{'forces':>12}{'paper µs':>10}{'model µs':>13}{'×':>6}"
        f"{'compiled paper':>16}{'compiled model':>19}{'×':>6}{'iterations':>13}"
        f"{'at bound':>10}"
    )
    for k in GROUNDED_CONTACT_COUNTS:
        for kind in ("consistent", "random"):
            api, compiled, iterations, bound = [], [], [], []
            for _ in range(args.problems):
                contacts, target = random_grasp_problem(rng, k)
                if kind == "random":
                    force, target = _random_forces(rng, contacts, target)
                else:
                    force, target = _consistent_forces(rng, contacts, target, paper)
                contacts = dataclasses.replace(contacts, normal_force=force)
                api.append(
                    (
                        _fastest_us(solver, contacts, target, paper),
                        _fastest_us(solver, contacts, target, grounded),
                    )
                )
                compiled.append(
                    (
                        _compiled_us(contacts, target, params, False),
                        _compiled_us(contacts, target, grounded_params, True),
                    )
                )
                a = solver.solve(contacts, target, paper)
                b = solver.solve(contacts, target, grounded)
                iterations.append((a.iterations, b.iterations))
                normal = np.repeat(contacts.normal_w, paper.points_per_contact, axis=0)
                totals = np.einsum("pj,pj->p", b.forces_w, normal)
                totals = totals.reshape(k, -1).sum(axis=1) if totals.size else np.zeros(k)
                bound.append(float(np.mean((totals >= force * (1 - 1e-9)) & (force > 0))))
            api_us, compiled_us = np.median(api, axis=0), np.median(compiled, axis=0)
            mean_iterations = np.mean(iterations, axis=0)
            row = {
                "K": k,
                "forces": kind,
                "paper_us": float(api_us[0]),
                "grounded_us": float(api_us[1]),
                "ratio": float(api_us[1] / api_us[0]),
                "compiled_paper_us": float(compiled_us[0]),
                "compiled_grounded_us": float(compiled_us[1]),
                "compiled_ratio": float(compiled_us[1] / compiled_us[0]),
                "paper_iterations": float(mean_iterations[0]),
                "grounded_iterations": float(mean_iterations[1]),
                "at_bound": float(np.mean(bound)),
            }
            rows.append(row)
            print(
                f"{k:>3}{kind:>12}{row['paper_us']:>10.1f}{row['grounded_us']:>13.1f}"
                f"{row['ratio']:>6.2f}{row['compiled_paper_us']:>16.1f}"
                f"{row['compiled_grounded_us']:>19.1f}{row['compiled_ratio']:>6.2f}"
                f"{row['paper_iterations']:>7.1f} /{row['grounded_iterations']:>4.0f}"
                f"{row['at_bound']:>10.0%}"
            )
    return rows


def _primal(contacts, target, config, solver: str, ridge: float, **settings):
    import qpsolvers

    g, c, w = assemble_problem(contacts, target, config)
    p = 2.0 * g.T @ g + ridge * np.eye(g.shape[1])
    q = -2.0 * g.T @ w + c
    lb = np.zeros(g.shape[1])
    tic = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lam = qpsolvers.solve_qp(p, q, lb=lb, solver=solver, **settings)
    elapsed = (time.perf_counter() - tic) * 1e6
    return elapsed, (None if lam is None else w - g @ lam)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problems", type=int, default=100, help="problems per K")
    parser.add_argument(
        "--primal-problems", type=int, default=10, help="problems per K for the primal solvers"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", help="also write the results to this JSON file")
    args = parser.parse_args()

    config = SurfaceContactConfig()
    scale = np.sqrt(config.torque_weight)
    ours, dual_daqp = DualSolver(), DualSolver(Backend.DAQP)
    rng = np.random.default_rng(args.seed)
    warm = random_grasp_problem(rng, 3)
    ours.solve(*warm, config)  # compiles (or loads) the numba kernels
    dual_daqp.solve(*warm, config)
    results = []
    header = (
        f"{'K':>3}{'edges':>7}{'hoic µs':>10}{'dual DAQP µs':>14}{'primal DAQP µs':>16}"
        f"{'Clarabel µs':>13}{'× DAQP dual':>13}{'× DAQP primal':>15}{'× Clarabel':>12}"
        f"{'max err':>10}"
    )
    print(header)
    for k in CONTACT_COUNTS:
        problems = [random_grasp_problem(rng, k) for _ in range(args.problems)]
        ours_us, daqp_us, errors = [], [], []
        for contacts, target in problems:
            ours_us.append(_fastest_us(ours, contacts, target, config))
            daqp_us.append(_fastest_us(dual_daqp, contacts, target, config))
        primal_us, clarabel_us = [], []
        for contacts, target in problems[: args.primal_problems]:
            result = ours.solve(contacts, target, config)
            mine = np.concatenate([result.residual_force_w, scale * result.residual_torque_w])
            elapsed, _ = _primal(contacts, target, config, "daqp", 1e-9)
            primal_us.append(elapsed)
            elapsed, _ = _primal(contacts, target, config, "clarabel", 1e-9)
            clarabel_us.append(elapsed)
            _, reference = _primal(
                contacts,
                target,
                config,
                "clarabel",
                0.0,
                tol_gap_abs=1e-10,
                tol_gap_rel=1e-10,
                tol_feas=1e-10,
            )
            if reference is not None:
                errors.append(float(np.abs(mine - reference).max()))
        row = {
            "K": k,
            "median_us": float(np.median(ours_us)),
            "dual_daqp_us": float(np.median(daqp_us)),
            "primal_daqp_us": float(np.median(primal_us)),
            "clarabel_us": float(np.median(clarabel_us)),
            "max_residual_err": max(errors) if errors else None,
        }
        results.append(row)
        med = row["median_us"]
        err = "n/a" if row["max_residual_err"] is None else f"{row['max_residual_err']:.1e}"
        print(
            f"{k:>3}{20 * k:>7}{med:>10.1f}{row['dual_daqp_us']:>14.1f}"
            f"{row['primal_daqp_us']:>16.0f}{row['clarabel_us']:>13.0f}"
            f"{row['dual_daqp_us'] / med:>13.1f}{row['primal_daqp_us'] / med:>15.0f}"
            f"{row['clarabel_us'] / med:>12.0f}{err:>10}"
        )
    print()
    bounded = _grounded_rows(args, rng, PhysicsModel.BOUNDED)
    grounded = _grounded_rows(args, rng, PhysicsModel.GROUNDED)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as file:
            json.dump(
                {"results": results, "bounded": bounded, "grounded": grounded}, file, indent=2
            )


if __name__ == "__main__":
    main()
