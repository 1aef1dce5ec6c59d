"""Any f(x, u) works: a finite-horizon LQR on a double integrator, with its cost-to-go."""
import numpy as np

import ompl_lqr
from ompl_lqr.lqr import simulate_closed_loop
from ompl_lqr.model.examples import double_integrator


def main():
    model = ompl_lqr.DiscreteModel(double_integrator(dim=2), h=0.1)
    N = 50
    A, B, g = model.linearize_along(np.zeros((N + 1, 4)), np.zeros((N, 2)))
    cost = ompl_lqr.QuadraticCost.create(N, Q=np.eye(4), R=0.1 * np.eye(2), QN=10 * np.eye(4))
    sol = ompl_lqr.solve_ltv_lqr(A, B, cost, g)
    dx0 = np.array([1.0, -0.5, 0.0, 0.0])
    dxs, dus = simulate_closed_loop(sol, A, B, g, dx0)
    print(f"cost-to-go V0 = {sol.value(dx0):.6f}, simulated cost = {cost.total(dxs, dus):.6f}")
    return sol.value(dx0), cost.total(dxs, dus)


if __name__ == "__main__":
    main()
