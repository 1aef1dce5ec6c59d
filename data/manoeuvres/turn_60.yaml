name: turn_60
description: >
  A 60-degree pitch turn in 20 s, rest to rest, that both attitude forms can fly (pitch stays
  below 1.05 rad): the old/new form comparison of docs/benchmarks.md.
robot: astrobee_arm
attitude_form: so3
chart: start
start: {position: [0.0, 0.0, 0.0], attitude: {rpy: [0.0, 0.0, 0.0]}}
goal: {attitude: {rpy: [0.0, 1.0471975511965976, 0.0]}}
duration: 20.0
settle: 5.0
controller: {dt: 0.1, horizon: 10}
tolerance: {attitude: 0.01, position: 0.01, rate: 0.005}
