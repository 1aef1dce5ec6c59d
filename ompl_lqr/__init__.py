"""ompl-lqr: LQR-RRT* in OMPL with LTV-MPC and nonlinear MPC, for free-flying space robots.

    import ompl_lqr
    robot = ompl_lqr.RobotModel.load("astrobee_arm")
    model = ompl_lqr.DiscreteModel(robot, h=0.1)
"""
from .model.discretize import DiscreteModel, rk4_step
from .errors import (InputError, ModelError, NotPositiveDefiniteError, OmplLqrError, PlanningError, SceneError,
                     SolverError, UncontrollableError)
from .lqr import QuadraticCost, dlqr, solve_ltv_lqr
from .model import ActuatorLimits, RobotModel
from .model.system import DynamicsFunction
from .seeding import seed_everything

__version__ = "0.1.0"

__all__ = ["ActuatorLimits", "DiscreteModel", "DynamicsFunction", "InputError", "ModelError",
           "NotPositiveDefiniteError", "OmplLqrError", "PlanningError", "QuadraticCost", "RobotModel",
           "SceneError", "SolverError", "UncontrollableError", "dlqr", "rk4_step", "seed_everything",
           "solve_ltv_lqr"]
