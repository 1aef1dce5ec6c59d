# The robot is already flying at 0.18 m/s along +x, straight at a part whose inflated keep-out
# (0.3 m sphere + 0.25 m robot ball) begins 0.3 m ahead; the goal lies behind the part, a little
# to +y. With ~0.12 m/s^2 of thrust (1.5 N on ~13 kg) braking alone takes 0.14 m, so a plan that
# ignores the start velocity is flown with a drift toward the part.
name: moving_start
robot: astrobee_arm
bounds:
  position: {low: [-1.0, -1.5, -1.0], high: [3.0, 1.5, 1.0]}
  velocity: 0.2
  attitude_rate: 0.1745
start:
  position: [0.0, 0.0, 0.0]
  velocity: [0.18, 0.0, 0.0]
goal:
  position: [2.0, 0.3, 0.0]
  tolerance: 0.05
robot_radius: 0.25
obstacles:
  ellipsoids:
    - {name: part, center: [0.85, 0.0, 0.0], semi_axes: [0.3, 0.3, 0.3]}
