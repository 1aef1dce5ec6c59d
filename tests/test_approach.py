"""Per-part approaches (mission/approach.py): level by default, ``approach: up`` / ``down`` pitch
the base to +-pi/2 (so3 scenarios only), the back-off, the schema's errors."""
from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml

from ompl_lqr import resources
from ompl_lqr.errors import SceneError
from ompl_lqr.mission.scenario import Scenario
from ompl_lqr.model import RobotModel


@pytest.fixture(scope="module")
def doc() -> dict:
    return yaml.safe_load(resources.scene_file("reach_up_assembly").read_text())


@pytest.fixture(scope="module")
def so3_robot() -> RobotModel:
    return RobotModel.load("astrobee_arm", attitude="so3")


def _with_approach(doc, approach, **top):
    doc = copy.deepcopy(doc)
    doc["structure"]["parts"][0]["approach"] = approach
    return {**doc, **top}


def test_up_puts_the_arm_straight_up_below_the_part(doc, so3_robot):
    """approach: up: the base pitched by +pi/2 exactly (yaw free), the end-effector on the part,
    the base below it; the back-off goes straight away from the part (down), not horizontally."""
    sc = Scenario.from_dict(doc)
    assert sc.approach_pitches().tolist() == [pytest.approx(np.pi / 2), 0.0]
    up, level = sc.tasks(so3_robot)
    R = so3_robot.rotation(up.place_state)
    assert R[2, 0] == pytest.approx(-1.0, abs=1e-12)                # Ry(pi/2): body -x (the arm) is world +z
    np.testing.assert_allclose(R @ [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], atol=1e-9)
    np.testing.assert_allclose(so3_robot.end_effector_position(up.place_state), up.target, atol=1e-9)
    pos = so3_robot.layout.position
    base, retreat = up.place_state[pos], up.retreat_state[pos]
    assert base[2] < up.target[2] - 0.2
    away = (base - up.target) / np.linalg.norm(base - up.target)
    np.testing.assert_allclose(retreat - base, sc.approach.retreat * away, atol=1e-12)
    np.testing.assert_allclose(so3_robot.rotation(up.retreat_state), R, atol=1e-12)
    assert so3_robot.rotation(level.place_state)[2, 0] == pytest.approx(0.0, abs=1e-12)   # the other part: level
    np.testing.assert_allclose(so3_robot.end_effector_position(level.place_state), level.target, atol=1e-9)
    for task in (up, level):                                          # picked up level, at the printer
        assert so3_robot.rotation(task.pick_state)[2, 0] == pytest.approx(0.0, abs=1e-12)


def test_the_ceiling_part_needs_the_up_approach(doc):
    """No level pose reaches part 0 (the base would be above bounds.position): a typed error naming it."""
    with pytest.raises(SceneError) as err:
        Scenario.from_dict(_with_approach(doc, "level")).tasks(RobotModel.load("astrobee_arm", attitude="so3"))
    assert err.value.field == "structure.parts[0]" and "inside bounds.position" in str(err.value)


def test_down_puts_the_base_above(doc, so3_robot):
    moved = _with_approach(doc, "down")
    moved["structure"]["parts"] = [{"center": [1.0, 0.3, 0.0], "approach": "down"}]
    task = Scenario.from_dict(moved).tasks(so3_robot)[0]
    R = so3_robot.rotation(task.place_state)
    np.testing.assert_allclose(R @ [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0], atol=1e-9)
    assert task.place_state[2] > task.target[2] + 0.2
    np.testing.assert_allclose(so3_robot.end_effector_position(task.place_state), task.target, atol=1e-9)


def test_euler_scenario_refuses_a_pitched_approach(doc):
    with pytest.raises(SceneError) as err:
        Scenario.from_dict({**doc, "attitude_form": "euler"})
    assert err.value.field == "structure.parts[0].approach" and err.value.value == "up"
    assert "attitude_form: so3" in str(err.value)


@pytest.mark.parametrize("bad", ["sideways", 1.57, None])
def test_bad_approach_values_name_the_field(doc, bad):
    with pytest.raises(SceneError) as err:
        Scenario.from_dict(_with_approach(doc, bad))
    assert err.value.field.startswith("structure.parts[0]") and "approach" in err.value.field


def test_entries_round_trip_and_survive_overrides(doc):
    """A level entry is written back as its plain centre (files without approaches unchanged); the
    pitched one keeps its approach through to_dict, --parts and a reload."""
    sc = Scenario.from_dict(doc)
    assert sc.to_dict()["structure"]["parts"] == [{"center": [1.0, 0.3, 0.8], "approach": "up"}, [1.0, 0.3, -0.2]]
    assert Scenario.from_dict(sc.to_dict()) == sc
    one = sc.with_overrides(parts=1)
    assert one.approach_pitches().tolist() == [pytest.approx(np.pi / 2)]
    pyramid = Scenario.load()
    assert pyramid.approach_pitches().tolist() == [0.0] * 10
    assert pyramid.with_overrides(parts=2).to_dict()["structure"]["parts"] == pyramid.targets()[:2].tolist()


def test_the_pose_is_one_the_controllers_can_reach(doc, so3_robot):
    """The MPCs hold the printer cube as its enclosing ellipsoid. A part beside the printer whose
    nearest yaw would put the base inside that ellipsoid (value -0.19 before the check: the robot
    stopped ~5 cm short and released the part off target) gets another yaw, still clear for the
    planners and outside the controllers' ellipsoid."""
    moved = copy.deepcopy(doc)
    moved["structure"]["parts"][1] = [0.6, 0.9, 0.0]
    sc = Scenario.from_dict(moved)
    task = sc.tasks(so3_robot)[1]
    base = task.place_state[so3_robot.layout.position]
    assert sc.initial_keepouts().as_ellipsoids().values(base[None]).min() >= 0.0
    assert sc.initial_keepouts(margin=sc.planning_margin).clearance(base) > 0.0
    np.testing.assert_allclose(so3_robot.end_effector_position(task.place_state), task.target, atol=1e-9)


def test_a_part_only_reachable_inside_the_controllers_keepout_is_refused(doc, so3_robot):
    """Next to the printer's face every planner-clear yaw is inside the enclosing ellipsoid: a typed
    error naming the part, not a mission that places it centimetres off."""
    moved = copy.deepcopy(doc)
    moved["structure"]["parts"][1] = [0.45, 0.5, 0.0]
    with pytest.raises(SceneError) as err:
        Scenario.from_dict(moved).tasks(so3_robot)
    assert err.value.field == "structure.parts[1]" and "enclosing ellipsoid" in str(err.value)
