name: turn_60
description: >
  A 60-degree turn about the oblique axis [1, 1, 1] in 20 s, rest to rest, that both attitude forms
  can fly (the goal's pitch is 0.34 rad): the old/new form comparison of docs/benchmarks.md. The
  Euler form's reference moves the three angles along one quintic, the so3 form's is the slerp.
robot: astrobee_arm
attitude_form: so3
chart: start
start: {position: [0.0, 0.0, 0.0], attitude: {rpy: [0.0, 0.0, 0.0]}}
goal: {attitude: {rotation_vector: [0.6045997880780726, 0.6045997880780726, 0.6045997880780726]}}
duration: 20.0
settle: 5.0
controller: {dt: 0.1, horizon: 10}
tolerance: {attitude: 0.01, position: 0.01, rate: 0.005}
