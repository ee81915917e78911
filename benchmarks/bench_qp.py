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

    python benchmarks/bench_qp.py [--problems 100] [--primal-problems 10] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import time
import warnings

import numpy as np

from hoic.physics.qp import Backend, DualSolver, assemble_problem
from hoic.physics.surface_contact import SurfaceContactConfig, random_grasp_problem

CONTACT_COUNTS = (4, 10, 20, 30)


def _fastest_us(solver: DualSolver, contacts, target, config, repeats: int = 5) -> float:
    """µs of the fastest of `repeats` solves of one problem."""
    times = []
    for _ in range(repeats):
        tic = time.perf_counter()
        solver.solve(contacts, target, config)
        times.append(time.perf_counter() - tic)
    return float(min(times) * 1e6)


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
    if args.json:
        with open(args.json, "w", encoding="utf-8") as file:
            json.dump({"results": results}, file, indent=2)


if __name__ == "__main__":
    main()
