<?xml version="1.0"?>
<!-- Hume, a point-foot biped with series elastic actuators (BRIEF §6).
     Frames: torso origin on the hip line, x forward, y left, z up.
     Per leg: abduction (about x), hip flexion (about y), knee (about y);
     positive knee folds the shank backwards, the standing pose is about
     hip −25°, knee 55°. Masses, CoMs, inertias and lengths are the figures
     of the lab's public model; velocity limits (12 rad/s) are assumed. -->
<robot name="hume">
  <link name="torso">
    <inertial>
      <origin xyz="0.00347 0 0.22524" rpy="0 0 0"/>
      <mass value="12.61"/>
      <inertia ixx="0.3006" ixy="0" ixz="0" iyy="0.2384" iyz="0" izz="0.0969"/>
    </inertial>
  </link>

  <!-- right leg -->
  <joint name="r_abduction" type="revolute">
    <parent link="torso"/>
    <child link="r_abduction_link"/>
    <origin xyz="0 -0.1397 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.872665" upper="0.872665" effort="50" velocity="12"/>
  </joint>
  <link name="r_abduction_link">
    <inertial>
      <origin xyz="-0.034 0.0008 0.043" rpy="0 0 0"/>
      <mass value="2.1656"/>
      <inertia ixx="0.00374" ixy="0" ixz="0" iyy="0.01391" iyz="0" izz="0.01355"/>
    </inertial>
  </link>
  <joint name="r_hip" type="revolute">
    <parent link="r_abduction_link"/>
    <child link="r_thigh"/>
    <origin xyz="0 0 -0.03535" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.745329" upper="1.745329" effort="150" velocity="12"/>
  </joint>
  <link name="r_thigh">
    <inertial>
      <origin xyz="-0.004 0 -0.16" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.0385" ixy="0" ixz="0" iyy="0.0398" iyz="0" izz="0.0043"/>
    </inertial>
  </link>
  <joint name="r_knee" type="revolute">
    <parent link="r_thigh"/>
    <child link="r_shank"/>
    <origin xyz="0.0181 0 -0.4575" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.349066" upper="3.490659" effort="150" velocity="12"/>
  </joint>
  <link name="r_shank">
    <inertial>
      <origin xyz="0 0 -0.31" rpy="0 0 0"/>
      <mass value="0.21"/>
      <inertia ixx="0.00338" ixy="0" ixz="0" iyy="0.00338" iyz="0" izz="1.1e-5"/>
    </inertial>
  </link>
  <!-- The point foot: a frame at the shank tip (the contact point). -->
  <joint name="r_foot_joint" type="fixed">
    <parent link="r_shank"/>
    <child link="r_foot"/>
    <origin xyz="0 0 -0.44" rpy="0 0 0"/>
  </joint>
  <link name="r_foot"/>

  <!-- left leg -->
  <joint name="l_abduction" type="revolute">
    <parent link="torso"/>
    <child link="l_abduction_link"/>
    <origin xyz="0 0.1397 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.872665" upper="0.872665" effort="50" velocity="12"/>
  </joint>
  <link name="l_abduction_link">
    <inertial>
      <origin xyz="-0.034 -0.0008 0.043" rpy="0 0 0"/>
      <mass value="2.1656"/>
      <inertia ixx="0.00374" ixy="0" ixz="0" iyy="0.01391" iyz="0" izz="0.01355"/>
    </inertial>
  </link>
  <joint name="l_hip" type="revolute">
    <parent link="l_abduction_link"/>
    <child link="l_thigh"/>
    <origin xyz="0 0 -0.03535" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.745329" upper="1.745329" effort="150" velocity="12"/>
  </joint>
  <link name="l_thigh">
    <inertial>
      <origin xyz="-0.004 0 -0.16" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.0385" ixy="0" ixz="0" iyy="0.0398" iyz="0" izz="0.0043"/>
    </inertial>
  </link>
  <joint name="l_knee" type="revolute">
    <parent link="l_thigh"/>
    <child link="l_shank"/>
    <origin xyz="0.0181 0 -0.4575" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.349066" upper="3.490659" effort="150" velocity="12"/>
  </joint>
  <link name="l_shank">
    <inertial>
      <origin xyz="0 0 -0.31" rpy="0 0 0"/>
      <mass value="0.21"/>
      <inertia ixx="0.00338" ixy="0" ixz="0" iyy="0.00338" iyz="0" izz="1.1e-5"/>
    </inertial>
  </link>
  <!-- The point foot: a frame at the shank tip (the contact point). -->
  <joint name="l_foot_joint" type="fixed">
    <parent link="l_shank"/>
    <child link="l_foot"/>
    <origin xyz="0 0 -0.44" rpy="0 0 0"/>
  </joint>
  <link name="l_foot"/>
</robot>
