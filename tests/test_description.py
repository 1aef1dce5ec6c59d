"""A robot's YAML description: typed fields, required limits (or an explicit 'unlimited')."""
from __future__ import annotations

import logging

import numpy as np
import pytest
import yaml

from ompl_lqr import resources
from ompl_lqr.errors import InputError, RobotFileError
from ompl_lqr.model import RobotModel
from ompl_lqr.model.description import RobotDescription


def description(tmp_path, **changes):
    doc = yaml.safe_load(resources.robot_file("astrobee_arm").read_text())
    doc["urdf"] = str(resources.robot_file("astrobee_arm").with_suffix(".urdf"))
    for key, value in changes.items():
        if value is None:
            doc.pop(key)
        else:
            doc[key] = value
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def test_shipped_descriptions_load():
    for name in ("astrobee_arm", "astrobee_real"):
        desc = RobotDescription.from_yaml(resources.robot_file(name))
        assert desc.name == name and desc.urdf.is_file() and set(desc.limits) == {"force", "torque", "joint_torque"}


@pytest.mark.parametrize("changes,field,message", [
    ({"limits": {"force": "abc"}}, "limits.force", "finite and > 0"),
    ({"limits": {"force": [1.0, -1.0, 1.0]}}, "limits.force", "finite and > 0"),
    ({"limits": {"force": [1.0, True, 1.0]}}, "limits.force", "finite and > 0"),
    ({"limits": {"thrust": 1.0}}, "limits.thrust", "unknown limit group"),
    ({"limits": [1, 2]}, "limits", "must be a mapping"),
    ({"limits": None}, "limits", "missing"),
    ({"collision_radius": -3}, "collision_radius", ">= 0"),
    ({"collision_radius": "big"}, "collision_radius", ">= 0"),
    ({"collision_radius": float("inf")}, "collision_radius", ">= 0"),
    ({"end_effector": 5}, "end_effector", "text"),
    ({"urdf": "nowhere.urdf"}, "urdf", "no such file"),
    ({"urdf": None}, "urdf", "missing"),
    ({"wheels": 4}, "wheels", "unknown field"),
])
def test_bad_fields_name_the_file_and_field(tmp_path, changes, field, message):
    with pytest.raises(RobotFileError, match=message) as err:
        RobotDescription.from_yaml(description(tmp_path, **changes))
    assert err.value.field == f"robot.yaml: {field}"


def test_explicit_unlimited_and_partial_limits(tmp_path):
    robot = RobotModel.load(description(tmp_path, limits="unlimited"))
    assert np.all(np.isinf(robot.limits.upper))
    robot = RobotModel.load(description(tmp_path, limits={"force": 2.0}))
    assert np.allclose(robot.limits.upper[:3], 2.0) and np.all(np.isinf(robot.limits.upper[3:]))
    with pytest.raises(RobotFileError, match="needs 2 values"):
        RobotModel.load(description(tmp_path, limits={"joint_torque": [1.0, 1.0, 1.0]}))


def test_a_bare_urdf_warns_that_it_has_no_limits(caplog):
    with caplog.at_level(logging.WARNING):
        robot = RobotModel.load(resources.robot_file("astrobee_arm").with_suffix(".urdf"))
    assert np.all(np.isinf(robot.limits.upper))
    assert "unlimited actuators" in caplog.text


def test_collision_radius_is_checked_by_the_constructor_too():
    with pytest.raises(InputError, match="collision_radius"):
        RobotModel.from_urdf(resources.robot_file("astrobee_arm").with_suffix(".urdf"), collision_radius=-1.0)
