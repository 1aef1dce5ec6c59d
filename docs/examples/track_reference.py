"""Fly a smooth reference past a keep-out with LQR and with LTV-MPC, and compare."""
import numpy as np

from ompl_lqr.control import make_controller
from ompl_lqr.control.reference import rest_to_rest_reference
from ompl_lqr.control.simulator import simulate
from ompl_lqr.model import RobotModel
from ompl_lqr.scene.ellipsoid import EllipsoidSet

robot = RobotModel.load("astrobee_arm")
goal = robot.hover_state(position=(0.6, 0.3, 0.1), attitude=(0.0, 0.0, 0.3), joints=(0.785, 0.0))
reference = rest_to_rest_reference(robot, robot.hover_state(), goal, duration=8.0, dt=0.1)

# A keep-out the reference cuts 3 cm into, half-way along.
mid = reference.x[40, :3]
normal = np.cross(reference.x[41, :3] - reference.x[39, :3], [0.0, 0.0, 1.0])
normal /= np.linalg.norm(normal)
keepouts = EllipsoidSet.from_semi_axes([mid + 0.12 * normal], [0.15, 0.15, 0.15], names=["part"])

logs = {}
for name in ("lqr", "ltv-mpc"):
    controller = make_controller(name, robot, dt=0.1, keepouts=keepouts)
    log = logs[name] = simulate(robot, controller, reference, duration=10.0, keepouts=keepouts)
    s = log.summary()
    print(f"{name:8s} rms error {s['position_error_m']['rms']:.4f} m, min keep-out margin "
          f"{s['min_keepout_margin']:+.3f}, solve time median {s['solve_time_ms']['median']:.2f} ms, "
          f"statuses {s['status_counts']}")
log.save("track_example")          # flown.npz, flown_log.npz, flown_summary.json
