"""The assembly scenario: the shipped file, its geometry (reach poses), validation errors."""
from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml

from ompl_lqr import resources
from ompl_lqr.errors import InputError, SceneError
from ompl_lqr.mission.scenario import Scenario
from ompl_lqr.scene import pyramid_layout


@pytest.fixture(scope="module")
def doc() -> dict:
    return yaml.safe_load(resources.scene_file("pyramid_assembly").read_text())


def test_default_scenario_is_the_paper_pyramid(astrobee):
    sc = Scenario.load()
    assert sc.name == "pyramid_assembly"
    targets = sc.targets()
    assert targets.shape == (10, 3)
    assert np.bincount(sc.layers()).tolist() == [6, 3, 1]
    helper = pyramid_layout(sc.structure.base_center, sc.structure.spacing, 3)
    np.testing.assert_allclose(np.sort(targets, axis=0), np.sort(helper, axis=0))   # same parts, reordered
    assert np.all(np.diff(targets[:, 2]) >= -1e-12)                                  # bottom layer first
    assert sc.arm.grasp[0] == pytest.approx(np.pi / 4, abs=1e-6)


def test_reach_poses_put_the_end_effector_on_the_part(astrobee):
    sc = Scenario.load()
    tasks = sc.tasks(astrobee)
    keep = sc.initial_keepouts()
    for task in tasks:
        np.testing.assert_allclose(astrobee.end_effector_position(task.place_state), task.target, atol=1e-9)
        np.testing.assert_allclose(astrobee.end_effector_position(task.pick_state), task.pickup, atol=1e-9)
        lay = astrobee.layout
        for x in (task.pick_state, task.place_state):
            assert x[lay.attitude][:2].tolist() == [0.0, 0.0]          # roll = pitch = 0
            assert keep.is_free(x[lay.position])                       # clear of every earlier part
        after = keep.with_part(task.target, sc.part.matrix())
        assert not after.is_free(task.place_state[lay.position])       # why the robot must back off
        assert after.is_free(task.retreat_state[lay.position])
        keep = after


def test_far_parts_first_and_no_turning(astrobee):
    sc = Scenario.load()
    arm = np.array([-np.cos(sc.approach.yaw), -np.sin(sc.approach.yaw), 0.0])
    layers = sc.layers()
    reach = sc.targets() @ arm
    for layer in set(layers):
        assert np.all(np.diff(reach[layers == layer]) <= 1e-9)       # farthest along the arm first
    yaw = astrobee.layout.attitude.start + 2
    for task in sc.tasks(astrobee):     # this layout needs no turn: every pose keeps the preferred heading
        for x in (task.pick_state, task.place_state, task.retreat_state):
            assert x[yaw] == pytest.approx(sc.approach.yaw, abs=1e-9)
    as_given = Scenario.from_dict({**sc.to_dict(), "approach": {**sc.to_dict()["approach"], "order": "as_given"}})
    np.testing.assert_allclose(as_given.targets(), pyramid_layout(sc.structure.base_center, sc.structure.spacing, 3))


def test_overrides(astrobee):
    sc = Scenario.load().with_overrides(parts=2, planner="rrtconnect", controller="lqr", time_per_leg=0.5)
    assert len(sc.targets()) == 2 and sc.structure.layout == "explicit"
    np.testing.assert_allclose(sc.targets(), Scenario.load().targets()[:2])
    assert (sc.planner.name, sc.controller.name, sc.planner.time_per_leg) == ("rrtconnect", "lqr", 0.5)
    with pytest.raises(InputError) as err:
        Scenario.load().with_overrides(parts=11)
    assert err.value.field == "--parts"


def _bad(doc, path, value):
    d = copy.deepcopy(doc)
    *head, last = path
    node = d
    for key in head:
        node = node[key]
    node[last] = value
    return d


@pytest.mark.parametrize("path, value, field, shown", [
    (("part", "semi_axes"), [0.1, -0.1, 0.1], "part.semi_axes[1]", "-0.1"),
    (("safety_factor",), 0.5, "safety_factor", "0.5"),
    (("robot",), "no_such_robot", "robot", "no_such_robot"),
    (("structure", "levels"), 0, "structure.levels", "got 0"),
    (("controller", "dt"), 0.0, "controller.dt", "0.0"),
    (("printer", "size"), "big", "printer.size", "big"),
    (("start", "position"), [0.0, 0.0], "start.position", "[0.0, 0.0]"),
    (("bounds", "attitude"), {"low": [-3, -1.6, -3], "high": [3, 1.0, 3]}, "bounds.attitude", "pitch"),
])
def test_schema_errors_name_the_field_and_value(doc, path, value, field, shown):
    with pytest.raises(SceneError) as err:
        Scenario.from_dict(_bad(doc, path, value))
    assert err.value.field.startswith(field)
    assert shown in str(err.value)


def test_unknown_keys_are_rejected(doc):
    d = copy.deepcopy(doc)
    d["planner"]["tme_per_leg"] = 3
    with pytest.raises(SceneError) as err:
        Scenario.from_dict(d)
    assert err.value.field == "planner.tme_per_leg"


def test_geometry_errors(doc, astrobee):
    overlapping = _bad(doc, ("structure", "spacing"), 0.15)     # parts of radius 0.1 overlap
    with pytest.raises(SceneError) as err:
        Scenario.from_dict(overlapping).tasks(astrobee)
    assert err.value.field.startswith("structure.parts[")
    in_printer = _bad(doc, ("printer", "pickup"), [0.0, 0.4, 0.0])
    with pytest.raises(SceneError) as err:
        Scenario.from_dict(in_printer).tasks(astrobee)
    assert err.value.field == "printer.pickup"
    start_inside = _bad(doc, ("start", "position"), [0.0, 0.5, 0.3])
    with pytest.raises(SceneError) as err:
        Scenario.from_dict(start_inside).start_state(astrobee)
    assert err.value.field == "start.position" and "printer" in str(err.value)
    explicit = _bad(doc, ("structure",), {"layout": "explicit"})
    with pytest.raises(SceneError) as err:
        Scenario.from_dict(explicit)
    assert err.value.field == "structure"


def test_file_errors(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed")
    with pytest.raises(SceneError) as err:
        Scenario.from_yaml(bad)
    assert err.value.field == "scenario"
    with pytest.raises(SceneError):
        Scenario.load(tmp_path / "missing.yaml")
    with pytest.raises(SceneError):
        Scenario.load("no_such_scenario")
