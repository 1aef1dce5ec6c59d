<?xml version="1.0"?>
<!--
  Astrobee free-flyer with a simplified 2-DOF perching arm: the model of Doerr & Linares (AAS 20-503).
  Masses and inertias: the paper's Table 1 (base 7 kg, 0.11 kg m^2; links 1 kg, 0.05 kg m^2;
  end-effector 4 kg point mass that stands for the carried part).
  Geometry and joint axes: NASA Astrobee perching arm (macro_perching_arm.urdf.xacro): proximal "tilt"
  joint about -y with limits [-2.0944, 1.5708] rad, proximal link 0.100 m to the distal "pan" joint about
  z (limits +-1.5708 rad), gripper 0.055 m past the distal joint. Arm root on the aft face (x = -0.16 m).
  Every number's source: docs/model.md.
-->
<robot name="astrobee_arm">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="7.0"/>
      <inertia ixx="0.11" ixy="0" ixz="0" iyy="0.11" iyz="0" izz="0.11"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.32 0.32 0.32"/></geometry>
    </collision>
  </link>

  <joint name="arm_proximal_joint" type="revolute">
    <parent link="base_link"/>
    <child link="arm_proximal_link"/>
    <origin xyz="-0.16 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.0944" upper="1.5708" effort="0.5" velocity="0.12"/>
  </joint>

  <link name="arm_proximal_link">
    <inertial>
      <origin xyz="-0.05 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/>
    </inertial>
    <collision>
      <origin xyz="-0.05 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.100"/></geometry>
    </collision>
  </link>

  <joint name="arm_distal_joint" type="revolute">
    <parent link="arm_proximal_link"/>
    <child link="arm_distal_link"/>
    <origin xyz="-0.100 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5708" upper="1.5708" effort="0.5" velocity="0.12"/>
  </joint>

  <link name="arm_distal_link">
    <inertial>
      <origin xyz="-0.0275 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/>
    </inertial>
    <collision>
      <origin xyz="-0.0275 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.055"/></geometry>
    </collision>
  </link>

  <joint name="gripper_joint" type="fixed">
    <parent link="arm_distal_link"/>
    <child link="end_effector"/>
    <origin xyz="-0.055 0 0" rpy="0 0 0"/>
  </joint>

  <link name="end_effector">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
</robot>
