"""The so3 attitude form of the robot (rotation vector + body angular velocity) against its
references: finite differences, the CasADi twin (1e-9), the Euler form away from its singularity,
and an independent quaternion integration (scipy solve_ivp) through pitch = pi/2."""
from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp

from ompl_lqr.control.base import Controller, StepInfo
from ompl_lqr.control.simulator import simulate
from ompl_lqr.errors import InputError
from ompl_lqr.model import RobotModel
from ompl_lqr.model.discretize import rk4_step
from ompl_lqr.model.symbolic import SymbolicModel
from ompl_lqr.model.system import finite_difference_jacobians
from ompl_lqr.trajectory import Trajectory

CENTRES = [np.eye(3), pin.exp3(np.array([0.3, 1.2, -2.0]))]
TORQUE = 0.02     # the example: a constant base pitch torque [N m]


@pytest.fixture(scope="module")
def so3_robot():
    return RobotModel.load("astrobee_arm", attitude="so3")


def _state(robot, rng, length):
    x = rng.normal(size=robot.nx) * 0.4
    d = rng.normal(size=3)
    x[robot.layout.attitude] = d / np.linalg.norm(d) * length
    return x


def _centred(robot, centre):
    robot.set_chart_centre(centre)
    return robot


def test_attitude_form_is_checked():
    with pytest.raises(InputError, match="attitude"):
        RobotModel.load("astrobee_arm", attitude="quaternion")
    with pytest.raises(InputError, match="chart_centre"):
        RobotModel.load("astrobee_arm", attitude="so3").set_chart_centre(np.diag([1.0, 1.0, -1.0]))
    assert RobotModel.load("astrobee_arm").attitude_form == "euler"      # the paper's stays the default


@pytest.mark.parametrize("centre", CENTRES, ids=["identity", "rotated"])
def test_jacobians_match_finite_differences(so3_robot, rng, centre):
    robot = _centred(so3_robot, centre)
    for length in (0.0, 0.05, 1.0, 3.0, 4.5):
        x, u = _state(robot, rng, length), rng.normal(size=robot.nu)
        A, B = robot.jacobians(x, u)
        Af, Bf = finite_difference_jacobians(robot.f, x, u)
        assert np.allclose(A, Af, atol=1e-7, rtol=1e-6) and np.allclose(B, Bf, atol=1e-7, rtol=1e-6)
    robot.set_chart_centre(np.eye(3))


@pytest.mark.parametrize("centre", CENTRES, ids=["identity", "rotated"])
def test_casadi_twin_matches_pinocchio(so3_robot, rng, centre):
    robot = _centred(so3_robot, centre)
    sym = SymbolicModel.from_robot(robot)
    assert sym.layout.attitude_form == "so3"
    for length in (0.0, 1e-4, 0.5, 3.0, 4.5):
        x, u = _state(robot, rng, length), rng.normal(size=robot.nu)
        A, B = robot.jacobians(x, u)
        As, Bs = (np.asarray(m) for m in sym.jacobians(x, u))
        assert np.allclose(np.asarray(sym.f(x, u)).ravel(), robot.f(x, u), atol=1e-9)
        assert np.allclose(As, A, atol=1e-9) and np.allclose(Bs, B, atol=1e-9)
    robot.set_chart_centre(np.eye(3))


def test_pinocchio_round_trip_and_rotation(so3_robot, rng):
    for length in (0.2, 2.5):
        x = _state(so3_robot, rng, length)
        q, v = so3_robot.to_pinocchio(x)
        assert np.allclose(so3_robot.from_pinocchio(q, v), x, atol=1e-12)
        R = so3_robot.rotation(x)
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.allclose(so3_robot.attitude_coordinates(R), x[so3_robot.layout.attitude], atol=1e-9)


def _euler_to_so3(euler_robot, so3_robot, x):
    return so3_robot.from_pinocchio(*euler_robot.to_pinocchio(x))


def test_so3_and_euler_fly_the_same_trajectory_away_from_the_singularity(astrobee, so3_robot, rng):
    """4 s of the same inputs (RK4, h = 0.01 s) from the same physical state: the same states."""
    xe = np.zeros(astrobee.nx)
    xe[astrobee.layout.attitude] = [0.3, -0.4, 1.0]
    xe[astrobee.layout.rates] = rng.normal(size=astrobee.nx // 2) * 0.1
    xs = _euler_to_so3(astrobee, so3_robot, xe)
    u = np.zeros(astrobee.nu)
    u[:6] = [0.01, -0.02, 0.015, 0.005, TORQUE, -0.01]
    u[6:] = 0.01
    for k in range(400):
        xe, xs = rk4_step(astrobee.f, xe, u, 0.01), rk4_step(so3_robot.f, xs, u, 0.01)
        if k % 100 == 99:
            assert np.allclose(_euler_to_so3(astrobee, so3_robot, xe), xs, atol=1e-9)


def _quaternion_reference(robot, x0, u, duration):
    """An independent integration of pinocchio's free-flyer (q, v): quaternion kinematics
    q_dot = 1/2 q (x) (0, omega) and ABA, with scipy's DOP853 at tight tolerances."""
    q0, v0 = robot.to_pinocchio(x0)
    nq = q0.size
    model, data = robot.pin_model, robot.pin_model.createData()

    def rhs(_, z):
        q, v = z[:nq].copy(), z[nq:]
        quat = q[3:7] / np.linalg.norm(q[3:7])
        q[3:7] = quat
        R = pin.Quaternion(quat).toRotationMatrix()
        xyz, w = quat[:3], quat[3]
        om = v[3:6]
        qdot = np.concatenate([R @ v[:3], 0.5 * (w * om + np.cross(xyz, om)), [-0.5 * xyz @ om], v[6:]])
        return np.concatenate([qdot, pin.aba(model, data, q, v, u)])

    sol = solve_ivp(rhs, (0, duration), np.concatenate([q0, v0]), method="DOP853", rtol=1e-12, atol=1e-12)
    z = sol.y[:, -1]
    return robot.from_pinocchio(z[:nq], z[nq:])


def test_so3_stays_exact_where_the_euler_form_degrades(astrobee, so3_robot):
    """The issue's torque (0.02 N m about pitch, a little roll and yaw) for 20 s: pitch reaches
    1.54 rad, where the Euler form's RK4 loses accuracy (E is near-singular); the so3 form (with
    shadow switching) matches the quaternion reference to 1e-8 and its R stays a rotation."""
    u = np.zeros(astrobee.nu)
    u[3:6] = [0.002, TORQUE, 0.001]
    xe, x = astrobee.hover_state(), so3_robot.hover_state()
    for _ in range(2000):
        xe = rk4_step(astrobee.f, xe, u, 0.01)
        x = so3_robot.wrap_state(rk4_step(so3_robot.f, x, u, 0.01))
    ref = _quaternion_reference(so3_robot, so3_robot.hover_state(), u, 20.0)
    R, R_ref = so3_robot.rotation(x), so3_robot.rotation(ref)
    so3_error = np.linalg.norm(pin.log3(R_ref.T @ R))
    euler_error = np.linalg.norm(pin.log3(R_ref.T @ astrobee.rotation(xe)))
    assert so3_error < 1e-8 and euler_error > 1e3 * so3_error
    assert np.allclose(x[so3_robot.layout.rates], ref[so3_robot.layout.rates], atol=1e-8)
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-12) and np.isclose(np.linalg.det(R), 1.0)


class _Coast(Controller):
    name, dt = "coast", 0.1

    def reset(self, reference, x0):
        pass

    def step(self, t, x):
        return np.zeros(8), StepInfo()


def test_simulated_tumble_wraps_the_rotation_vector_and_stays_exact(so3_robot):
    """A 2 rad/s free tumble for 14 s: the simulator keeps |phi| <= 1.5 pi
    (shadow switching) and the attitude matches the quaternion reference."""
    x0 = so3_robot.hover_state()
    x0[so3_robot.layout.attitude_rate] = [0.6, -1.6, 1.04]
    t = np.array([0.0, 14.0])
    ref = Trajectory(t, np.repeat(x0[None], 2, 0), np.zeros((2, so3_robot.nu)), {"kind": "retimed"})
    log = simulate(so3_robot, _Coast(), ref, x0=x0, saturate=False)
    lengths = np.linalg.norm(log.x[:, so3_robot.layout.attitude], axis=1)
    assert lengths.max() <= 1.5 * np.pi + 0.2 and np.abs(np.diff(lengths)).max() > 2.5  # switched
    expected = _quaternion_reference(so3_robot, x0, np.zeros(so3_robot.nu), 14.0)
    assert np.allclose(so3_robot.rotation(log.x[-1]), so3_robot.rotation(expected), atol=1e-8)
    assert np.allclose(log.x[-1][so3_robot.layout.rates], expected[so3_robot.layout.rates], atol=1e-8)


def test_a_controller_recovers_across_a_shadow_switch(so3_robot):
    """Start at |phi| = 1.499 pi tumbling outward (10 deg/s): the plant switches to the shadow within
    a step; the LTV-MPC still sees its error on the reference's branch and holds the start pose."""
    from ompl_lqr.control import make_controller

    axis = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
    hover = so3_robot.hover_state(attitude=1.499 * np.pi * axis)
    x0 = hover.copy()
    x0[so3_robot.layout.attitude_rate] = np.deg2rad(10.0) * axis
    t = np.arange(0.0, 20.05, 0.1)
    ref = Trajectory(t, np.repeat(hover[None], t.size, 0), np.zeros((t.size, so3_robot.nu)), {"kind": "retimed"})
    log = simulate(so3_robot, make_controller("ltv-mpc", so3_robot, dt=0.1), ref, x0=x0)
    lengths = np.linalg.norm(log.x[:, so3_robot.layout.attitude], axis=1)
    assert lengths.min() < np.pi                                         # it did switch to the shadow
    errors = [np.linalg.norm(pin.log3(so3_robot.rotation(hover).T @ so3_robot.rotation(x))) for x in log.x]
    assert errors[-1] < 1e-3
    # no unwinding: without the branch alignment the controller saw a ~2 pi error and spun the robot
    # a full turn round at saturated torque (3.7 rad/s, 3.08 rad off on the way)
    assert max(errors) < 0.05
    assert np.linalg.norm(log.x[:, so3_robot.layout.attitude_rate], axis=1).max() <= np.deg2rad(10.0) + 1e-9
    assert np.linalg.norm(log.x[-1][so3_robot.layout.attitude_rate]) < 1e-3
