"""RK4 step stability (ompl_lqr/model/step_stability.py) and the shipped integrator steps: the plant's
0.01 s sub-step, the MPCs' / re-timing's / planner's 0.1 s step, on the paper's and the real Astrobee
(whose light arm spins fast under a saturated joint torque). docs/benchmarks.md "Integrator steps"."""
import numpy as np
import pytest

from ompl_lqr import RobotModel
from ompl_lqr.control import make_controller
from ompl_lqr.control.reference import rest_to_rest_reference
from ompl_lqr.control.simulator import simulate
from ompl_lqr.model.discretize import rk4_step
from ompl_lqr.model.step_stability import (closed_loop_radius, effective_joint_inertia, open_loop_eigenvalues,
                                           reachable_joint_rates, rk4_amplification, rk4_step_limit)

DT, SUBSTEPS = 0.1, 10          # controller.dt of the scenarios; simulate()'s default sub-steps
RATE_LIMIT = 0.12               # rad/s, the perching arm's joint rate limit
GRASP = (np.pi / 4, 0.0)
ROBOTS = [("astrobee_arm", 0.0), ("astrobee_arm", 1.0), ("astrobee_real", 0.0), ("astrobee_real", 1.0)]


def loaded(name: str, payload: float) -> RobotModel:
    robot = RobotModel.load(name)
    robot.set_payload(payload)
    return robot


# ---------------------------------------------------------------------- the RK4 region
def test_rk4_region_edges():
    # the classical RK4 stability interval on the negative real axis ends at -2.7853, the imaginary one at 2 sqrt 2
    assert rk4_amplification(-2.78) < 1 < rk4_amplification(-2.79)
    assert rk4_amplification(2.82j) <= 1 < rk4_amplification(2.84j)
    assert rk4_step_limit([-1.0]) == pytest.approx(2.7853, rel=2e-3)
    assert rk4_step_limit([10j, -10j]) == pytest.approx(2 * np.sqrt(2) / 10, rel=2e-3)
    assert rk4_step_limit([0.0, 0.0]) == np.inf


def test_step_limit_matches_rk4_on_a_linear_system():
    """Below the limit the RK4 step of x' = A x does not grow faster than the flow, above it it does."""
    A = np.array([[-3.0, 5.0], [-5.0, -3.0]])           # eigenvalues -3 +- 5i
    h = rk4_step_limit(np.linalg.eigvals(A))
    f = lambda x, u: A @ x
    for step, grows in ((0.98 * h, False), (1.05 * h, True)):
        x = np.array([1.0, 0.0])
        for _ in range(200):
            x = rk4_step(f, x, None, step)
        assert (np.linalg.norm(x) > 1.0) == grows


def test_reachable_rate_is_the_joint_acceleration_from_rest():
    """tau_max dt / I_eff equals the joint rate the plant reaches after a short burst of full torque."""
    robot = RobotModel.load("astrobee_real")
    x = robot.hover_state(joints=GRASP)
    dt = 1e-3
    for j in range(robot.n_joints):
        u = np.zeros(robot.nu)
        u[6 + j] = robot.limits.upper[6 + j]
        xn = x.copy()
        for _ in range(10):
            xn = rk4_step(robot.f, xn, u, dt / 10)
        assert xn[robot.layout.joint_rates][j] == pytest.approx(reachable_joint_rates(robot, x, dt)[j], rel=1e-4)
    assert (effective_joint_inertia(robot, x) < np.diag(robot.mass_matrix(x))[6:] + 1e-15).all()


# ---------------------------------------------------------------------- the shipped steps
@pytest.mark.parametrize("name,payload", ROBOTS)
def test_plant_substep_is_stable_at_every_rate_one_control_step_reaches(name, payload):
    robot = loaded(name, payload)
    x = robot.hover_state(joints=GRASP)
    reach = reachable_joint_rates(robot, x, DT)
    assert DT / SUBSTEPS < rk4_step_limit(open_loop_eigenvalues(robot, x, reach))
    # and the controllers' step is stable at the arm's rate limit with a wide margin
    assert DT < 0.2 * rk4_step_limit(open_loop_eigenvalues(robot, x, [RATE_LIMIT] * robot.n_joints))


def test_the_real_arm_is_the_stiff_one():
    """What makes the sub-step matter: one saturated control step spins the real distal joint ~100x
    faster than the paper's, and a 0.1 s step would not be stable at 10x those rates (the check can fail)."""
    paper, real = RobotModel.load("astrobee_arm"), RobotModel.load("astrobee_real")
    x = paper.hover_state(joints=GRASP)
    assert reachable_joint_rates(real, x, DT)[1] > 50 * reachable_joint_rates(paper, x, DT)[1]
    fast = 10 * reachable_joint_rates(real, x, DT)
    assert rk4_step_limit(open_loop_eigenvalues(real, x, fast)) < DT


@pytest.mark.parametrize("name,payload", ROBOTS)
def test_closed_loop_control_step_is_contracting(name, payload):
    """The plant's control step under the MPC weights' LQR gain at hover: spectral radius < 1."""
    from ompl_lqr.control.base import TrackingWeights
    from ompl_lqr.lqr import dlqr
    from ompl_lqr.model.discretize import DiscreteModel

    robot = loaded(name, payload)
    x = robot.hover_state(joints=GRASP)
    Ad, Bd = DiscreteModel(robot, DT).jacobians(x, np.zeros(robot.nu))
    W = TrackingWeights.for_robot(robot)
    K = dlqr(Ad, Bd, W.Q, W.R).K
    rho = closed_loop_radius(robot, K, x, np.zeros(robot.nu), DT, SUBSTEPS)
    assert rho < 0.99
    assert closed_loop_radius(robot, np.zeros_like(K), x, np.zeros(robot.nu), DT, SUBSTEPS) >= 1 - 1e-9  # open loop


def test_long_hover_on_the_real_robot_stays_bounded():
    """30 s of hover from a disturbed start (arm 0.3 rad off, spinning at 10x its rate limit, a 1 kg
    part held), LQR tracking at 0.1 s on the plant's 0.01 s sub-steps: it settles and stays so."""
    robot = loaded("astrobee_real", 1.0)
    hover = robot.hover_state(position=(0.5, 0.0, 0.0), joints=GRASP)
    x0 = hover.copy()
    x0[robot.layout.joints] += 0.3
    x0[robot.layout.joint_rates] = 10 * RATE_LIMIT
    x0[robot.layout.attitude_rate] = 0.05
    reference = rest_to_rest_reference(robot, hover, hover, 30.0, dt=DT)
    log = simulate(robot, make_controller("lqr", robot, dt=DT), reference, x0, duration=30.0, dt=DT,
                   substeps=SUBSTEPS)
    assert np.isfinite(log.x).all()
    err = np.abs(log.x - hover)
    assert err[-50:].max() < 1e-5                       # settled, and stayed so over the last 5 s
    assert np.abs(log.x[:, robot.layout.joint_rates]).max() < 20.0   # far below where 0.1 s steps fail
