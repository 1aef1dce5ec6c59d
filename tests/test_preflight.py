"""A scenario's per-leg settings are checked when it is loaded, before any leg flies."""
from __future__ import annotations

import pytest

from ompl_lqr.errors import SceneError
from ompl_lqr.mission.scenario import Scenario


@pytest.fixture(scope="module")
def doc():
    return Scenario.load().to_dict()


def with_settings(doc, section: str, **values) -> dict:
    new = {**doc, section: {**doc[section], **values}}
    return new


def test_the_shipped_scenario_passes(doc):
    assert Scenario.from_dict(doc).planner.name == doc["planner"]["name"]


@pytest.mark.parametrize("section,values,field,message", [
    ("planner", {"name": "no_such_planner"}, "planner.name", "unknown planner"),
    ("controller", {"name": "pid"}, "controller.name", "unknown controller"),
    ("planner", {"options": {"params": {"goal_bias": "abc"}}}, "planner.options.params.goal_bias", "a number"),
    ("planner", {"options": {"params": {"dt": -1}}}, "planner.options.params.dt", "> 0"),
    ("planner", {"options": {"params": {"wheels": 3}}}, "planner.options.params.wheels", r"not an LQR-RRT\* parameter"),
    ("planner", {"options": {"params": []}}, "planner.options.params", "mapping"),
    ("planner", {"options": {"speed": 3}}, "planner.options.speed", "unknown option"),
    ("planner", {"options": {"problem": {"goal_metric": "manhattan"}}}, "planner.options.problem.goal_metric", "one of"),
    ("planner", {"options": {"problem": {"goal_tolerance": 0}}}, "planner.options.problem.goal_tolerance", "> 0"),
    ("planner", {"options": {"problem": {"planned": "all"}}}, "planner.options.problem.planned", "problem option"),
    ("planner", {"options": {"problem": {"steer_steps": 0}}}, "planner.options.problem.steer_steps", ">= 1"),
    ("planner", {"name": "rrtstar", "options": {"params": {"goal_bias": -0.5}}}, "planner.options.params.goal_bias",
     "declared range"),
])
def test_bad_leg_settings_are_refused_at_load(doc, section, values, field, message):
    with pytest.raises(SceneError, match=message) as err:
        Scenario.from_dict(with_settings(doc, section, **values), "test.yaml")
    assert err.value.field == field and "(in test.yaml)" in str(err.value)


def test_command_line_overrides_are_checked_too():
    with pytest.raises(SceneError, match="command-line overrides") as err:
        Scenario.load().with_overrides(controller="pid")
    assert err.value.field == "controller.name"
