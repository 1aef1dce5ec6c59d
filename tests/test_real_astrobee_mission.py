"""The 10-part mission on the real Astrobee (data/scenes/pyramid_assembly_real.yaml, robot
astrobee_real): the paper's mission with only the robot and its limits changed, every part
reachable, the arm moves within the arm's joint rate limit, and one part flown end to end."""
import numpy as np
import pytest

from ompl_lqr import RobotModel
from ompl_lqr.mission.assembly import AssemblyMission
from ompl_lqr.mission.legs import manipulation_reference
from ompl_lqr.mission.scenario import Scenario
from ompl_lqr.trajectory import Trajectory

REAL = "pyramid_assembly_real"


@pytest.fixture(scope="module")
def real() -> RobotModel:
    return RobotModel.load("astrobee_real")


def _differences(a: dict, b: dict, prefix: str = "") -> set[str]:
    out = set()
    for key in a.keys() | b.keys():
        x, y = a.get(key), b.get(key)
        if isinstance(x, dict) and isinstance(y, dict):
            out |= _differences(x, y, f"{prefix}{key}.")
        elif x != y:
            out.add(prefix + key)
    return out


def test_real_scenario_is_the_paper_mission_with_the_real_robot():
    paper, real = Scenario.load(), Scenario.load(REAL)
    assert real.robot == "astrobee_real" and paper.robot == "astrobee_arm"
    assert _differences(paper.to_dict(), real.to_dict()) == {"name", "description", "robot", "arm.move_time"}
    assert len(real.targets()) == 10


def test_every_part_is_reachable_and_the_grasp_offset_is_the_paper_models(real):
    sc = Scenario.load(REAL)
    tasks = sc.tasks(real)                      # raises SceneError naming the part if a pose is blocked
    assert len(tasks) == 10
    paper = RobotModel.load("astrobee_arm")
    grasp = np.asarray(sc.arm.grasp)
    # same kinematic chain (docs/model.md): the same end-effector offset, so the same base poses
    np.testing.assert_allclose(real.end_effector_position(real.hover_state(joints=grasp)),
                               paper.end_effector_position(paper.hover_state(joints=grasp)), atol=1e-12)
    for task in tasks:
        np.testing.assert_allclose(real.end_effector_position(task.place_state), task.target, atol=1e-9)


def test_arm_moves_stay_within_the_joint_rate_limit(real):
    limit = real.pin_model.velocityLimit[6:]    # the URDF's 0.12 rad/s (macro_perching_arm.urdf.xacro)
    assert np.allclose(limit, 0.12)
    for name, within in ((REAL, True), ("pyramid_assembly", False)):   # the paper's 2 s move is faster
        sc = Scenario.load(name)
        start = real.hover_state(joints=sc.arm.retract)
        goal = real.hover_state(joints=sc.arm.grasp)
        ref = manipulation_reference(real, start, goal, sc.arm.move_time, sc.controller.dt)
        peak = np.abs(ref.x[:, real.layout.joint_rates]).max()
        assert (peak <= limit.min()) == within, (name, peak)


@pytest.mark.slow
def test_one_part_flown_on_the_real_robot(tmp_path, real):
    """One part, four legs, with the LTV-MPC (no code generation, so the test needs no compiler):
    complete, every leg clear, placed within tolerance, joint rates within the arm's limit, inputs
    within the flight software's limits."""
    sc = Scenario.load(REAL).with_overrides(parts=1, controller="ltv-mpc", time_per_leg=0.6)
    result = AssemblyMission(sc, tmp_path, robot=real, seed=2, progress=False).run()
    assert result.status == "complete", [leg.reason for leg in result.legs]
    assert [leg.kind for leg in result.legs] == ["to_printer", "grasp", "to_place", "release"]
    lay = real.layout
    for leg in result.legs:
        assert leg.status == "ok" and leg.clearance["clear"] and leg.clearance["min_clearance_m"] > 0
        flown = Trajectory.load(tmp_path / leg.files["flown"])
        assert np.abs(flown.x[:, lay.joint_rates]).max() <= 0.12 + 0.01
        assert (np.abs(flown.u) <= real.limits.upper + 1e-9).all()
    place = result.legs[2]
    assert place.placement_error_m <= sc.checks.placement_tolerance
    assert real.payload == 0.0
