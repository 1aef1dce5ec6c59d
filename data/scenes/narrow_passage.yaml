# A 0.1 m thick wall across the whole workspace at x = 1.5 m with one square window of 0.7 m,
# just wider than the robot (0.5 m diameter): the base centre has 0.1 m of play each way.
# The wall is four box slabs reaching 0.5 m past the bounds, so the window is the only way through.
name: narrow_passage
robot: astrobee_arm
bounds:
  position: {low: [-1.0, -1.5, -1.5], high: [4.0, 1.5, 1.5]}
  velocity: 0.2
  attitude_rate: 0.1745
start:
  position: [0.0, -0.8, -0.6]
goal:
  position: [3.0, 0.8, 0.6]
  tolerance: 0.05
robot_radius: 0.25
obstacles:
  meshes:
    - {name: wall_top, box: [0.1, 4.0, 1.65], center: [1.5, 0.0, 1.175]}
    - {name: wall_bottom, box: [0.1, 4.0, 1.65], center: [1.5, 0.0, -1.175]}
    - {name: wall_left, box: [0.1, 1.65, 0.7], center: [1.5, -1.175, 0.0]}
    - {name: wall_right, box: [0.1, 1.65, 0.7], center: [1.5, 1.175, 0.0]}
