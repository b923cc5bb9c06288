<?xml version="1.0"?>
<!-- The paper's spacecraft and arm (models/space_manipulator.sdf) as URDF, for
     the SPARTpy cross-check (tests/test_spart_crosscheck.py).  URDF tools need a
     positive mass: the turret gets 1e-9 kg and a 1e-12 kg m^2 inertia (the
     SDFormat turret is massless). -->
<robot name="space_manipulator">
  <link name="spacecraft">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="80.0"/>
      <inertia ixx="20.0" iyy="70.0" izz="70.0" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <link name="turret">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1e-9"/>
      <inertia ixx="1e-12" iyy="1e-12" izz="1e-12" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.01" iyy="0.34" izz="0.34" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.01" iyy="0.34" izz="0.34" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <joint name="phi4" type="revolute">
    <parent link="spacecraft"/>
    <child link="turret"/>
    <origin xyz="1.5 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit effort="15" lower="-1e9" upper="1e9" velocity="1e9"/>
  </joint>
  <joint name="phi5" type="revolute">
    <parent link="turret"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="15" lower="-1e9" upper="1e9" velocity="1e9"/>
  </joint>
  <joint name="phi6" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="15" lower="-1e9" upper="1e9" velocity="1e9"/>
  </joint>
</robot>
