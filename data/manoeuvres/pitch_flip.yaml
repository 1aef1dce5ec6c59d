name: pitch_flip
description: >
  A 180-degree pitch flip (face the other way, upside down) in 40 s, rest to rest: the slerp from
  level to a half turn about the body y axis, in the chart centred half-way (|phi| <= pi/2).
robot: astrobee_arm
attitude_form: so3
chart: midway
start: {position: [0.0, 0.0, 0.0], attitude: {rpy: [0.0, 0.0, 0.0]}}
goal: {attitude: {rotation_vector: [0.0, 3.141592653589793, 0.0]}}
duration: 40.0
settle: 5.0
controller: {dt: 0.1, horizon: 10}
tolerance: {attitude: 0.01, position: 0.01, rate: 0.005}
