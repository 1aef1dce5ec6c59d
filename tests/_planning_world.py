"""A small planning world for the planning tests: a 2-D double integrator around one ball."""
import numpy as np

from ompl_lqr.model.examples import double_integrator
from ompl_lqr.planning.problem import PlanningProblem
from ompl_lqr.planning.space import LQRSpace
from ompl_lqr.planning.validity import PositionChecker
from ompl_lqr.scene import EllipsoidSet

OBSTACLE = EllipsoidSet.from_semi_axes([[1.0, 1.0, 0.0]], [0.4, 0.4, 0.4])


def space(**kw) -> LQRSpace:
    opts = dict(planned="all", bounds=([-1, -1, -1, -1], [3, 3, 1, 1]), Q=np.diag([1, 1, 0.5, 0.5]),
                R=0.5 * np.eye(2), dt=0.1, steer_steps=30)
    opts.update(kw)
    return LQRSpace(double_integrator(2), **opts)


def checker(keepouts=OBSTACLE) -> PositionChecker:
    return PositionChecker(keepouts, position_indices=(0, 1), workspace=([-1, -1, -1], [3, 3, 1]))


def problem(**kw) -> PlanningProblem:
    return PlanningProblem(space(**kw), checker(), [0, 0, 0, 0], [2, 2, 0, 0], goal_tolerance=0.05)
