"""The README's example: LQR-RRT* for the Astrobee base on the paper's printer-to-site leg."""
from ompl_lqr.model import RobotModel
from ompl_lqr.planning.problem import PlanningProblem
from ompl_lqr.scene import Scene


def main():
    robot = RobotModel.load("astrobee_arm")                 # the paper's model (Table 1)
    problem = PlanningProblem.from_scene(Scene.load("printer_to_site"), robot)
    result = problem.solve("lqr_rrtstar", time=2.0)         # or "rrtstar", "bitstar", ... (planners/)
    first = result.progress.get("first_solution_time")
    print(result.status, f"LQR cost {result.cost:.4f}", f"tree {result.tree_size} states",
          f"first solution after {first:.2f} s" if first is not None else "no solution")
    return problem, result


if __name__ == "__main__":
    main()
