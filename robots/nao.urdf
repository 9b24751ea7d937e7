<?xml version="1.0"?>
<!--
  padgrip's NAO V5 model: torso (fixed base = world), head as a collision body,
  two 5-DOF arms, and a force-sensing gripping pad on each hand.

  Written for padgrip from the NAO V5 published kinematic dimensions and
  masses (Aldebaran/SoftBank documentation, "NAO - links" and "joints"):
    shoulder offset y 98 mm, z 100 mm; upper arm 105 mm; elbow offset y 15 mm;
    lower arm 55.95 mm; hand offset x 57.75 mm, z 12.31 mm (both hands);
    neck offset z 126.5 mm; joint limits and maximum speeds as published.
  Collision shapes are primitives (box, sphere, capsules, cylinders) sized to
  enclose the links; capsules use urdf-rs's <capsule> extension (axis z of the
  collision origin, `length` = cylindrical part).

  Frames: x forward, y left, z up. At zero WristYaw the palm faces -z of the
  wrist frame. Pad frame: origin at the centre of the contact face, +z the pad
  normal out of the palm (into the gripped object).
-->
<robot name="nao_padgrip">
  <link name="torso">
    <inertial>
      <origin xyz="-0.00413 0 0.04342" rpy="0 0 0"/>
      <mass value="1.04956"/>
      <inertia ixx="3.08e-03" ixy="0" ixz="0" iyy="2.88e-03" iyz="0" izz="1.59e-03"/>
    </inertial>
    <collision>
      <origin xyz="-0.01 0 0.02" rpy="0 0 0"/>
      <geometry><box size="0.09 0.12 0.18"/></geometry>
    </collision>
  </link>
  <!-- head held at HeadYaw = HeadPitch = 0: a collision body only -->
  <joint name="HeadFixed" type="fixed">
    <parent link="torso"/>
    <child link="Head"/>
    <origin xyz="0 0 0.1265" rpy="0 0 0"/>
  </joint>
  <link name="Head">
    <inertial>
      <origin xyz="-0.00112 0 0.05258" rpy="0 0 0"/>
      <mass value="0.68375"/>
      <inertia ixx="9.6e-04" ixy="0" ixz="0" iyy="8.2e-04" iyz="0" izz="9.8e-04"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.055" rpy="0 0 0"/>
      <geometry><sphere radius="0.065"/></geometry>
    </collision>
  </link>

  <!-- ===================== left arm ===================== -->
  <joint name="LShoulderPitch" type="revolute">
    <parent link="torso"/>
    <child link="LShoulder"/>
    <origin xyz="0 0.098 0.1" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.08567" upper="2.08567" effort="1.329" velocity="8.26797"/>
  </joint>
  <link name="LShoulder">
    <inertial>
      <origin xyz="-0.00165 -0.02663 0.00014" rpy="0 0 0"/>
      <mass value="0.09304"/>
      <inertia ixx="1.83e-05" ixy="0" ixz="0" iyy="1.39e-05" iyz="0" izz="2.02e-05"/>
    </inertial>
  </link>
  <joint name="LShoulderRoll" type="revolute">
    <parent link="LShoulder"/>
    <child link="LBicep"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.314159" upper="1.32645" effort="1.7835" velocity="7.19407"/>
  </joint>
  <link name="LBicep">
    <inertial>
      <origin xyz="0.02455 0.00563 0.0033" rpy="0 0 0"/>
      <mass value="0.15777"/>
      <inertia ixx="8.72e-05" ixy="0" ixz="0" iyy="2.75e-04" iyz="0" izz="2.42e-04"/>
    </inertial>
    <!-- upper arm: capsule along +x from 20 mm to 90 mm out of the shoulder -->
    <collision>
      <origin xyz="0.055 0.0075 0" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.024" length="0.07"/></geometry>
    </collision>
  </link>
  <joint name="LElbowYaw" type="revolute">
    <parent link="LBicep"/>
    <child link="LElbow"/>
    <origin xyz="0.105 0.015 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.08567" upper="2.08567" effort="1.547" velocity="8.26797"/>
  </joint>
  <link name="LElbow">
    <inertial>
      <origin xyz="-0.02744 0 -0.00014" rpy="0 0 0"/>
      <mass value="0.06483"/>
      <inertia ixx="5.6e-06" ixy="0" ixz="0" iyy="2.66e-05" iyz="0" izz="2.76e-05"/>
    </inertial>
  </link>
  <joint name="LElbowRoll" type="revolute">
    <parent link="LElbow"/>
    <child link="LForeArm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.54462" upper="-0.0349066" effort="1.532" velocity="7.19407"/>
  </joint>
  <link name="LForeArm">
    <inertial>
      <origin xyz="0.02556 0.00281 0.00076" rpy="0 0 0"/>
      <mass value="0.07761"/>
      <inertia ixx="2.47e-05" ixy="0" ixz="0" iyy="3.84e-05" iyz="0" izz="3.60e-05"/>
    </inertial>
    <!-- forearm: capsule along +x from the elbow (10 mm) to the wrist -->
    <collision>
      <origin xyz="0.033 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.022" length="0.046"/></geometry>
    </collision>
  </link>
  <joint name="LWristYaw" type="revolute">
    <parent link="LForeArm"/>
    <child link="l_wrist"/>
    <origin xyz="0.05595 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.82387" upper="1.82387" effort="0.4075" velocity="24.6229"/>
  </joint>
  <link name="l_wrist">
    <inertial>
      <origin xyz="0.03434 -0.00088 0.00308" rpy="0 0 0"/>
      <mass value="0.18533"/>
      <inertia ixx="6.86e-05" ixy="0" ixz="0" iyy="1.36e-04" iyz="0" izz="1.33e-04"/>
    </inertial>
    <!-- hand with the glove: capsule along +x, slightly below the wrist axis -->
    <collision>
      <origin xyz="0.04 0 -0.006" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.022" length="0.05"/></geometry>
    </collision>
  </link>
  <!-- hand (fingers) held fixed: the gripper frame of the NAO documentation -->
  <joint name="LHand" type="fixed">
    <parent link="l_wrist"/>
    <child link="l_gripper"/>
    <origin xyz="0.05775 0 -0.01231" rpy="0 0 0"/>
  </joint>
  <link name="l_gripper"/>
  <!-- gripping pad: contact-face centre 0.070 m out of the palm (gripper -z),
       pad +z = gripper -z (rotation pi about x) -->
  <joint name="LPadMount" type="fixed">
    <parent link="l_gripper"/>
    <child link="l_pad"/>
    <origin xyz="0 0 -0.07" rpy="3.141592653589793 0 0"/>
  </joint>
  <link name="l_pad">
    <inertial>
      <origin xyz="0 0 -0.03" rpy="0 0 0"/>
      <mass value="0.035"/>
      <inertia ixx="1e-05" ixy="0" ixz="0" iyy="1e-05" iyz="0" izz="1e-05"/>
    </inertial>
    <!-- pad plate (radius 25 mm, 12 mm thick) behind the contact face -->
    <collision>
      <origin xyz="0 0 -0.006" rpy="0 0 0"/>
      <geometry><cylinder radius="0.025" length="0.012"/></geometry>
    </collision>
    <!-- pad stack (glove, universal joint, wave spring, load cells): a capsule
         from the palm (z = -0.070) to the plate (z = -0.012) -->
    <collision>
      <origin xyz="0 0 -0.041" rpy="0 0 0"/>
      <geometry><capsule radius="0.012" length="0.034"/></geometry>
    </collision>
  </link>

  <!-- ===================== right arm ===================== -->
  <joint name="RShoulderPitch" type="revolute">
    <parent link="torso"/>
    <child link="RShoulder"/>
    <origin xyz="0 -0.098 0.1" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.08567" upper="2.08567" effort="1.329" velocity="8.26797"/>
  </joint>
  <link name="RShoulder">
    <inertial>
      <origin xyz="-0.00165 0.02663 0.00014" rpy="0 0 0"/>
      <mass value="0.09304"/>
      <inertia ixx="1.83e-05" ixy="0" ixz="0" iyy="1.39e-05" iyz="0" izz="2.02e-05"/>
    </inertial>
  </link>
  <joint name="RShoulderRoll" type="revolute">
    <parent link="RShoulder"/>
    <child link="RBicep"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.32645" upper="0.314159" effort="1.7835" velocity="7.19407"/>
  </joint>
  <link name="RBicep">
    <inertial>
      <origin xyz="0.02455 -0.00563 0.0033" rpy="0 0 0"/>
      <mass value="0.15777"/>
      <inertia ixx="8.72e-05" ixy="0" ixz="0" iyy="2.75e-04" iyz="0" izz="2.42e-04"/>
    </inertial>
    <!-- upper arm: capsule along +x from 20 mm to 90 mm out of the shoulder -->
    <collision>
      <origin xyz="0.055 -0.0075 0" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.024" length="0.07"/></geometry>
    </collision>
  </link>
  <joint name="RElbowYaw" type="revolute">
    <parent link="RBicep"/>
    <child link="RElbow"/>
    <origin xyz="0.105 -0.015 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.08567" upper="2.08567" effort="1.547" velocity="8.26797"/>
  </joint>
  <link name="RElbow">
    <inertial>
      <origin xyz="-0.02744 0 -0.00014" rpy="0 0 0"/>
      <mass value="0.06483"/>
      <inertia ixx="5.6e-06" ixy="0" ixz="0" iyy="2.66e-05" iyz="0" izz="2.76e-05"/>
    </inertial>
  </link>
  <joint name="RElbowRoll" type="revolute">
    <parent link="RElbow"/>
    <child link="RForeArm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0349066" upper="1.54462" effort="1.532" velocity="7.19407"/>
  </joint>
  <link name="RForeArm">
    <inertial>
      <origin xyz="0.02556 -0.00281 0.00076" rpy="0 0 0"/>
      <mass value="0.07761"/>
      <inertia ixx="2.47e-05" ixy="0" ixz="0" iyy="3.84e-05" iyz="0" izz="3.60e-05"/>
    </inertial>
    <!-- forearm: capsule along +x from the elbow (10 mm) to the wrist -->
    <collision>
      <origin xyz="0.033 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.022" length="0.046"/></geometry>
    </collision>
  </link>
  <joint name="RWristYaw" type="revolute">
    <parent link="RForeArm"/>
    <child link="r_wrist"/>
    <origin xyz="0.05595 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.82387" upper="1.82387" effort="0.4075" velocity="24.6229"/>
  </joint>
  <link name="r_wrist">
    <inertial>
      <origin xyz="0.03434 0.00088 0.00308" rpy="0 0 0"/>
      <mass value="0.18533"/>
      <inertia ixx="6.86e-05" ixy="0" ixz="0" iyy="1.36e-04" iyz="0" izz="1.33e-04"/>
    </inertial>
    <!-- hand with the glove: capsule along +x, slightly below the wrist axis -->
    <collision>
      <origin xyz="0.04 0 -0.006" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.022" length="0.05"/></geometry>
    </collision>
  </link>
  <!-- hand (fingers) held fixed: the gripper frame of the NAO documentation -->
  <joint name="RHand" type="fixed">
    <parent link="r_wrist"/>
    <child link="r_gripper"/>
    <origin xyz="0.05775 0 -0.01231" rpy="0 0 0"/>
  </joint>
  <link name="r_gripper"/>
  <!-- gripping pad: contact-face centre 0.070 m out of the palm (gripper -z),
       pad +z = gripper -z (rotation pi about x) -->
  <joint name="RPadMount" type="fixed">
    <parent link="r_gripper"/>
    <child link="r_pad"/>
    <origin xyz="0 0 -0.07" rpy="3.141592653589793 0 0"/>
  </joint>
  <link name="r_pad">
    <inertial>
      <origin xyz="0 0 -0.03" rpy="0 0 0"/>
      <mass value="0.035"/>
      <inertia ixx="1e-05" ixy="0" ixz="0" iyy="1e-05" iyz="0" izz="1e-05"/>
    </inertial>
    <!-- pad plate (radius 25 mm, 12 mm thick) behind the contact face -->
    <collision>
      <origin xyz="0 0 -0.006" rpy="0 0 0"/>
      <geometry><cylinder radius="0.025" length="0.012"/></geometry>
    </collision>
    <!-- pad stack (glove, universal joint, wave spring, load cells): a capsule
         from the palm (z = -0.070) to the plate (z = -0.012) -->
    <collision>
      <origin xyz="0 0 -0.041" rpy="0 0 0"/>
      <geometry><capsule radius="0.012" length="0.034"/></geometry>
    </collision>
  </link>
</robot>
