"""model/batched.py's held-coordinate system against a plain reference: embed by hand, call the
full system, keep the planned rows (the locked-arm model's twin tests are in tests/test_space.py)."""
import numpy as np

from ompl_lqr.model.batched import ProjectedSystem
from conftest import random_state


def test_projected_system_is_the_full_system_with_the_rest_held(astrobee, rng):
    lay = astrobee.layout
    planned, inputs = lay.base_states, lay.base_inputs
    x_fixed, u_fixed = random_state(astrobee, rng, 0.3), rng.normal(size=astrobee.nu) * 0.1
    system = ProjectedSystem(astrobee, planned, inputs, x_fixed, u_fixed)
    assert (system.nx, system.nu) == (12, 6)
    X, U = rng.normal(size=(3, 12)) * 0.3, rng.normal(size=(3, 6)) * 0.3
    for x, u, fx in zip(X, U, system.f_batch(X, U)):
        full_x, full_u = x_fixed.copy(), u_fixed.copy()
        for i, j in enumerate(planned):
            full_x[j] = x[i]
        for i, j in enumerate(inputs):
            full_u[j] = u[i]
        np.testing.assert_array_equal(fx, astrobee.f(full_x, full_u)[planned])
        A, B = system.jacobians(x, u)
        A_full, B_full = astrobee.jacobians(full_x, full_u)
        np.testing.assert_array_equal(A, A_full[planned][:, planned])
        np.testing.assert_array_equal(B, B_full[planned][:, inputs])
