name: tumble_recovery
description: >
  A 10 deg/s tumble about an oblique axis, started at pitch 1.45 rad (near the Euler form's
  singularity; the tumble carries it through pitch = pi/2), recovered to a hover at the start pose.
robot: astrobee_arm
attitude_form: so3
chart: start
start:
  position: [0.0, 0.0, 0.0]
  attitude: {rpy: [0.3, 1.45, 0.4]}
  angular_velocity: [0.0762, -0.1524, 0.0381]   # 10 deg/s = 0.17453 rad/s about [2, -4, 1]/|.|
duration: 25.0
settle: 0.0
controller: {dt: 0.1, horizon: 10}
tolerance: {attitude: 0.001, position: 0.001, rate: 0.001}
