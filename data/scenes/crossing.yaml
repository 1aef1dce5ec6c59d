# A keep-out that crosses the direct route while the robot would be there (time-aware planning).
# A 0.2 m sphere (0.45 m once grown by the robot ball) moves along +y at 0.1 m/s through x = 1.5:
# it covers the straight line start -> goal for t in [5.5, 14.5] s, while a flight along that line
# at the re-timed cruise speed (~0.16 m/s) is there at t ~ 7-13 s. At t = 0 it is 1 m off the route,
# so a planner that sees it only where it starts plans straight through where it will be.
name: crossing
description: a keep-out crossing the direct route at the time the robot would pass
robot: astrobee_arm
bounds:
  position: {low: [-1.0, -2.0, -1.0], high: [4.0, 2.0, 1.0]}
  velocity: 0.2
  attitude_rate: 0.1745
start:
  position: [0, 0, 0]
goal:
  position: [3, 0, 0]
  tolerance: 0.05
robot_radius: 0.25
obstacles:
  ellipsoids:
    - name: crosser
      center: [1.5, -1.0, 0.0]
      semi_axes: [0.2, 0.2, 0.2]
      motion: {times: [0, 30], offsets: [[0, 0, 0], [0, 3, 0]]}
