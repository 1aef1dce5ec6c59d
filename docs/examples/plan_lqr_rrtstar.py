"""Plan with LQR-RRT* on a small double-integrator world, then print the result."""
import numpy as np

from ompl_lqr.model.examples import double_integrator
from ompl_lqr.planning import LQRSpace, PositionChecker
from ompl_lqr.planning.problem import PlanningProblem
from ompl_lqr.scene import EllipsoidSet


def main():
    space = LQRSpace(double_integrator(2), planned="all", bounds=([-1, -1, -1, -1], [3, 3, 1, 1]),
                     Q=np.diag([1, 1, 0.5, 0.5]), R=0.5 * np.eye(2), dt=0.1, steer_steps=30)
    keepouts = EllipsoidSet.from_semi_axes([[1.0, 1.0, 0.0]], [0.4, 0.4, 0.4])
    checker = PositionChecker(keepouts, position_indices=(0, 1), workspace=([-1, -1, -1], [3, 3, 1]))
    problem = PlanningProblem(space, checker, start=[0, 0, 0, 0], goal=[2, 2, 0, 0], goal_tolerance=0.05)
    result = problem.solve("lqr_rrtstar", time=1.0)
    print(result.status, f"cost {result.cost:.4f}", f"tree {result.tree_size}", result.progress)
    if result.trajectory is not None:
        print("trajectory:", len(result.trajectory), "samples,", f"{result.trajectory.duration:.1f} s")
    return problem, result


if __name__ == "__main__":
    main()
