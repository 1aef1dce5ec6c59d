# A short assembly where one placement needs the arm pointed straight up (issue 12): part 0 sits
# under the workspace ceiling, so high that no level pose can reach it (the base centre would have
# to be above bounds.position.high z = 0.6 m); with `approach: up` the base pitches to +pi/2 (the arm,
# along the body's -x axis, points up) and places it from below. That pose is the Euler form's
# singularity, so the mission flies the robot's so3 form (attitude_form: so3, docs/model.md).
# Schema: ompl_lqr/mission/scenario.py (approach: ompl_lqr/mission/approach.py).
name: reach_up_assembly
description: 2 parts, the first placed from below with the arm pointing straight up (so3 attitude)
attitude_form: so3
robot: astrobee_arm

bounds:
  position: {low: [-1.0, -1.5, -1.0], high: [2.0, 1.5, 0.6]}   # the ceiling: base centre z <= 0.6 m
  velocity: 0.2
  attitude_rate: 0.1745

start: {position: [-0.5, -0.6, 0.1], attitude: [0.0, 0.0, -1.570796]}

printer:
  center: [0.0, 0.5, 0.0]
  size: 0.5
  pickup: [0.0, 0.0, 0.0]

part:
  semi_axes: [0.1, 0.1, 0.1]
  mass: 1.0

robot_radius: 0.25
safety_factor: 1.2
planning_margin: 0.05

structure:
  layout: explicit
  parts:
    - {center: [1.0, 0.3, 0.8], approach: up}   # level: base at z ~ 0.91 (out of bounds); up: 0.53
    - [1.0, 0.3, -0.2]                          # level, like the pyramid's parts

arm:
  grasp: [0.785398, 0.0]
  retract: [0.0, 0.0]
  move_time: 2.0

approach:
  yaw: -1.570796           # the arm along +y when level
  order: as_given          # the part under the ceiling first
  retreat: 0.2             # level: horizontally (+ retreat_rise); up: straight down
  retreat_rise: 0.5
  yaw_candidates: 24

planner:
  name: lqr_rrtstar
  iterations_per_leg: 500
  time_per_leg: 60.0
  retries: 2

controller:
  name: nmpc               # PANOC; the chart centre is a parameter of its compiled problem (one compile)
  dt: 0.1
  horizon: 10
  settle_time: 1.0

checks:
  placement_tolerance: 0.05
  clearance_step: 0.01
