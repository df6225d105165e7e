<?xml version="1.0"?>
<!--
  reflex_arm6: a 6-axis industrial arm written for the Reflex project (Apache-2.0).
  Kinematics of a compact industrial robot (spherical wrist), reach about 0.85 m from the
  shoulder axis; primitive collision shapes only, so it loads with no mesh files present.
  Joint axes: J1 about Z (base), J2 and J3 about Y (shoulder, elbow), J4 about X (forearm roll),
  J5 about Y (wrist pitch), J6 about X (flange roll). At zero the arm points straight up with
  the forearm horizontal along +X.
-->
<robot name="reflex_arm6">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.075"/>
      <mass value="8.0"/>
      <inertia ixx="0.04" ixy="0" ixz="0" iyy="0.04" iyz="0" izz="0.06"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.075" rpy="0 0 0"/>
      <geometry><cylinder radius="0.12" length="0.15"/></geometry>
    </collision>
  </link>

  <joint name="joint_1" type="revolute">
    <origin xyz="0 0 0.15" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="link_1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="150" velocity="3.665"/>
  </joint>

  <link name="link_1">
    <inertial>
      <origin xyz="0.02 0 0.1"/>
      <mass value="6.0"/>
      <inertia ixx="0.03" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.02"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.08" rpy="0 0 0"/>
      <geometry><cylinder radius="0.1" length="0.16"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.05 0 0.2" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.08" length="0.2"/></geometry>
    </collision>
  </link>

  <joint name="joint_2" type="revolute">
    <origin xyz="0.05 0 0.2" rpy="0 0 0"/>
    <parent link="link_1"/>
    <child link="link_2"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.92" upper="1.92" effort="150" velocity="3.316"/>
  </joint>

  <link name="link_2">
    <inertial>
      <origin xyz="0 0 0.2"/>
      <mass value="7.0"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.01"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <geometry><box size="0.1 0.12 0.48"/></geometry>
    </collision>
  </link>

  <joint name="joint_3" type="revolute">
    <origin xyz="0 0 0.4" rpy="0 0 0"/>
    <parent link="link_2"/>
    <child link="link_3"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.36" upper="2.36" effort="80" velocity="3.665"/>
  </joint>

  <link name="link_3">
    <inertial>
      <origin xyz="0.05 0 0"/>
      <mass value="3.5"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.07" length="0.16"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.07 0 0" rpy="0 0 0"/>
      <geometry><box size="0.1 0.1 0.1"/></geometry>
    </collision>
  </link>

  <joint name="joint_4" type="revolute">
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
    <parent link="link_3"/>
    <child link="link_4"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.054" upper="3.054" effort="30" velocity="6.981"/>
  </joint>

  <link name="link_4">
    <inertial>
      <origin xyz="0.12 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
    <collision>
      <origin xyz="0.125 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.045" length="0.16"/></geometry>
    </collision>
  </link>

  <joint name="joint_5" type="revolute">
    <origin xyz="0.25 0 0" rpy="0 0 0"/>
    <parent link="link_4"/>
    <child link="link_5"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.094" upper="2.094" effort="30" velocity="6.981"/>
  </joint>

  <link name="link_5">
    <inertial>
      <origin xyz="0.03 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
    <collision>
      <origin xyz="0.02 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
  </link>

  <joint name="joint_6" type="revolute">
    <origin xyz="0.08 0 0" rpy="0 0 0"/>
    <parent link="link_5"/>
    <child link="link_6"/>
    <axis xyz="1 0 0"/>
    <limit lower="-6.283" upper="6.283" effort="20" velocity="10.472"/>
  </joint>

  <link name="link_6">
    <inertial>
      <origin xyz="0.01 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0002"/>
    </inertial>
    <collision>
      <origin xyz="0.01 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="0.02"/></geometry>
    </collision>
  </link>

  <joint name="tool0_joint" type="fixed">
    <origin xyz="0.02 0 0" rpy="0 0 0"/>
    <parent link="link_6"/>
    <child link="tool0"/>
  </joint>

  <link name="tool0"/>
</robot>
