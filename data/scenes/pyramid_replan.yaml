# The paper's mission (pyramid_assembly.yaml) with scenario events that invalidate the reference in
# flight: `ompl-lqr assemble --scenario pyramid_replan --parts 2`. A piece of debris appears ahead of
# the robot on its way to place part 0, and it starts to drift toward the robot while it carries
# part 1: each time the rest of the reference is blocked, the robot replans from the state predicted
# at the end of the replanning budget while the MPC keeps flying, and the new reference is spliced in
# (docs/tutorial.md "Events and in-flight replanning"; ompl_lqr/mission/events.py, replanning.py).
# The events are tied to legs 2 and 6 (the first two parts); later parts are flown with the debris
# where it stopped.
name: pyramid_replan
description: the paper mission with a keep-out that appears and one that drifts in flight (in-flight replanning; run with --parts 2)
robot: astrobee_arm

bounds:
  position: {low: [-1.0, -1.5, -1.0], high: [3.5, 1.5, 1.5]}
  velocity: 0.2            # m/s per axis (Astrobee nominal flight mode)
  attitude_rate: 0.1745    # rad/s per axis

start: {position: [-0.5, -0.6, 0.1], attitude: [0.0, 0.0, -1.570796]}

printer:                   # cube keep-out; printed parts wait at `pickup` (part centre)
  center: [0.0, 0.5, 0.0]
  size: 0.5
  pickup: [0.0, 0.0, 0.0]

part:
  semi_axes: [0.1, 0.1, 0.1]   # physical part [m]
  mass: 1.0                    # [kg] added to the end-effector while held (robot.set_payload); deliberate:
                               # the paper keeps the mass unchanged, `mass: 0` runs that (docs/tutorial.md)

robot_radius: 0.25         # the base is a ball of this radius for the planners (Astrobee flight software)
safety_factor: 1.2         # the paper's P_obs safety factor: part semi-axes x 1.2, then grown by the ball
planning_margin: 0.05      # legs are planned with a 0.30 m ball, and the carried part kept 0.05 m clear of
                           # placed parts (ompl_lqr/mission/margins.py); the checks use the 0.25 m ball

structure:                 # the scene module's pyramid helper: 6 + 3 + 1 parts, bottom layer first
  layout: pyramid
  base_center: [1.1, 0.25, -0.2]
  spacing: 0.4             # centre distance of neighbouring parts [m]
  levels: 3

arm:
  grasp: [0.785398, 0.0]   # pi/4 rad while holding a part (paper)
  retract: [0.0, 0.0]      # 0 rad while moving empty
  move_time: 2.0           # s per arm move

approach:
  yaw: -1.570796           # preferred heading: the arm points along +y (printer and structure both at +y)
  order: far_first         # within a layer, the parts farthest along the arm direction first
  retreat: 0.2             # back-off after a release [m] ...
  retreat_rise: 0.5        # ... climbing 0.5 m per metre
  yaw_candidates: 24

planner:
  name: lqr_rrtstar
  iterations_per_leg: 500  # planning budget per leg: LQR-RRT* iterations (the same tree on any load); doubled on a retry
  time_per_leg: 30.0       # wall-clock cap per leg [s] (rarely binds; the budget itself if iterations_per_leg: null)
  retries: 2
  smoothing: true          # shortcut the planner's path (OMPL PathSimplifier, densely re-checked)
  retime:                  # LQR re-timing of the smoothed path (Q = I, R = input_weight I)
    input_weight: 0.02
    advance_tol: 0.25      # the set-point runs this far ahead [m, rad]
    final_tol: 0.005

controller:
  name: nmpc
  dt: 0.1                  # control step [s]
  horizon: 10              # the paper's N_p
  settle_time: 1.0         # simulated past the reference end [s]

checks:
  placement_tolerance: 0.05   # |end-effector at release - part target| [m]
  clearance_step: 0.01        # clearance samples at most this far apart along a flown path [m]

events:                    # at: seconds into leg `leg` (without `leg`: on the mission clock)
  - {at: 0.5, leg: 2, kind: appear,     # 0.5 s into leg 2 (to_place part 0): debris on the route ahead
     keepout: {name: debris, center: [0.52, 0.065, 0.016], semi_axes: [0.05, 0.05, 0.05]}}
  - {at: 0.5, leg: 6, kind: drift,      # 0.5 s into leg 6 (to_place part 1): the debris drifts toward the robot
     keepout: {name: debris, velocity: [-0.025, -0.016, 0.005], duration: 5.0}}

replanning:
  budget: 1.0              # mission seconds given to the planner; the robot flies the old reference meanwhile
  iterations: 300          # LQR-RRT* iterations per attempt (reproducible), doubled with the budget on a retry
  retries: 1
  hover_time: 3.0          # the fallback: stop, hold this long, plan from rest with the leg's budget
