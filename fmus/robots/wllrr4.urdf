<?xml version="1.0"?>
<!--
  wllrr4: the bilateral walking lower-limb rehabilitation robot SYSU-REHAB1-H
  of the TD-MACCS paper (Zhou 2024, Sec. II): hip and knee actuated on both
  legs (4 joints), sagittal plane, pelvis (hip frame H) fixed in space.
  Joint order k = 1..4 of the paper: hip_l, knee_l, hip_r, knee_r.

  Frames and signs follow docs/conventions.md (hip about +z, knee about -z,
  flexion positive; at q = 0 the legs hang straight down). The hips sit at
  z = +-0.18 m (lateral, plays no role in the sagittal dynamics).

  The paper gives no link data; these are documented plausible values for an
  adjustable adult exoskeleton leg: thigh 3.0 kg, 0.40 m, COM 0.17 m from the
  hip, COM inertia 0.040 kg m^2 (uniform rod m L^2/12); shank 2.4 kg, 0.42 m,
  COM 0.16 m, COM inertia 0.0353 kg m^2. Motor torque limits from the drive
  train of Sec. II (EC 90 flat 220 W with a 100:1 harmonic drive at the hip,
  EC 60 flat 100 W with 100:1 at the knee): 60 N.m hip, 35 N.m knee.
  Ranges: hip -20..80 deg, knee 0..110 deg (plausible for walking); friction
  viscous 0.5 N.m.s/rad, Coulomb 1.0 N.m.
-->
<robot name="wllrr4">
  <link name="hip_frame"/>

  <link name="thigh_l">
    <inertial>
      <origin xyz="0 -0.17 0" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.04" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.04"/>
    </inertial>
  </link>
  <link name="calf_l">
    <inertial>
      <origin xyz="0 -0.16 0" rpy="0 0 0"/>
      <mass value="2.4"/>
      <inertia ixx="0.03528" ixy="0" ixz="0" iyy="0.003528" iyz="0" izz="0.03528"/>
    </inertial>
  </link>
  <link name="thigh_brace_l"/>
  <link name="calf_brace_l"/>
  <link name="ankle_l"/>
  <joint name="hip_l" type="revolute">
    <parent link="hip_frame"/>
    <child link="thigh_l"/>
    <origin xyz="0 0 0.18" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.3490658503988659" upper="1.3962634015954636" effort="60" velocity="10"/>
    <dynamics damping="0.5" friction="1.0"/>
  </joint>
  <joint name="knee_l" type="revolute">
    <parent link="thigh_l"/>
    <child link="calf_l"/>
    <origin xyz="0 -0.40 0" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="0" upper="1.9198621771937625" effort="35" velocity="10"/>
    <dynamics damping="0.5" friction="1.0"/>
  </joint>
  <joint name="thigh_brace_joint_l" type="fixed">
    <parent link="thigh_l"/>
    <child link="thigh_brace_l"/>
    <origin xyz="0 -0.20 0" rpy="0 0 0"/>
  </joint>
  <joint name="calf_brace_joint_l" type="fixed">
    <parent link="calf_l"/>
    <child link="calf_brace_l"/>
    <origin xyz="0 -0.22 0" rpy="0 0 0"/>
  </joint>
  <joint name="ankle_joint_l" type="fixed">
    <parent link="calf_l"/>
    <child link="ankle_l"/>
    <origin xyz="0 -0.42 0" rpy="0 0 0"/>
  </joint>

  <link name="thigh_r">
    <inertial>
      <origin xyz="0 -0.17 0" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.04" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.04"/>
    </inertial>
  </link>
  <link name="calf_r">
    <inertial>
      <origin xyz="0 -0.16 0" rpy="0 0 0"/>
      <mass value="2.4"/>
      <inertia ixx="0.03528" ixy="0" ixz="0" iyy="0.003528" iyz="0" izz="0.03528"/>
    </inertial>
  </link>
  <link name="thigh_brace_r"/>
  <link name="calf_brace_r"/>
  <link name="ankle_r"/>
  <joint name="hip_r" type="revolute">
    <parent link="hip_frame"/>
    <child link="thigh_r"/>
    <origin xyz="0 0 -0.18" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.3490658503988659" upper="1.3962634015954636" effort="60" velocity="10"/>
    <dynamics damping="0.5" friction="1.0"/>
  </joint>
  <joint name="knee_r" type="revolute">
    <parent link="thigh_r"/>
    <child link="calf_r"/>
    <origin xyz="0 -0.40 0" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="0" upper="1.9198621771937625" effort="35" velocity="10"/>
    <dynamics damping="0.5" friction="1.0"/>
  </joint>
  <joint name="thigh_brace_joint_r" type="fixed">
    <parent link="thigh_r"/>
    <child link="thigh_brace_r"/>
    <origin xyz="0 -0.20 0" rpy="0 0 0"/>
  </joint>
  <joint name="calf_brace_joint_r" type="fixed">
    <parent link="calf_r"/>
    <child link="calf_brace_r"/>
    <origin xyz="0 -0.22 0" rpy="0 0 0"/>
  </joint>
  <joint name="ankle_joint_r" type="fixed">
    <parent link="calf_r"/>
    <child link="ankle_r"/>
    <origin xyz="0 -0.42 0" rpy="0 0 0"/>
  </joint>
</robot>
