"""Planning: the LQR state space, LQR-RRT*, the LQR objective, collision checking, problem set-up
and the named planner registry. All OMPL binding quirks live in this package (docs/planning.md)."""
from .objective import LQRObjective, path_cost
from .planner import LQRRRTstar
from .local_lqr import LocalLQR
from .space import LQRSpace
from .steering import Steer, SteerBatch
from .validity import MotionValidator, PositionChecker, ValidityChecker, install

__all__ = ["LQRObjective", "LQRRRTstar", "LQRSpace", "LocalLQR", "MotionValidator", "PositionChecker",
           "Steer", "SteerBatch", "ValidityChecker", "install", "path_cost"]
