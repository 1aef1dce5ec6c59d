"""Linearise Astrobee about hover, compute the infinite-horizon LQR and fly a 1 m step on the
nonlinear model."""
import numpy as np

import ompl_lqr


def main():
    robot = ompl_lqr.RobotModel.load("astrobee_arm")
    model = ompl_lqr.DiscreteModel(robot, h=0.1)
    goal = robot.hover_state(position=(1.0, 0.0, 0.0))
    A, B = model.jacobians(goal, np.zeros(robot.nu))
    lqr = ompl_lqr.dlqr(A, B, Q=np.eye(robot.nx), R=0.1 * np.eye(robot.nu))

    x = robot.hover_state()
    print(f"LQR cost-to-go of the 1 m offset: V0 = {lqr.value(x - goal):.6f}")
    for _ in range(100):
        u = robot.limits.clip(lqr.K @ (x - goal))
        x = model.step(x, u)
    print(f"after 10 s: position {np.round(x[:3], 3)}, error {np.linalg.norm(x[:3] - goal[:3]):.2e} m")
    return x


if __name__ == "__main__":
    main()
