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


def test_locked_arm_base_in_the_so3_form_is_pinocchios_rigid_body():
    """The so3 locked-arm model (R = C exp(phi), body rates) against pinocchio's ABA on the reduced
    (arm-locked) model and the chart kinematics of ompl_lqr.model.so3, rows and single states."""
    import pinocchio as pin

    from ompl_lqr.model import RobotModel, so3
    from ompl_lqr.model.batched import LockedArmBase

    robot = RobotModel.load("astrobee_arm", attitude="so3")
    robot.set_chart_centre(pin.exp3(np.array([0.2, 1.0, -0.5])))
    base = LockedArmBase(robot, [0.3, -0.2])
    rng = np.random.default_rng(4)
    X, U = rng.normal(size=(12, 12)) * 0.5, rng.normal(size=(12, 6)) * 0.1
    X[:, 3:6] *= 4.0                          # rotation vectors up to ~2 pi
    X[0, 3:6] = [1e-3, 0.0, 0.0]              # and one on the series branch
    F = base.f_batch(X, U)
    data = base.reduced_model.createData()
    lay = robot.layout
    for x, u, fx in zip(X, U, F):
        np.testing.assert_allclose(base.f(x, u), fx, atol=1e-12)
        full = robot.hover_state(joints=[0.3, -0.2])
        full[lay.position], full[lay.attitude] = x[0:3], x[3:6]
        full[lay.linear_velocity], full[lay.attitude_rate] = x[6:9], x[9:12]
        q, v = robot.to_pinocchio(full)
        a = pin.aba(base.reduced_model, data, q[:7], v[:6], u)
        R = robot.rotation(full)
        np.testing.assert_allclose(fx[0:3], x[6:9])
        np.testing.assert_allclose(fx[3:6], so3.chart_rate(x[3:6], x[9:12]), atol=1e-12)
        np.testing.assert_allclose(fx[6:9], R @ (a[:3] + np.cross(v[3:6], v[:3])), atol=1e-12)
        np.testing.assert_allclose(fx[9:12], a[3:6], atol=1e-12)
