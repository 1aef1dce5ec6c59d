"""A lower bound on the flown LQR cost of ANY plan on the benchmark scenes: the LQ optimum from the
scene's (true) start to its goal on the linear model about the goal with the actuator limits and the
rate bounds, but no keep-outs (a relaxation of every planner's problem), solved by OSQP.

    python bench/lq_bound.py                       # the four issue-9 target scenes
    python bench/lq_bound.py moving_start crossing

Cost: sum_k h (1/2 e'Qe + 1/2 u'Ru), e = x - x_goal, with the planner's Q, R (the benchmark's flown
LQR cost), h = 0.1 s for 600 steps, then the unconstrained discrete LQR tail (a lower bound of the
limited tail). A flight of the nonlinear robot can differ from the linear model's by a little; the
bound says how much room a cost target leaves once the keep-outs are ignored.
"""
from __future__ import annotations

import sys

import numpy as np
import osqp
import scipy.sparse as sps

from ompl_lqr.bench.scenes import load_scene, planning_problem
from ompl_lqr.lqr import dlqr
from ompl_lqr.model.discretize import series_discretization

SCENES = ("moving_start", "crossing", "drifting_part", "printer_to_site")
H, STEPS = 0.1, 600


def lq_bound(problem, h: float = H, steps: int = STEPS) -> float:
    """The limited-input, rate-bounded LQ optimum of ``problem`` without its keep-outs."""
    sp, N = problem.space, steps
    d, m = sp.nx, sp.nu
    A, B = sp.dynamics.jacobians(problem.goal, np.zeros(m))
    Ad, Bd = series_discretization(np.asarray(A, float), np.asarray(B, float), h)
    tail = dlqr(Ad, Bd, h * sp.Q, h * sp.R).S
    e0 = problem.start - problem.goal
    P = sps.block_diag([sps.kron(sps.eye(N), h * sp.Q), sps.csc_matrix(tail), sps.kron(sps.eye(N), h * sp.R)],
                       format="csc")
    dyn = sps.hstack([sps.kron(sps.eye(N + 1), -sps.eye(d)) + sps.kron(sps.eye(N + 1, k=-1), sps.csc_matrix(Ad)),
                      sps.kron(sps.vstack([sps.csc_matrix((1, N)), sps.eye(N)]), sps.csc_matrix(Bd))])
    rates = np.arange(d // 2, d)     # velocities and attitude rates: the second half of the state
    pick = sps.csc_matrix((np.ones(rates.size), (np.arange(rates.size), rates)), shape=(rates.size, d))
    rate_rows = sps.hstack([sps.kron(sps.eye(N + 1), pick), sps.csc_matrix(((N + 1) * rates.size, N * m))])
    input_rows = sps.hstack([sps.csc_matrix((N * m, (N + 1) * d)), sps.eye(N * m)])
    eq = np.concatenate([-e0, np.zeros(N * d)])
    low = np.concatenate([eq, np.tile(sp.low[rates] - problem.goal[rates], N + 1), np.tile(sp.u_low, N)])
    high = np.concatenate([eq, np.tile(sp.high[rates] - problem.goal[rates], N + 1), np.tile(sp.u_high, N)])
    solver = osqp.OSQP()
    solver.setup(P, np.zeros(P.shape[0]), sps.vstack([dyn, rate_rows, input_rows], format="csc"), low, high,
                 verbose=False, eps_abs=1e-7, eps_rel=1e-7, max_iter=200_000, polishing=True)
    res = solver.solve(raise_error=False)
    if res.info.status not in ("solved", "solved inaccurate"):
        raise RuntimeError(f"OSQP: {res.info.status}")
    return float(res.info.obj_val)


def main(argv) -> None:
    print("| scene | LQ bound without keep-outs |\n|---|---|")
    for name in argv or SCENES:
        print(f"| {name} | {lq_bound(planning_problem(load_scene(name), 'motion')):.2f} |")


if __name__ == "__main__":
    main(sys.argv[1:])
