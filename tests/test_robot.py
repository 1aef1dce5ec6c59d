import numpy as np
import pinocchio as pin
import pytest

from ompl_lqr.errors import InputError, ModelError
from ompl_lqr.model import RobotModel
from ompl_lqr.model import rotations as rot
from ompl_lqr.model.system import finite_difference_jacobians
from conftest import random_state


def test_shipped_models_have_paper_sizes(astrobee):
    assert (astrobee.nx, astrobee.nu, astrobee.n_joints) == (16, 8, 2)
    # Table 1: 7 + 1 + 1 + 4 kg
    assert astrobee.total_mass() == pytest.approx(13.0)
    real = RobotModel.load("astrobee_real")
    assert real.total_mass() == pytest.approx(9.5838 + 0.1623 + 0.1033)
    assert np.allclose(real.limits.upper[:3], [0.849, 0.406, 0.486])


def test_state_conversion_roundtrip(astrobee, rng):
    for _ in range(20):
        x = random_state(astrobee, rng)
        q, v = astrobee.to_pinocchio(x)
        assert np.allclose(astrobee.from_pinocchio(q, v), x, atol=1e-12)


def test_rate_matrix_matches_pinocchio_rpy_jacobian(rng):
    for _ in range(10):
        eul = rng.uniform(-1.2, 1.2, 3)
        J = pin.rpy.computeRpyJacobian(eul, pin.LOCAL)
        assert np.allclose(rot.rate_matrix(eul), J, atol=1e-12)
        assert np.allclose(rot.rotation(eul), pin.rpy.rpyToMatrix(eul), atol=1e-12)


def test_dynamics_satisfy_equation_of_motion(astrobee, rng):
    """G(x) a + D(x, v) v = tau in pinocchio's coordinates: the paper's Eq. (roboteom)."""
    for _ in range(10):
        x, u = random_state(astrobee, rng), rng.normal(size=astrobee.nu)
        q, v = astrobee.to_pinocchio(x)
        a = pin.aba(astrobee.pin_model, astrobee.data, q, v, u)
        G, D = astrobee.mass_matrix(x), astrobee.coriolis_matrix(x)
        assert np.allclose(G @ a + D @ v, u, atol=1e-10)
        # And f's rates are the time derivative of the coordinates: check by a tiny Euler step.
        xdot = astrobee.f(x, u)
        h = 1e-7
        q2 = pin.integrate(astrobee.pin_model, q, v * h)
        v2 = v + a * h
        x2 = astrobee.from_pinocchio(q2, v2)
        assert np.allclose((x2 - x) / h, xdot, atol=1e-5)


def test_analytical_jacobians_match_finite_differences(astrobee, rng):
    for _ in range(10):
        x, u = random_state(astrobee, rng), rng.normal(size=astrobee.nu)
        A, B = astrobee.jacobians(x, u)
        Afd, Bfd = finite_difference_jacobians(astrobee.f, x, u)
        assert np.allclose(A, Afd, atol=1e-6)
        assert np.allclose(B, Bfd, atol=1e-6)


def test_payload_changes_dynamics_and_releases(rng):
    robot = RobotModel.load("astrobee_arm")
    x, u = random_state(robot, rng), rng.normal(size=robot.nu)
    free = robot.f(x, u)
    robot.set_payload(3.0)
    assert robot.total_mass() == pytest.approx(16.0)
    held = robot.f(x, u)
    assert not np.allclose(free, held)
    robot.set_payload(0.0)
    assert np.allclose(robot.f(x, u), free, atol=1e-14)
    with pytest.raises(InputError, match="payload"):
        robot.set_payload(-1.0)


def test_bad_inputs_raise_typed_errors(astrobee, tmp_path):
    with pytest.raises(InputError, match="x: expected shape 16"):
        astrobee.f(np.zeros(15), np.zeros(8))
    with pytest.raises(InputError, match="NaN"):
        astrobee.f(np.full(16, np.nan), np.zeros(8))
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'>")
    with pytest.raises(ModelError, match="malformed URDF"):
        RobotModel.from_urdf(bad)
    with pytest.raises(ModelError, match="not found"):
        RobotModel.from_urdf(tmp_path / "missing.urdf")
    with pytest.raises(ModelError, match="unknown robot"):
        RobotModel.load("no_such_robot")


def test_end_effector_moves_with_arm(astrobee):
    x = astrobee.hover_state()
    p0 = astrobee.end_effector_position(x)
    assert np.allclose(p0, [-0.16 - 0.1 - 0.055, 0, 0], atol=1e-12)
    x[astrobee.layout.joints] = [np.pi / 4, 0.0]
    assert not np.allclose(astrobee.end_effector_position(x), p0)


def test_free_flight_conserves_momentum(astrobee, rng):
    """No gravity in orbit: with u = 0 the centre of mass does not accelerate."""
    for _ in range(5):
        x = random_state(astrobee, rng)
        q, v = astrobee.to_pinocchio(x)
        a = pin.aba(astrobee.pin_model, astrobee.data, q, v, np.zeros(astrobee.nu))
        pin.centerOfMass(astrobee.pin_model, astrobee.data, q, v, a)
        assert np.allclose(astrobee.data.acom[0], 0.0, atol=1e-12)
