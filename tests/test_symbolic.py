"""The symbolic CasADi model against the pinocchio model it is built from.

References: RobotModel.f / .jacobians (pinocchio ABA and its analytical derivatives) and the numpy
RK4 step and step Jacobians of ompl_lqr.discretize on top of them.
"""
from __future__ import annotations

import logging

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from ompl_lqr.model import discretize
from ompl_lqr.errors import InputError, ModelError
from ompl_lqr.model import RobotModel
from ompl_lqr.model import codegen
from ompl_lqr.model.symbolic import SymbolicModel

H = 0.1          # the paper's MPC step [s]
N_SAMPLES = 50

# A planar 3-link arm (all axes z, links along x) on a box: another geometry than Astrobee's.
PLANAR_URDF = """<?xml version="1.0"?>
<robot name="planar3">
  <link name="base"><inertial><origin xyz="0 0 0"/><mass value="12"/>
    <inertia ixx="0.3" ixy="0" ixz="0" iyy="0.4" iyz="0" izz="0.5"/></inertial></link>
  {links}
  <joint name="tip" type="fixed"><parent link="l3"/><child link="end_effector"/>
    <origin xyz="0.3 0 0"/></joint>
  <link name="end_effector"/>
</robot>
"""
PLANAR_LINK = """
  <joint name="j{i}" type="revolute"><parent link="{parent}"/><child link="l{i}"/>
    <origin xyz="{x} 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
  <link name="l{i}"><inertial><origin xyz="0.15 0 0"/><mass value="{m}"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial></link>"""

# A branched tree: unaligned joint axes, rotated joint origins, a prismatic joint, full inertia
# tensors and an off-centre base.
BRANCHED_URDF = """<?xml version="1.0"?>
<robot name="branched">
  <link name="base"><inertial><origin xyz="0.02 -0.01 0.03" rpy="0.1 0.2 0.3"/><mass value="8"/>
    <inertia ixx="0.2" ixy="0.01" ixz="-0.02" iyy="0.25" iyz="0.015" izz="0.3"/></inertial></link>
  <joint name="a1" type="revolute"><parent link="base"/><child link="a1_link"/>
    <origin xyz="0.2 0.1 -0.05" rpy="0.3 -0.2 0.5"/><axis xyz="0.6 0 0.8"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
  <link name="a1_link"><inertial><origin xyz="0.1 0.02 0" rpy="0 0.4 0"/><mass value="1.5"/>
    <inertia ixx="0.02" ixy="0.002" ixz="0.001" iyy="0.03" iyz="-0.003" izz="0.025"/></inertial></link>
  <joint name="a2" type="prismatic"><parent link="a1_link"/><child link="a2_link"/>
    <origin xyz="0.2 0 0" rpy="0 0 0.7"/><axis xyz="0 1 0"/>
    <limit lower="-0.2" upper="0.2" effort="10" velocity="1"/></joint>
  <link name="a2_link"><inertial><origin xyz="0.05 0 0"/><mass value="0.8"/>
    <inertia ixx="0.005" ixy="0" ixz="0" iyy="0.006" iyz="0" izz="0.007"/></inertial></link>
  <joint name="a3" type="revolute"><parent link="a2_link"/><child link="a3_link"/>
    <origin xyz="0.1 0 0" rpy="-0.5 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
  <link name="a3_link"><inertial><origin xyz="0.04 0 0.01"/><mass value="0.5"/>
    <inertia ixx="0.002" ixy="0" ixz="0.0005" iyy="0.003" iyz="0" izz="0.003"/></inertial></link>
  <joint name="grip" type="fixed"><parent link="a3_link"/><child link="end_effector"/>
    <origin xyz="0.08 0.01 0"/></joint>
  <link name="end_effector"/>
  <joint name="b1" type="revolute"><parent link="base"/><child link="b1_link"/>
    <origin xyz="-0.2 0 0.1" rpy="0 0.3 0"/><axis xyz="1 0 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
  <link name="b1_link"><inertial><origin xyz="0 0.1 0"/><mass value="1.0"/>
    <inertia ixx="0.01" ixy="0.001" ixz="0" iyy="0.012" iyz="0" izz="0.011"/></inertial></link>
</robot>
"""


# ---------------------------------------------------------------------- references and samples
def samples(robot: RobotModel, n: int = N_SAMPLES, seed: int = 0):
    """Random states away from the Euler singularity, inputs inside the actuator limits (or N(0, 1))."""
    rng = np.random.default_rng(seed)
    lay = robot.layout
    bound = np.where(np.isfinite(robot.limits.upper), robot.limits.upper, 1.0)
    for _ in range(n):
        x = np.empty(robot.nx)
        x[lay.position] = rng.uniform(-1, 1, 3)
        x[lay.attitude] = [rng.uniform(-np.pi, np.pi), rng.uniform(-1.2, 1.2), rng.uniform(-np.pi, np.pi)]
        x[lay.joints] = rng.uniform(-1.5, 1.5, robot.n_joints)
        x[lay.rates] = rng.normal(0, 0.3, lay.n_coords)
        yield x, rng.uniform(-1, 1, robot.nu) * bound


def assert_close(actual, expected, tol=1e-9):
    """Agreement to ``tol`` relative to the size of ``expected`` (absolute below 1)."""
    expected = np.asarray(expected, float)
    actual = np.asarray(actual, float).reshape(expected.shape)
    scale = max(1.0, float(np.abs(expected).max()))
    np.testing.assert_allclose(actual, expected, rtol=0, atol=tol * scale)


def write_robot(tmp_path, text: str, name: str) -> RobotModel:
    path = tmp_path / f"{name}.urdf"
    path.write_text(text)
    return RobotModel.from_urdf(path)


def planar_robot(tmp_path) -> RobotModel:
    links = "".join(PLANAR_LINK.format(i=i, parent="base" if i == 1 else f"l{i - 1}",
                                       x=0.25 if i == 1 else 0.3, m=1.0 + 0.5 * i) for i in (1, 2, 3))
    return write_robot(tmp_path, PLANAR_URDF.format(links=links), "planar3")


def check_against_pinocchio(robot: RobotModel, model: SymbolicModel, n: int = N_SAMPLES):
    step, step_jac = model.rk4(H), model.rk4_jacobians(H)
    for x, u in samples(robot, n):
        assert_close(model.f(x, u), robot.f(x, u))
        a, b = model.jacobians(x, u)
        a_ref, b_ref = robot.jacobians(x, u)
        assert_close(a, a_ref)
        assert_close(b, b_ref)
        ad_ref, bd_ref = discretize.rk4_jacobians(robot, x, u, H)
        assert_close(step(x, u), discretize.rk4_step(robot.f, x, u, H))
        ad, bd = step_jac(x, u)
        assert_close(ad, ad_ref)
        assert_close(bd, bd_ref)


# ---------------------------------------------------------------------- agreement with pinocchio
@pytest.mark.parametrize("payload", [0.0, 2.0])
@pytest.mark.parametrize("name", ["astrobee_arm", "astrobee_real"])
def test_shipped_robots_match_pinocchio(name, payload):
    robot = RobotModel.load(name)
    robot.set_payload(payload)
    check_against_pinocchio(robot, SymbolicModel.from_robot(robot))


@pytest.mark.parametrize("name", ["astrobee_arm", "astrobee_real"])
def test_payload_parameter_matches_set_payload(name):
    robot = RobotModel.load(name)
    empty = SymbolicModel.from_robot(robot)          # built without payload, then given one
    robot.set_payload(2.0)
    loaded = empty.with_payload(2.0)
    assert loaded.payload == 2.0
    for x, u in samples(robot, 20, seed=1):
        assert_close(loaded.f(x, u), robot.f(x, u))
        assert_close(empty.f_payload(x, u, 2.0), robot.f(x, u))
        assert_close(loaded.mass_matrix(x), robot.mass_matrix(x))
    # and the payload does change the dynamics (the check above is not vacuous)
    x, u = next(samples(robot, 1, seed=2))
    assert np.abs(np.asarray(empty.f(x, u)).ravel() - robot.f(x, u)).max() > 1e-3


def test_gravity_follows_the_pinocchio_model():
    # RobotModel sets zero gravity (orbit); a ground test bed would not, and the model reads it.
    robot = RobotModel.load("astrobee_arm")
    robot.pin_model.gravity = pin.Motion(np.array([0.0, 0.0, -9.81]), np.zeros(3))
    check_against_pinocchio(robot, SymbolicModel.from_robot(robot), n=20)


def test_planar_three_link_arm(tmp_path):
    robot = planar_robot(tmp_path)
    assert robot.n_joints == 3
    robot.set_payload(1.5)
    check_against_pinocchio(robot, SymbolicModel.from_robot(robot), n=20)


def test_branched_tree_with_unaligned_and_prismatic_joints(tmp_path):
    robot = write_robot(tmp_path, BRANCHED_URDF, "branched")
    kinds = {robot.pin_model.joints[j].shortname() for j in range(2, robot.pin_model.njoints)}
    assert {"JointModelRevoluteUnaligned", "JointModelPY"} <= kinds
    robot.set_payload(0.7)
    model = SymbolicModel.from_robot(robot)
    check_against_pinocchio(robot, model, n=20)
    for x, _ in samples(robot, 5):
        assert_close(model.mass_matrix(x), robot.mass_matrix(x))


def test_rk4_jacobians_equal_casadi_ad_of_the_step():
    # rk4_jacobians integrates the variational equation; CasADi's AD through the step is independent.
    robot = RobotModel.load("astrobee_arm")
    model = SymbolicModel.from_robot(robot)
    step = model.rk4(H)
    x, u = ca.MX.sym("x", robot.nx), ca.MX.sym("u", robot.nu)
    ad = ca.Function("ad", [x, u], [ca.jacobian(step(x, u), x), ca.jacobian(step(x, u), u)])
    for xs, us in samples(robot, 5):
        for mine, theirs in zip(model.rk4_jacobians(H)(xs, us), ad(xs, us)):
            assert_close(mine, theirs, tol=1e-12)


def test_rk4_step_is_small():
    model = SymbolicModel.from_robot(RobotModel.load("astrobee_arm"))
    step = model.rk4(H)
    assert step.is_a("MXFunction") and step.n_instructions() < 100   # four calls of f, not expanded
    assert model.f.n_instructions() < 2000


# ---------------------------------------------------------------------- errors
def helical_robot() -> RobotModel:
    model = pin.Model()
    root = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "root")
    model.appendBodyToJoint(root, pin.Inertia(5.0, np.zeros(3), np.eye(3) * 0.1), pin.SE3.Identity())
    screw = model.addJoint(root, pin.JointModelHZ(0.05), pin.SE3.Identity(), "screw")
    model.appendBodyToJoint(screw, pin.Inertia(1.0, np.zeros(3), np.eye(3) * 0.01), pin.SE3.Identity())
    model.addFrame(pin.Frame("end_effector", screw, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    return RobotModel(model, name="screw_robot")


def test_unsupported_joint_is_a_model_error():
    with pytest.raises(ModelError, match="screw.*JointModelHZ"):
        SymbolicModel.from_robot(helical_robot())


@pytest.mark.parametrize("mass", [-1.0, float("nan")])
def test_bad_payload(mass):
    model = SymbolicModel.from_robot(RobotModel.load("astrobee_arm"))
    with pytest.raises(InputError, match="payload"):
        model.with_payload(mass)


@pytest.mark.parametrize("h", [0.0, -0.1, float("inf")])
def test_bad_step(h):
    model = SymbolicModel.from_robot(RobotModel.load("astrobee_arm"))
    with pytest.raises(InputError, match="RK4"):
        model.rk4(h)


# ---------------------------------------------------------------------- compiled variant
@pytest.fixture(scope="module")
def arm():
    robot = RobotModel.load("astrobee_arm")
    return robot, SymbolicModel.from_robot(robot)


@pytest.mark.compiler     # skipped by conftest.py when there is no gcc/cc
def test_compiled_f_matches_interpreted(arm, tmp_path, caplog):
    robot, model = arm
    with caplog.at_level(logging.INFO, logger="ompl_lqr.codegen"):
        (fc,) = codegen.compile_functions([model.f], name="f_test", cache_dir=tmp_path)
    assert codegen.is_compiled(fc)
    assert "compiling libf_test.so" in caplog.text
    for x, u in samples(robot):
        assert_close(fc(x, u), model.f(x, u), tol=1e-12)
    # a second request loads the cached library without compiling again
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="ompl_lqr.codegen"):
        (again,) = codegen.compile_functions([model.f], name="f_test", cache_dir=tmp_path)
    assert codegen.is_compiled(again) and "compiling" not in caplog.text
    # a changed model (another payload) has other C source, hence another library
    codegen.compile_functions([model.with_payload(1.0).f], name="f_test", cache_dir=tmp_path)
    assert len(list(tmp_path.glob("*/libf_test.so"))) == 2


@pytest.mark.compiler     # skipped by conftest.py when there is no gcc/cc
def test_compiled_rk4_and_its_jacobians(arm, tmp_path):
    robot, model = arm
    step, jac = model.compiled_rk4(H, cache_dir=tmp_path)
    assert codegen.is_compiled(step) and codegen.is_compiled(jac)
    x_sym, u_sym = ca.MX.sym("x", robot.nx), ca.MX.sym("u", robot.nu)
    through_library = ca.Function("d", [x_sym, u_sym], [ca.jacobian(step(x_sym, u_sym), x_sym)])
    for x, u in samples(robot, 10):
        assert_close(step(x, u), model.rk4(H)(x, u), tol=1e-12)
        a, b = jac(x, u)
        a_ref, b_ref = model.rk4_jacobians(H)(x, u)
        assert_close(a, a_ref, tol=1e-12)
        assert_close(b, b_ref, tol=1e-12)
        assert_close(through_library(x, u), a_ref, tol=1e-12)   # external F finds jac_F


def test_no_compiler_falls_back(arm, tmp_path, monkeypatch, caplog):
    _, model = arm
    monkeypatch.setattr(codegen, "find_compiler", lambda: None)
    with caplog.at_level(logging.WARNING, logger="ompl_lqr.codegen"):
        (fun,) = codegen.compile_functions([model.f], cache_dir=tmp_path)
    assert fun is model.f and "no C compiler" in caplog.text
    assert not list(tmp_path.iterdir())


def test_failed_compile_falls_back(arm, tmp_path, caplog):
    _, model = arm
    with caplog.at_level(logging.WARNING, logger="ompl_lqr.codegen"):
        (fun,) = codegen.compile_functions([model.f], cache_dir=tmp_path, compiler=str(tmp_path / "no-gcc"))
    assert fun is model.f and "failed" in caplog.text


def test_cache_folder_from_environment(monkeypatch, tmp_path):
    monkeypatch.setenv(codegen.CACHE_ENV, str(tmp_path))
    assert codegen.cache_root() == tmp_path
    monkeypatch.delenv(codegen.CACHE_ENV)
    assert codegen.cache_root().parts[-3:] == (".cache", "ompl-lqr", "codegen")
