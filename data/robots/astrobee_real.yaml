# Robot description: the URDF plus what a URDF cannot say. Sources: docs/model.md ("astrobee_real").
name: astrobee_real
urdf: astrobee_real.urdf
end_effector: end_effector
collision_radius: 0.25          # iss.config flight modes: collision_radius = 0.25
limits:                         # impellers at 2800 RPM (astrobee.md); torque about a tenth of force
  force: [0.849, 0.406, 0.486]
  torque: [0.0849, 0.0406, 0.0486]
  joint_torque: [1.0, 1.0]      # macro_perching_arm.urdf.xacro prox_effort / dist_effort (the simulator's limit)
