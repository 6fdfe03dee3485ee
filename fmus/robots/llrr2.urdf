<?xml version="1.0"?>
<!--
  llrr2: the 2-DoF hip/knee lower-limb rehabilitation robot of the HTDA paper
  (Yang 2024, Fig. 5 and Sec. III-A), sagittal plane, hip fixed in space.

  Frames follow docs/conventions.md: the root link "hip_frame" is H (x forward,
  y up, z lateral). The hip joint rotates the thigh about +z (flexion
  positive), the knee joint rotates the calf about -z (flexion positive, the
  foot moves backward). At q = 0 the leg hangs straight down (-y).

  Link data: Zhou 2021, Table I (thigh 2.582 kg, 0.390 m, COM 0.328 m,
  I 0.307 kg m^2; calf 3.192 kg, 0.464 m, COM 0.355 m, I 0.446 kg m^2).
  Table I does not say about which point I is taken. Read about the COM it
  would need a radius of gyration (0.345 m, 0.374 m) nearly as long as the
  link; read about the proximal joint it gives COM inertias of 0.0292 and
  0.0437 kg m^2, close to a uniform rod's m L^2 / 12 (0.0327, 0.0573).
  We take the joint reading: izz below is about the COM, I - m d^2.
  ixx, iyy only keep the tensor physical (they play no role in the plane).

  Joint ranges: Yang 2024, Sec. III-A (hip -15..75 deg, knee 0..135 deg).
  Motor torque limits (effort) are not given in the papers; the QDD motors
  (Mintasca QDD Pro-PR60) are taken at a plausible 60 N.m (hip) and
  40 N.m (knee) peak; velocity 10 rad/s. Joint friction (dynamics): a
  plausible viscous 0.5 N.m.s/rad and Coulomb 0.8 N.m per joint.

  Braces (cuff points with the force sensors) are fixed frames on the links,
  on the link axis, at their default distance from the proximal joint; the
  plant lets a parameter move them along the link. "ankle" is the distal end
  of the calf.
-->
<robot name="llrr2">
  <link name="hip_frame"/>

  <link name="thigh">
    <inertial>
      <origin xyz="0 -0.328 0" rpy="0 0 0"/>
      <mass value="2.582"/>
      <inertia ixx="0.029218112" ixy="0" ixz="0" iyy="0.0029218112" iyz="0" izz="0.029218112"/>
    </inertial>
  </link>

  <link name="calf">
    <inertial>
      <origin xyz="0 -0.355 0" rpy="0 0 0"/>
      <mass value="3.192"/>
      <inertia ixx="0.0437282" ixy="0" ixz="0" iyy="0.00437282" iyz="0" izz="0.0437282"/>
    </inertial>
  </link>

  <link name="thigh_brace"/>
  <link name="calf_brace"/>
  <link name="ankle"/>

  <joint name="hip" type="revolute">
    <parent link="hip_frame"/>
    <child link="thigh"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.2617993877991494" upper="1.3089969389957472" effort="60" velocity="10"/>
    <dynamics damping="0.5" friction="0.8"/>
  </joint>

  <joint name="knee" type="revolute">
    <parent link="thigh"/>
    <child link="calf"/>
    <origin xyz="0 -0.390 0" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="0" upper="2.356194490192345" effort="40" velocity="10"/>
    <dynamics damping="0.5" friction="0.8"/>
  </joint>

  <joint name="thigh_brace_joint" type="fixed">
    <parent link="thigh"/>
    <child link="thigh_brace"/>
    <origin xyz="0 -0.200 0" rpy="0 0 0"/>
  </joint>

  <joint name="calf_brace_joint" type="fixed">
    <parent link="calf"/>
    <child link="calf_brace"/>
    <origin xyz="0 -0.250 0" rpy="0 0 0"/>
  </joint>

  <joint name="ankle_joint" type="fixed">
    <parent link="calf"/>
    <child link="ankle"/>
    <origin xyz="0 -0.464 0" rpy="0 0 0"/>
  </joint>
</robot>
