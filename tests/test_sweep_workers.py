"""Sweep workers: warm controllers kept per robot model, the seeded leg planner, one real run."""
import numpy as np
import pytest

import ompl_lqr.control as control
from ompl_lqr.mission import legs
from ompl_lqr.mission.scenario import Scenario
from ompl_lqr.model import ActuatorLimits, RobotModel
from ompl_lqr.sweep.design import Design
from ompl_lqr.sweep.spec import SweepSpec
from ompl_lqr.sweep.workers import MissionWorker, WarmControllers, model_key, plan_leg_seeded

BASE = Scenario.load("pyramid_assembly").to_dict()


def _design(**fields) -> Design:
    return Design(SweepSpec.from_dict({"name": "w", "base": "pyramid_assembly", **fields}), BASE)


def test_model_key_ignores_the_payload_and_sees_the_model():
    robot = RobotModel.load("astrobee_arm")
    key = model_key(robot)
    robot.set_payload(2.0)
    assert model_key(robot) == key
    robot.set_payload(0.0)
    other = RobotModel.load("astrobee_arm")
    other.pin_model.inertias[1].mass = other.pin_model.inertias[1].mass * 1.2
    assert model_key(other) != key
    other = RobotModel.load("astrobee_arm")
    other.limits = ActuatorLimits(other.limits.lower * 0.5, other.limits.upper * 0.5)
    assert model_key(other) != key
    assert model_key(RobotModel.load("astrobee_arm", attitude="so3")) != key     # another state: never shared


class _Fake:
    built = 0

    def __init__(self):
        _Fake.built += 1
        self.keepouts = None

    def set_keepouts(self, keepouts):
        self.keepouts = keepouts


def test_prepare_builds_a_controller_once_for_every_run(monkeypatch):
    monkeypatch.setattr(control, "make_controller", lambda *a, **k: _Fake())
    _Fake.built = 0
    worker = MissionWorker(_design(set={"parts": 2}, repeat=3))
    for run in worker.design.runs():
        worker.prepare(run)
    assert _Fake.built == 2    # payload 0 and the part's mass (a fake without payload_is_parameter)
    robot = worker.robots["astrobee_arm", "euler"]
    assert robot.payload == 0.0
    scenario = Scenario.load("pyramid_assembly")
    controller, reused = worker.controllers.view(3).get(robot, scenario.initial_keepouts(), scenario.controller)
    assert isinstance(controller, _Fake) and reused and _Fake.built == 2
    heavier = RobotModel.load("astrobee_arm")
    heavier.pin_model.inertias[1].mass *= 1.1
    warm, settings = worker.controllers, scenario.controller
    assert WarmControllers().pool(heavier, 3, settings) is not warm.pool(robot, 3, settings)
    # other settings (a horizon grid, the guard off) get their own controllers, never the first run's
    longer = settings.model_copy(update={"horizon": settings.horizon + 5})
    assert warm.pool(robot, 3, longer) is not warm.pool(robot, 3, settings)
    assert warm.pool(robot, 3, settings.model_copy()) is warm.pool(robot, 3, settings)


def test_the_seeded_planner_seeds_only_our_planner_and_only_when_unset(monkeypatch):
    seen = []
    starts = []
    monkeypatch.setattr(legs, "plan_leg", lambda robot, scene, settings, *, seed, start_time=0.0:
                        seen.append(settings) or starts.append(start_time) or "planned")
    base = Scenario.load("pyramid_assembly").planner
    assert plan_leg_seeded(None, None, base, seed=1234) == "planned"
    fixed = base.model_copy(update={"options": {"params": {"seed": 7}}})
    plan_leg_seeded(None, None, fixed, seed=1234)
    stock = base.model_copy(update={"name": "rrtconnect"})
    plan_leg_seeded(None, None, stock, seed=1234)
    assert seen[0].options["params"]["seed"] == 1234 and base.options == {}
    assert seen[1].options["params"]["seed"] == 7
    assert "params" not in seen[2].options
    plan_leg_seeded(None, None, base, seed=1234, start_time=12.5)      # a leg replanned in flight
    assert starts == [0.0, 0.0, 0.0, 12.5]


@pytest.mark.slow
def test_one_mission_run_in_a_fork_gives_a_full_row():
    worker = MissionWorker(_design(set={"parts": 1, "planner": "rrtconnect", "controller": "ltv-mpc"}))
    run = next(worker.design.runs())
    row = worker.run(run)
    assert row["status"] in ("ok", "failed") and row["run"] == 0 and row["seed"] == run.seed
    assert row["parts_planned"] == 1 and row["legs_flown"] >= 1 and np.isfinite(row["min_clearance_m"])
    assert (row["status"] == "ok") == row["success"] and (row["message"] == "") == row["success"]
    assert row["worker"].endswith(f":{worker.where.split(':')[1]}") and row["wall_time_s"] > 0
    assert worker.robots["astrobee_arm", "euler"].payload == 0.0
