"""Per-step time of the LTV-MPC (OSQP) on the Astrobee: a 20 s move past 5 keep-outs, one of them
cut 3 cm into by the reference (so its constraint is active), 200 closed-loop steps."""
import numpy as np

from ompl_lqr.control import make_controller
from ompl_lqr.control.reference import rest_to_rest_reference
from ompl_lqr.control.simulator import simulate
from ompl_lqr.model import RobotModel
from ompl_lqr.scene.ellipsoid import EllipsoidSet

robot = RobotModel.load("astrobee_arm")
goal = robot.hover_state(position=(0.6, 0.3, 0.1), attitude=(0.0, 0.0, 0.3), joints=(0.5, 0.0))
reference = rest_to_rest_reference(robot, robot.hover_state(), goal, duration=20.0, dt=0.1)
mid = reference.x[100, :3]
normal = np.cross(reference.x[101, :3] - reference.x[99, :3], [0.0, 0.0, 1.0])
normal /= np.linalg.norm(normal)
centres = [mid + 0.12 * normal, mid + [0.3, -0.3, 0.3], [0.1, 0.5, 0.5], [0.5, 0.0, -0.4], [0.2, 0.4, -0.3]]
keepouts = EllipsoidSet.from_semi_axes(centres, [0.15, 0.15, 0.15])

x0 = reference.x[0].copy()
x0[:3] += [0.05, -0.05, 0.03]
controller = make_controller("ltv-mpc", robot, dt=0.1, horizon=10, keepouts=keepouts)
log = simulate(robot, controller, reference, x0, duration=20.0, keepouts=keepouts)
s = log.summary()
t, parts = s["solve_time_ms"], s["timings_ms"]
print(f"ltv-mpc, {s['steps']} steps, N = 10, 5 keep-outs: per-step time median {t['median']:.2f} ms, "
      f"p95 {t['p95']:.2f} ms, max {t['max']:.2f} ms (preparation incl. OSQP matrix update "
      f"{parts['prepare']['median']:.2f} ms, OSQP solve {parts['qp']['median']:.2f} ms median); "
      f"OSQP iterations mean {s['iterations']['mean']:.0f}, max {s['iterations']['max']:.0f}; "
      f"statuses {s['status_counts']}; rms error {s['position_error_m']['rms']:.4f} m; "
      f"min keep-out margin {s['min_keepout_margin']:+.3f}")
