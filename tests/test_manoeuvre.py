"""Attitude manoeuvres on the so3 robot (data/manoeuvres): a tumble recovery, a 180-degree pitch
flip with every constrained controller, a reach straight up (pitch = pi/2), and the file's errors."""
from __future__ import annotations

import numpy as np
import pytest

from ompl_lqr.control import available_controllers
from ompl_lqr.errors import SceneError
from ompl_lqr.mission.manoeuvre import Manoeuvre

CONSTRAINED = [c for c in available_controllers() if c != "lqr"]   # the MPCs: input limits, keep-outs


@pytest.mark.parametrize("controller", ["ltv-mpc", "nmpc"])
def test_tumble_recovery_to_a_hover(controller):
    """10 deg/s about an oblique axis at pitch 1.45 rad: back to a hover at the start pose."""
    man = Manoeuvre.load("tumble_recovery")
    robot = man.robot_model()
    x0, _ = man.reference(robot)
    assert np.isclose(np.linalg.norm(x0[robot.layout.attitude_rate]), np.deg2rad(10), rtol=1e-3)
    log, rep = man.fly(controller, robot=robot)
    assert rep["done"], rep
    assert rep["status_counts"] == {"ok": log.steps}
    assert np.all(np.abs(log.u) <= robot.limits.upper + 1e-9)


def test_pitch_flip_reference_turns_half_way_round():
    man = Manoeuvre.load("pitch_flip")
    robot = man.robot_model()
    x0, ref = man.reference(robot)
    R_end = robot.rotation(ref.x[-1])
    assert np.allclose(R_end, np.diag([-1.0, 1.0, -1.0]), atol=1e-9)          # upside down, facing back
    assert np.abs(ref.x[:, robot.layout.attitude]).max() <= np.pi / 2 + 1e-9   # the midway chart
    assert np.allclose(ref.x[0], x0) and np.all(ref.x[:, robot.layout.attitude_rate][:, 1] >= -1e-12)


@pytest.mark.parametrize("controller", CONSTRAINED)
def test_pitch_flip_with_every_constrained_controller(controller):
    """The flip in 20 s at dt = 0.2 s (the shipped file: 40 s at 0.1 s; the same path, fewer steps)."""
    man = Manoeuvre.load("pitch_flip", duration=20.0, controller={"dt": 0.2, "horizon": 10})
    log, rep = man.fly(controller)
    assert rep["done"], rep
    assert rep["status_counts"].get("ok", 0) >= 0.95 * log.steps


def test_reach_straight_up_puts_the_end_effector_on_the_part():
    man = Manoeuvre.load("reach_up")
    robot = man.robot_model()
    log, rep = man.fly("ltv-mpc", robot=robot)
    assert rep["done"], rep
    R = robot.rotation(log.x[-1])
    assert np.allclose(R @ [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], atol=1e-3)      # the arm's axis points up
    assert np.linalg.norm(robot.end_effector_position(log.x[-1]) - man.goal.end_effector_target) < 0.01


def test_both_attitude_forms_fly_the_oblique_turn():
    reports = [Manoeuvre.load("turn_60", attitude_form=form).fly("ltv-mpc")[1] for form in ("euler", "so3")]
    assert all(r["done"] for r in reports), reports


@pytest.mark.parametrize("change, field", [
    ({"goal": {"attitude": {"quaternion": [0, 0, 0, 2]}}}, "goal.attitude"),
    ({"chart": "sideways"}, "chart"),
    ({"attitude_form": "mrp"}, "attitude_form"),
    ({"duration": -1}, "duration"),
])
def test_bad_manoeuvres_name_the_field(change, field):
    with pytest.raises(SceneError) as info:
        Manoeuvre.from_dict({"name": "bad", "duration": 10.0, **change})
    assert info.value.field == field


def test_the_euler_form_refuses_the_arm_straight_up():
    man = Manoeuvre.load("reach_up", attitude_form="euler")
    with pytest.raises(SceneError, match="singularity") as info:
        man.states(man.robot_model())
    assert info.value.field == "goal.attitude"


def test_unknown_manoeuvre_and_wrong_joint_count():
    with pytest.raises(SceneError, match="no backflip.yaml"):
        Manoeuvre.load("backflip")
    man = Manoeuvre.from_dict({"name": "j", "duration": 5.0, "start": {"joints": [0.1]}})
    with pytest.raises(SceneError, match="start.joints"):
        man.states(man.robot_model())
