# PROVISIONAL (ompl-lqr bench; the shipped data/scenes/crossing.yaml takes precedence when present).
# A part (0.2 m sphere, keep-out radius 0.45 m) crosses the straight start->goal route at
# 0.125 m/s: it starts 1.5 m to the side of the route's midpoint, is on the route at t = 12 s
# (when a ~0.15 m/s flight is about there) and stops 1 m past it at t = 20 s.
name: crossing
robot: astrobee_arm
bounds:
  position: {low: [-1.0, -2.0, -1.0], high: [4.0, 2.0, 1.0]}
  velocity: 0.2
  attitude_rate: 0.1745
start:
  position: [0.0, 0.0, 0.0]
goal:
  position: [3.0, 0.0, 0.0]
  tolerance: 0.05
robot_radius: 0.25
obstacles:
  ellipsoids:
    - name: crosser
      center: [1.5, -1.5, 0.0]
      semi_axes: [0.2, 0.2, 0.2]
      motion: {times: [0, 20], offsets: [[0, 0, 0], [0, 2.5, 0]]}
