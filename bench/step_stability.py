"""RK4 step stability of the shipped robots at the mission's integrator steps (docs/benchmarks.md,
"Integrator steps"). No timing: every figure is deterministic.

    python bench/step_stability.py            # markdown tables to stdout

Per robot and payload (0 and the scenario's 1 kg part): the joints' effective inertia, the joint
rates one control step of full joint torque reaches, the fastest open-loop eigenvalue there and at
the arm's 0.12 rad/s rate limit, the longest stable RK4 step for each, and the closed-loop spectral
radius of the plant's control step (10 RK4 sub-steps, and 1) under the controllers' LQR gains.
"""
import numpy as np

from ompl_lqr import RobotModel
from ompl_lqr.control.base import TrackingWeights
from ompl_lqr.lqr import dlqr
from ompl_lqr.model.batched import LockedArmBase
from ompl_lqr.model.discretize import DiscreteModel
from ompl_lqr.model.step_stability import (closed_loop_radius, effective_joint_inertia, open_loop_eigenvalues,
                                           reachable_joint_rates, rk4_step_limit)
from ompl_lqr.planning.postprocess import PostprocessOptions

DT = 0.1                 # the scenarios' controller.dt, planner.retime.dt and the planner's space dt [s]
SUBSTEPS = 10            # the simulator's RK4 sub-steps per control step (h = 0.01 s)
RATE_LIMIT = 0.12        # rad/s, every perching-arm joint (macro_perching_arm.urdf.xacro)
ATTITUDE_RATE = 0.1745   # rad/s, the scenarios' bounds.attitude_rate (the planner's base)
GRASP = (np.pi / 4, 0.0)


def gains(robot):
    """The discrete LQR gains at hover with the arm at the grasp pose: the MPCs' weights (their
    terminal LQR, the LQR tracker) and the re-timing tracker's (postprocess defaults)."""
    x = robot.hover_state(joints=GRASP)
    Ad, Bd = DiscreteModel(robot, DT).jacobians(x, np.zeros(robot.nu))
    W = TrackingWeights.for_robot(robot)
    opt = PostprocessOptions()
    q = np.full(robot.nx, opt.q_rate)
    q[robot.layout.coords] = opt.q_config
    return x, {"MPC weights": dlqr(Ad, Bd, W.Q, W.R).K,
               "re-timing weights": dlqr(Ad, Bd, np.diag(q), opt.r_input * np.eye(robot.nu)).K}


def rows():
    for name in ("astrobee_arm", "astrobee_real"):
        for payload in (0.0, 1.0):
            robot = RobotModel.load(name)
            robot.set_payload(payload)
            x, K = gains(robot)
            reach = reachable_joint_rates(robot, x, DT)
            lam_reach = np.abs(open_loop_eigenvalues(robot, x, reach)).max()
            lam_limit = np.abs(open_loop_eigenvalues(robot, x, [RATE_LIMIT] * robot.n_joints)).max()
            radii = {k: (closed_loop_radius(robot, g, x, np.zeros(robot.nu), DT, SUBSTEPS),
                         closed_loop_radius(robot, g, x, np.zeros(robot.nu), DT, 1)) for k, g in K.items()}
            yield dict(name=name, payload=payload, inertia=effective_joint_inertia(robot, x), reach=reach,
                       lam_reach=lam_reach, h_reach=rk4_step_limit(open_loop_eigenvalues(robot, x, reach)),
                       lam_limit=lam_limit,
                       h_limit=rk4_step_limit(open_loop_eigenvalues(robot, x, [RATE_LIMIT] * robot.n_joints)),
                       radii=radii, base=planner_base(robot))


def planner_base(robot) -> float:
    """The longest stable RK4 step of the planner's locked-arm base at the attitude-rate bound."""
    base = LockedArmBase(robot, GRASP)
    x = np.zeros(12)
    x[9:12] = ATTITUDE_RATE
    x[6:9] = 0.2
    A, _ = base.jacobians(x, np.zeros(6))
    return rk4_step_limit(np.linalg.eigvals(A))


def main():
    data = list(rows())
    print(f"Steps: plant sub-step {DT / SUBSTEPS:g} s, MPC / re-timing / planner step {DT:g} s.\n")
    print("| robot | payload [kg] | I_eff prox / distal [kg m^2] | rate after one step of full torque [rad/s] "
          "| max abs(lambda) there [1/s] | stable RK4 step there [s] | max abs(lambda) at 0.12 rad/s | stable step there [s] "
          "| planner base: stable step [s] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in data:
        print(f"| {r['name']} | {r['payload']:g} | {r['inertia'][0]:.2e} / {r['inertia'][1]:.2e} "
              f"| {r['reach'][0]:.3g} / {r['reach'][1]:.3g} | {r['lam_reach']:.3g} | {r['h_reach']:.3g} "
              f"| {r['lam_limit']:.3g} | {r['h_limit']:.3g} | {r['base']:.3g} |")
    print("\nClosed-loop spectral radius of one 0.1 s control step at hover (grasp pose), plant with 10 / 1 "
          "RK4 sub-steps, input held:\n")
    print("| robot | payload [kg] | " + " | ".join(data[0]["radii"]) + " |")
    print("|---|---|" + "---|" * len(data[0]["radii"]))
    for r in data:
        cells = " | ".join(f"{a:.4f} / {b:.4f}" for a, b in r["radii"].values())
        print(f"| {r['name']} | {r['payload']:g} | {cells} |")


if __name__ == "__main__":
    main()
