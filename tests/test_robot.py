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
    assert real.total_mass() == pytest.approx(sum(REAL_MASSES.values()), abs=1e-6)
    assert np.allclose(real.limits.upper[:3], [0.849, 0.406, 0.486])


# The real Astrobee's masses [kg] and where they come from (docs/model.md, "astrobee_real").
REAL_MASSES = {
    "base (iss.config world_inertia_mass)": 9.583788668,
    "arm bay (macro_perching_arm.urdf.xacro)": 0.3078,
    "proximal link (xacro)": 0.1623,
    "distal link (xacro)": 0.1033,
    "gripper: 2 proximal fingers + left / right distal fingers (xacro)": 0.04 + 0.04 + 0.0116026396896178 + 0.02285,
}
XACRO_DISTAL_TO_GRIPPER_COM = np.array([-0.073369, 0.002547, -0.049614])  # the fingers' boxes at mid-range


def test_real_astrobee_has_every_body_of_the_perching_arm():
    real = RobotModel.load("astrobee_real")
    m = real.pin_model
    by_joint = {m.names[j]: m.inertias[j] for j in range(1, m.njoints)}
    assert by_joint["root_joint"].mass == pytest.approx(9.583788668 + 0.3078)      # base + bay (fixed to it)
    assert by_joint["arm_proximal_joint"].mass == pytest.approx(0.1623)
    gripper = REAL_MASSES["gripper: 2 proximal fingers + left / right distal fingers (xacro)"]
    distal = by_joint["arm_distal_joint"]
    assert distal.mass == pytest.approx(0.1033 + gripper)                          # distal link + gripper
    # the gripper's centre of mass sits where the xacro's fingers put it, relative to the distal joint
    expected = (0.1033 * np.array([0.0, 0.0, -0.02]) + gripper * XACRO_DISTAL_TO_GRIPPER_COM) / (0.1033 + gripper)
    assert np.allclose(distal.lever, expected, atol=1e-6)
    assert np.allclose(real.limits.upper[6:], [1.0, 1.0])                         # xacro prox/dist_effort


def test_real_astrobee_urdf_inertias_are_physical():
    """Every link has an <inertial> (PyBullet reads 1 kg for a link without one), and every link's
    inertia is a real body's: positive, triangle inequality, radius of gyration under 0.1 m for the arm
    (the xacro's placeholder 0.02705 kg m^2 on the 0.16 kg proximal link would be 0.41 m)."""
    import xml.etree.ElementTree as ET

    root = ET.parse(RobotModel.load("astrobee_real").urdf).getroot()
    for link in root.iter("link"):
        inertial = link.find("inertial")
        assert inertial is not None, f"link {link.get('name')} has no <inertial>"
        mass = float(inertial.find("mass").get("value"))
        a = {k: float(v) for k, v in inertial.find("inertia").attrib.items()}
        inertia = np.array([[a["ixx"], a["ixy"], a["ixz"]], [a["ixy"], a["iyy"], a["iyz"]],
                            [a["ixz"], a["iyz"], a["izz"]]])
        principal = np.linalg.eigvalsh(inertia)
        assert principal.min() > 0 and 2 * principal.max() <= principal.sum() + 1e-12, link.get("name")
        if link.get("name") != "base_link":
            assert np.sqrt(principal.max() / mass) < 0.1, link.get("name")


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


@pytest.fixture(scope="module", params=["astrobee_arm", "astrobee_real"])
def robot(request) -> RobotModel:
    """Each shipped robot (the paper's and the real Astrobee's light arm)."""
    return RobotModel.load(request.param)


def test_dynamics_satisfy_equation_of_motion(robot, rng):
    """G(x) a + D(x, v) v = tau in pinocchio's coordinates: the paper's Eq. (roboteom)."""
    for _ in range(10):
        x, u = random_state(robot, rng), rng.normal(size=robot.nu)
        q, v = robot.to_pinocchio(x)
        a = pin.aba(robot.pin_model, robot.data, q, v, u)
        G, D = robot.mass_matrix(x), robot.coriolis_matrix(x)
        assert np.allclose(G @ a + D @ v, u, atol=1e-10)
        # And f's rates are the time derivative of the coordinates: check by a tiny Euler step.
        xdot = robot.f(x, u)
        h = 1e-7
        q2 = pin.integrate(robot.pin_model, q, v * h)
        v2 = v + a * h
        x2 = robot.from_pinocchio(q2, v2)
        assert np.allclose((x2 - x) / h, xdot, atol=1e-5)


def test_analytical_jacobians_match_finite_differences(robot, rng):
    for _ in range(10):
        x, u = random_state(robot, rng), rng.normal(size=robot.nu)
        A, B = robot.jacobians(x, u)
        Afd, Bfd = finite_difference_jacobians(robot.f, x, u)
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


def test_free_flight_conserves_momentum(robot, rng):
    """No gravity in orbit: with u = 0 the centre of mass does not accelerate."""
    for _ in range(5):
        x = random_state(robot, rng)
        q, v = robot.to_pinocchio(x)
        a = pin.aba(robot.pin_model, robot.data, q, v, np.zeros(robot.nu))
        pin.centerOfMass(robot.pin_model, robot.data, q, v, a)
        assert np.allclose(robot.data.acom[0], 0.0, atol=1e-12)
