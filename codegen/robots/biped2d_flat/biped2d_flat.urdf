<?xml version="1.0"?>
<!--
  biped2d_flat: biped2d (the paper's planar case 1, RABBIT's link parameters:
  Chevallereau et al., "RABBIT: a testbed for advanced control theory", IEEE
  Control Systems Magazine 2003) with a flat foot and an actuated ankle on
  each leg, published as a robot would be: rooted at the pelvis (the torso
  link, whose frame is at the hip axis), two identical legs.

    link    mass    length  COM                      inertia about COM (sagittal axis)
    torso   12 kg   0.625 m 0.24 m above the hip     1.33 kg m^2
    femur   6.8 kg  0.4 m   0.11 m below the hip     0.47 kg m^2
    tibia   3.2 kg  0.4 m   0.24 m below the knee    0.20 kg m^2   (knee to ankle axis)
    foot    0.5 kg  sole 0.20 x 0.08 m, ankle axis 0.05 m above the sole, heel 0.05 m
                    behind and toe 0.15 m ahead of the ankle; COM 0.05 m ahead of the
                    ankle, 0.025 m above the sole; inertia of a 0.20 x 0.08 x 0.05 m box

  The foot is not RABBIT's (RABBIT has point feet): its length is a human-like
  heel/toe split scaled to a 0.8 m leg (0.2 m, a quarter of the leg), long
  enough that the ZMP has 0.18 m of travel (1 cm margins) for the stance
  ankle's torque; its mass is small against the tibia's so that the swing leg
  stays close to biped2d's. The sole frames (right_sole, left_sole) lie at
  the middle of the sole's bottom face under the ankle, x forward, z up; the
  controller's model is re-rooted at right_sole (robot.toml).

  Every joint turns about +y (x forward, z up); a positive angle turns the
  child link forward about y. Both legs lie in the plane y = 0 (the robot is
  planar: nothing moves out of the x-z plane; a plant should not collide the
  two legs with each other). Only iyy enters planar motion; ixx and izz are
  physically valid values that the planar dynamics never see.

  Effort limits (the default torque bounds): 150 N m at hips and knees as
  biped2d; 60 N m at the ankles (see README "biped2d_flat").
-->
<robot name="biped2d_flat">
  <link name="torso">
    <!-- the pelvis: frame at the hip axis; COM 0.24 m above the hip -->
    <inertial>
      <origin xyz="0 0 0.24" rpy="0 0 0"/>
      <mass value="12.0"/>
      <inertia ixx="1.33" ixy="0" ixz="0" iyy="1.33" iyz="0" izz="0.133"/>
    </inertial>
  </link>

  <!-- The top of the torso (0.625 m above the hip): a frame for plots only. -->
  <joint name="torso_top_joint" type="fixed">
    <parent link="torso"/>
    <child link="torso_top"/>
    <origin xyz="0 0 0.625" rpy="0 0 0"/>
  </joint>

  <link name="torso_top"/>

  <joint name="right_hip" type="revolute">
    <parent link="torso"/>
    <child link="right_femur"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="150" velocity="20"/>
  </joint>

  <link name="right_femur">
    <!-- frame at the hip; the knee is 0.4 m down; COM 0.11 m below the hip -->
    <inertial>
      <origin xyz="0 0 -0.11" rpy="0 0 0"/>
      <mass value="6.8"/>
      <inertia ixx="0.47" ixy="0" ixz="0" iyy="0.47" iyz="0" izz="0.047"/>
    </inertial>
  </link>

  <joint name="right_knee" type="revolute">
    <parent link="right_femur"/>
    <child link="right_tibia"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="150" velocity="20"/>
  </joint>

  <link name="right_tibia">
    <!-- frame at the knee; the ankle is 0.4 m down; COM 0.24 m below the knee -->
    <inertial>
      <origin xyz="0 0 -0.24" rpy="0 0 0"/>
      <mass value="3.2"/>
      <inertia ixx="0.20" ixy="0" ixz="0" iyy="0.20" iyz="0" izz="0.02"/>
    </inertial>
  </link>

  <joint name="right_ankle" type="revolute">
    <parent link="right_tibia"/>
    <child link="right_foot"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="60" velocity="20"/>
  </joint>

  <link name="right_foot">
    <!-- frame at the ankle axis; the sole is 0.05 m down, heel -0.05 m, toe +0.15 m -->
    <inertial>
      <origin xyz="0.05 0 -0.025" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.00037" ixy="0" ixz="0" iyy="0.00177" iyz="0" izz="0.00193"/>
    </inertial>
  </link>

  <joint name="right_sole_joint" type="fixed">
    <parent link="right_foot"/>
    <child link="right_sole"/>
    <origin xyz="0 0 -0.05" rpy="0 0 0"/>
  </joint>

  <link name="right_sole"/>

  <joint name="left_hip" type="revolute">
    <parent link="torso"/>
    <child link="left_femur"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="150" velocity="20"/>
  </joint>

  <link name="left_femur">
    <!-- frame at the hip; the knee is 0.4 m down; COM 0.11 m below the hip -->
    <inertial>
      <origin xyz="0 0 -0.11" rpy="0 0 0"/>
      <mass value="6.8"/>
      <inertia ixx="0.47" ixy="0" ixz="0" iyy="0.47" iyz="0" izz="0.047"/>
    </inertial>
  </link>

  <joint name="left_knee" type="revolute">
    <parent link="left_femur"/>
    <child link="left_tibia"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="150" velocity="20"/>
  </joint>

  <link name="left_tibia">
    <!-- frame at the knee; the ankle is 0.4 m down; COM 0.24 m below the knee -->
    <inertial>
      <origin xyz="0 0 -0.24" rpy="0 0 0"/>
      <mass value="3.2"/>
      <inertia ixx="0.20" ixy="0" ixz="0" iyy="0.20" iyz="0" izz="0.02"/>
    </inertial>
  </link>

  <joint name="left_ankle" type="revolute">
    <parent link="left_tibia"/>
    <child link="left_foot"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="60" velocity="20"/>
  </joint>

  <link name="left_foot">
    <!-- frame at the ankle axis; the sole is 0.05 m down, heel -0.05 m, toe +0.15 m -->
    <inertial>
      <origin xyz="0.05 0 -0.025" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.00037" ixy="0" ixz="0" iyy="0.00177" iyz="0" izz="0.00193"/>
    </inertial>
  </link>

  <joint name="left_sole_joint" type="fixed">
    <parent link="left_foot"/>
    <child link="left_sole"/>
    <origin xyz="0 0 -0.05" rpy="0 0 0"/>
  </joint>

  <link name="left_sole"/>
</robot>
