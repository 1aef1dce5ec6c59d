name: reach_up
description: >
  A mission leg to a part straight above: the arm (which points along the base's -x axis) must
  point up, so the base ends at pitch = pi/2 exactly (the Euler form's singularity), with the
  end-effector on the part at [0.3, 0, 0.8]. Rest to rest in 30 s.
robot: astrobee_arm
attitude_form: so3
chart: goal
start: {position: [0.0, 0.0, 0.0], attitude: {rpy: [0.0, 0.0, 0.0]}, joints: [0.0, 0.0]}
goal:
  attitude: {rpy: [0.0, 1.5707963267948966, 0.0]}
  end_effector_target: [0.3, 0.0, 0.8]
duration: 30.0
settle: 5.0
controller: {dt: 0.1, horizon: 10}
tolerance: {attitude: 0.01, position: 0.01, rate: 0.005}
