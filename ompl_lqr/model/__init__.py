"""Robot models: the pinocchio multibody model, generic f(x, u) systems, small examples."""
from .layout import StateLayout
from .limits import ActuatorLimits
from .robot import RobotDescription, RobotModel

__all__ = ["ActuatorLimits", "RobotDescription", "RobotModel", "StateLayout"]
