# PROVISIONAL (ompl-lqr bench; the shipped data/scenes/drifting_part.yaml takes precedence when present).
# printer_to_site's start and goal beside the printer; a released part (printer_to_site's
# spheroid) drifts at 0.08 m/s across the route (on it at about t = 12 s) for 30 s.
name: drifting_part
robot: astrobee_arm
bounds:
  position: {low: [-1.0, -2.0, -1.0], high: [4.0, 2.0, 1.5]}
  velocity: 0.2
  attitude_rate: 0.1745
start:
  position: [0.75, 0.0, 0.0]
goal:
  position: [3.0, 0.0, 0.2]
  tolerance: 0.05
robot_radius: 0.25
obstacles:
  meshes:
    - {name: printer, box: [0.5, 0.5, 0.5], center: [0.0, 0.0, 0.0]}
  ellipsoids:
    - name: drifter
      center: [1.9, 1.0, 0.1]
      semi_axes: [0.12, 0.12, 0.09]
      motion: {times: [0, 30], offsets: [[0, 0, 0], [0, -2.4, 0]]}
