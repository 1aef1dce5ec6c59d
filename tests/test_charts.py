"""An so3 mission's attitude charts (mission/charts.py): each leg re-centred half-way, states moved
between the mission chart and the leg's without changing the rotation; Euler passes through."""
from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml

from ompl_lqr import resources
from ompl_lqr.errors import SceneError
from ompl_lqr.mission.charts import LegCharts
from ompl_lqr.mission.scenario import Scenario
from ompl_lqr.model import RobotModel, so3
from ompl_lqr.model.rotations import rotation
from ompl_lqr.trajectory import Trajectory


def _mission_state(robot, position, rpy):
    """A rest state in the mission chart (C = I: the world rotation vector)."""
    return robot.hover_state(position, so3.log3(rotation(np.array(rpy))), [0.2, -0.1])


def test_a_leg_chart_is_centred_half_way_and_keeps_every_rotation():
    robot, plant = (RobotModel.load("astrobee_arm", attitude="so3") for _ in range(2))
    charts = LegCharts(robot, plant)
    np.testing.assert_array_equal(robot.chart_centre, np.eye(3))
    level = _mission_state(robot, [0.1, 0.2, 0.3], [0.0, 0.0, -np.pi / 2])
    up = _mission_state(robot, [1.0, 0.2, 0.5], [0.0, np.pi / 2, -np.pi / 2])
    x, goal = charts.enter(level, up)
    np.testing.assert_array_equal(plant.chart_centre, robot.chart_centre)      # the plant follows
    half = so3.geodesic(rotation(np.array([0.0, 0.0, -np.pi / 2])), rotation(np.array([0.0, np.pi / 2, -np.pi / 2])),
                        [0.5], [0.0], [0.0])[0][0]
    np.testing.assert_allclose(robot.chart_centre, half, atol=1e-12)
    np.testing.assert_allclose(robot.rotation(x), so3.exp3(level[3:6]), atol=1e-12)
    np.testing.assert_allclose(robot.rotation(goal), so3.exp3(up[3:6]), atol=1e-12)
    for state in (x, goal):                                   # a quarter turn each side
        assert np.linalg.norm(state[3:6]) == pytest.approx(np.pi / 4, abs=1e-9)
    for state, original in ((x, level), (goal, up)):
        np.testing.assert_array_equal(np.delete(state, [3, 4, 5]), np.delete(original, [3, 4, 5]))
        np.testing.assert_allclose(charts.leave(state), original, atol=1e-12)
    np.testing.assert_allclose(charts.in_leg(up), goal, atol=1e-12)
    pose = charts.scene_pose(goal)
    np.testing.assert_allclose(pose["attitude"]["rotation_vector"], up[3:6], atol=1e-12)
    assert pose["attitude_rate"] == [0.0, 0.0, 0.0] and charts.start(goal)["start"] is goal


def test_a_flown_trajectory_records_its_chart_and_a_resume_re_enters_it():
    robot = RobotModel.load("astrobee_arm", attitude="so3")
    charts = LegCharts(robot)
    charts.enter(_mission_state(robot, [0, 0, 0], [0, 0, 0]), _mission_state(robot, [1, 0, 0], [0, 1.2, 0]))
    centre = robot.chart_centre.copy()
    flown = Trajectory(np.array([0.0, 1.0]), np.zeros((2, robot.nx)), np.zeros((2, robot.nu)), {"kind": "flown"})
    charts.stamp(flown)
    charts.stamp(None)                                        # (no simulation log: nothing to stamp)
    charts.enter(_mission_state(robot, [0, 0, 0], [0, 0, 0]), _mission_state(robot, [0, 0, 0], [0, 0, 0]))
    assert np.allclose(robot.chart_centre, np.eye(3))
    charts.use(flown)
    np.testing.assert_array_equal(robot.chart_centre, centre)


def test_euler_missions_pass_through(astrobee):
    charts = LegCharts(astrobee)
    x, goal = astrobee.hover_state([0, 0, 0], [0.1, 0.2, 0.3]), astrobee.hover_state([1, 0, 0])
    assert charts.enter(x, goal) == (x, goal) and charts.leave(x) is x and charts.in_leg(x) is x
    assert charts.start(x) == {}
    assert charts.scene_pose(x)["attitude"] == [0.1, 0.2, 0.3]
    flown = Trajectory(np.array([0.0, 1.0]), np.zeros((2, astrobee.nx)), np.zeros((2, astrobee.nu)), {})
    charts.stamp(flown)
    assert "chart_centre" not in flown.meta


def test_so3_scenarios_refuse_in_flight_replanning():
    doc = yaml.safe_load(resources.scene_file("reach_up_assembly").read_text())
    pyramid = yaml.safe_load(resources.scene_file("pyramid_replan").read_text())
    with pytest.raises(SceneError) as err:
        Scenario.from_dict({**copy.deepcopy(doc), "events": pyramid["events"]})
    assert err.value.field == "events" and "Euler form only" in str(err.value)


def test_the_timeline_copy_is_in_the_mission_chart_and_continuous():
    """in_mission: the same rotations with the robot back at C = I, and a turn past pi stays on one
    branch (no 2 pi jump for the replay to interpolate across)."""
    robot = RobotModel.load("astrobee_arm", attitude="so3")
    charts = LegCharts(robot)
    start = _mission_state(robot, [0, 0, 0], [0.0, 0.0, 0.0])
    turned = _mission_state(robot, [0, 0, 0], [0.0, 0.0, 0.6 * np.pi])
    x0, _ = charts.enter(start, turned)
    angles = np.linspace(0.0, 1.2 * np.pi, 25)                 # past pi about z, in the leg's chart
    xs = np.repeat(x0[None], len(angles), axis=0)
    for k, a in enumerate(angles):
        xs[k, 3:6] = robot.attitude_coordinates(so3.exp3(np.array([0.0, 0.0, a])))
    leg = Trajectory(np.arange(len(angles), dtype=float), xs, np.zeros((len(angles), robot.nu)), {"kind": "flown"})
    rotations = [robot.rotation(x) for x in leg.x]
    mission = charts.in_mission(leg)
    charts.reset()
    np.testing.assert_array_equal(robot.chart_centre, np.eye(3))
    for x, R in zip(mission.x, rotations):
        np.testing.assert_allclose(robot.rotation(x), R, atol=1e-12)
    assert np.abs(np.diff(mission.x[:, 5])).max() < 0.2          # continuous through pi
    np.testing.assert_allclose(mission.x[-1, 3:6], [0.0, 0.0, 1.2 * np.pi], atol=1e-9)
    np.testing.assert_array_equal(mission.x[:, :3], leg.x[:, :3])


@pytest.mark.parametrize("yaw", [0.3, -1.570796, 2.9])
def test_a_leg_scene_keeps_an_arm_up_goal_exactly(yaw):
    """The leg's scene file stores the goal as roll/pitch/yaw: at pitch = pi/2 exactly (gimbal lock)
    the stored angles still give the goal's rotation, so the planner's goal is the task's pose."""
    from ompl_lqr.scene.scene import Pose

    robot = RobotModel.load("astrobee_arm", attitude="so3")
    charts = LegCharts(robot)
    up = _mission_state(robot, [1.0, 0.2, 0.5], [0.0, np.pi / 2, yaw])
    _, goal = charts.enter(_mission_state(robot, [0, 0, 0], [0.0, 0.0, yaw]), up)
    pose = Pose(**charts.scene_pose(goal))
    np.testing.assert_allclose(rotation(np.array(pose.attitude)), robot.rotation(goal), atol=1e-12)
