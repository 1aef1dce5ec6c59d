"""Build the Astrobee model, print its summary and an LQR about hover."""
from __future__ import annotations

import numpy as np

from ..model.discretize import DiscreteModel
from ..lqr import dlqr
from ..model import RobotModel
from . import argtypes


def add_arguments(parser) -> None:
    parser.add_argument("--robot", default="astrobee_arm", help="shipped robot name or YAML/URDF path")
    parser.add_argument("--dt", type=argtypes.positive, default=0.1, help="discretisation step [s]")


def run(args) -> int:
    robot = RobotModel.load(args.robot)
    print(robot.summary())
    model = DiscreteModel(robot, args.dt)
    A, B = model.jacobians(robot.hover_state(), np.zeros(robot.nu))
    lqr = dlqr(A, B, np.eye(robot.nx), 0.1 * np.eye(robot.nu))
    rho = np.abs(np.linalg.eigvals(A + B @ lqr.K)).max()
    print(f"LQR about hover (dt {args.dt} s, Q = I, R = 0.1 I): |K| = {np.linalg.norm(lqr.K):.4g}, "
          f"closed-loop spectral radius {rho:.4f}, cost-to-go of a 1 m offset {lqr.value(np.eye(robot.nx)[0]):.4g}")
    return 0
