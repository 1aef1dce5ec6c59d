"""Closed-loop control: the controller interface and registry, the simulator, LQR tracking and
linear time-varying MPC (OSQP). The nonlinear MPC lives in :mod:`ompl_lqr.control.nmpc`.

Controllers are built by name: ``make_controller("lqr" | "ltv-mpc" | "nmpc" | ..., robot, **settings)``.
"""
from .base import (STATUSES, Controller, InputBox, StepInfo, TrackingProblem, TrackingWeights, available_controllers,
                   make_controller, register_controller, tracking_problem)
from .constraints import EllipsoidConstraints

__all__ = ["STATUSES", "Controller", "EllipsoidConstraints", "InputBox", "StepInfo", "TrackingProblem",
           "TrackingWeights", "available_controllers", "make_controller", "register_controller", "tracking_problem"]
