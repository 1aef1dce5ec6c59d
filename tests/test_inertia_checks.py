"""Load-time physical checks of a robot: URDF link masses and inertias, the bodies pinocchio builds."""
from __future__ import annotations

import numpy as np
import pytest

from ompl_lqr import resources
from ompl_lqr.errors import RobotFileError
from ompl_lqr.model import RobotModel
from ompl_lqr.model.inertia_checks import check_inertia

URDF = (resources.data_dir() / "robots" / "astrobee_arm.urdf").read_text()


def test_shipped_robots_pass(astrobee):
    RobotModel.load("astrobee_real")
    assert astrobee.total_mass() > 0


@pytest.mark.parametrize("moments,definite,ok", [
    ((1.0, 1.0, 1.0), True, True),
    ((1.0, 1.0, 2.0), True, True),              # a thin disc: the triangle inequality holds with equality
    ((1.0, 1.0, 2.1), True, False),             # no rigid body has these
    ((0.0, 0.0, 0.0), False, True),             # a point mass link (merged into a body with inertia)
    ((0.0, 0.0, 0.0), True, False),
    ((-0.1, 1.0, 1.0), False, False),
])
def test_check_inertia(moments, definite, ok):
    rot = np.linalg.qr(np.random.default_rng(1).normal(size=(3, 3)))[0]
    matrix = rot @ np.diag(moments) @ rot.T
    if ok:
        check_inertia(matrix, "I", definite=definite)
    else:
        with pytest.raises(RobotFileError):
            check_inertia(matrix, "I", definite=definite)


def test_an_asymmetric_inertia_is_refused():
    with pytest.raises(RobotFileError, match="symmetric"):
        check_inertia(np.array([[1.0, 0.2, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]), "I", definite=True)


def urdf_with(tmp_path, old: str, new: str, count: int = 1):
    assert old in URDF
    path = tmp_path / "robot.urdf"
    path.write_text(URDF.replace(old, new, count))
    return path


@pytest.mark.parametrize("old,new,message", [
    ('<mass value="7.0"/>', '<mass value="-7.0"/>', "link 'base_link' mass: a mass cannot be negative"),
    ('<mass value="7.0"/>', '<mass value="0"/>', "link 'base_link' mass: a moving body needs a mass > 0"),
    ('<mass value="7.0"/>', '<mass value="nan"/>', "link 'base_link' mass: must be finite"),
    ('ixx="0.11"', 'ixx="-0.11"', "link 'base_link' inertia: not positive semi-definite"),
    ('ixx="0.11" ixy="0" ixz="0" iyy="0.11" iyz="0" izz="0.11"', 'ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.11"',
     "link 'base_link' inertia: principal moments"),
])
def test_bad_urdf_links_are_named(tmp_path, old, new, message):
    """pinocchio accepts all of these; the flight would then fail far from the cause (NaN, 'not stabilisable')."""
    with pytest.raises(RobotFileError, match=message) as err:
        RobotModel.from_urdf(urdf_with(tmp_path, old, new))
    assert err.value.field.startswith("robot.urdf: link ")


def test_a_massless_fixed_link_is_fine_when_its_body_has_mass(tmp_path):
    """The end-effector link is fixed to the distal link: its own mass may be 0 (a frame only)."""
    block = URDF[URDF.index('<link name="end_effector">'):]
    block = block[:block.index("</link>")]
    edited = block.replace(block[block.index("<mass"):block.index("/>", block.index("<mass")) + 2], '<mass value="0"/>')
    path = tmp_path / "robot.urdf"
    path.write_text(URDF.replace(block, edited))
    robot = RobotModel.from_urdf(path)
    assert robot.total_mass() == pytest.approx(RobotModel.load().total_mass() - 4.0)
