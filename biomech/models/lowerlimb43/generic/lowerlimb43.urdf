<?xml version='1.0' encoding='utf-8'?>
<robot name="lowerlimb43">
  <!-- Skeleton of 'lowerlimb43', written by biomech from gait2392_thelen2003muscle.osim. Units: m, kg, rad. Joints named <joint>_<axis> are the one-dof pieces of an OpenSim joint; links named *_link are massless. Which coordinate drives each joint, through which function, and the muscles and markers are in lowerlimb43.sidecar.json. -->
  <link name="ground" />
  <link name="pelvis">
    <inertial>
      <origin xyz="-0.0707 0 0" rpy="0 0 0" />
      <mass value="11.777" />
      <inertia ixx="0.1028" ixy="0" ixz="0" iyy="0.0871" iyz="0" izz="0.0579" />
    </inertial>
  </link>
  <link name="femur_r">
    <inertial>
      <origin xyz="0 -0.17 0" rpy="0 0 0" />
      <mass value="9.3014" />
      <inertia ixx="0.1339" ixy="0" ixz="0" iyy="0.0351" iyz="0" izz="0.1412" />
    </inertial>
  </link>
  <link name="tibia_r">
    <inertial>
      <origin xyz="0 -0.1867 0" rpy="0 0 0" />
      <mass value="3.7075" />
      <inertia ixx="0.0504" ixy="0" ixz="0" iyy="0.0051" iyz="0" izz="0.0511" />
    </inertial>
  </link>
  <link name="talus_r">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <mass value="0.1" />
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001" />
    </inertial>
  </link>
  <link name="calcn_r">
    <inertial>
      <origin xyz="0.1 0.03 0" rpy="0 0 0" />
      <mass value="1.25" />
      <inertia ixx="0.0014" ixy="0" ixz="0" iyy="0.0039" iyz="0" izz="0.0041" />
    </inertial>
  </link>
  <link name="toes_r">
    <inertial>
      <origin xyz="0.0346 0.006 -0.0175" rpy="0 0 0" />
      <mass value="0.2166" />
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0001" />
    </inertial>
  </link>
  <link name="femur_l">
    <inertial>
      <origin xyz="0 -0.17 0" rpy="0 0 0" />
      <mass value="9.3014" />
      <inertia ixx="0.1339" ixy="0" ixz="0" iyy="0.0351" iyz="0" izz="0.1412" />
    </inertial>
  </link>
  <link name="tibia_l">
    <inertial>
      <origin xyz="0 -0.1867 0" rpy="0 0 0" />
      <mass value="3.7075" />
      <inertia ixx="0.0504" ixy="0" ixz="0" iyy="0.0051" iyz="0" izz="0.0511" />
    </inertial>
  </link>
  <link name="talus_l">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <mass value="0.1" />
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001" />
    </inertial>
  </link>
  <link name="calcn_l">
    <inertial>
      <origin xyz="0.1 0.03 0" rpy="0 0 0" />
      <mass value="1.25" />
      <inertia ixx="0.0014" ixy="0" ixz="0" iyy="0.0039" iyz="0" izz="0.0041" />
    </inertial>
  </link>
  <link name="toes_l">
    <inertial>
      <origin xyz="0.0346 0.006 0.0175" rpy="0 0 0" />
      <mass value="0.2166" />
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0001" />
    </inertial>
  </link>
  <link name="torso">
    <inertial>
      <origin xyz="-0.03 0.32 0" rpy="0 0 0" />
      <mass value="34.2366" />
      <inertia ixx="1.4745" ixy="0" ixz="0" iyy="0.7555" iyz="0" izz="1.4314" />
    </inertial>
  </link>
  <link name="ground_pelvis_translation1_link" />
  <link name="ground_pelvis_translation2_link" />
  <link name="ground_pelvis_translation3_link" />
  <link name="ground_pelvis_rotation1_link" />
  <link name="ground_pelvis_rotation2_link" />
  <link name="hip_r_rotation1_link" />
  <link name="hip_r_rotation2_link" />
  <link name="knee_r_translation1_link" />
  <link name="knee_r_translation2_link" />
  <link name="hip_l_rotation1_link" />
  <link name="hip_l_rotation2_link" />
  <link name="knee_l_translation1_link" />
  <link name="knee_l_translation2_link" />
  <link name="back_rotation1_link" />
  <link name="back_rotation2_link" />
  <!-- ground_pelvis (CustomJoint) translation1: prismatic joint equal to coordinate pelvis_tx -->
  <joint name="ground_pelvis_translation1" type="prismatic">
    <parent link="ground" />
    <child link="ground_pelvis_translation1_link" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="1.0 0 0" />
    <limit lower="-5.0" upper="5.0" effort="0" velocity="0" />
  </joint>
  <!-- ground_pelvis (CustomJoint) translation2: prismatic joint equal to coordinate pelvis_ty -->
  <joint name="ground_pelvis_translation2" type="prismatic">
    <parent link="ground_pelvis_translation1_link" />
    <child link="ground_pelvis_translation2_link" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="0 1.0 0" />
    <limit lower="-1.0" upper="2.0" effort="0" velocity="0" />
  </joint>
  <!-- ground_pelvis (CustomJoint) translation3: prismatic joint equal to coordinate pelvis_tz -->
  <joint name="ground_pelvis_translation3" type="prismatic">
    <parent link="ground_pelvis_translation2_link" />
    <child link="ground_pelvis_translation3_link" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="0 0 1.0" />
    <limit lower="-3.0" upper="3.0" effort="0" velocity="0" />
  </joint>
  <!-- ground_pelvis (CustomJoint) rotation1: revolute joint equal to coordinate pelvis_tilt -->
  <joint name="ground_pelvis_rotation1" type="revolute">
    <parent link="ground_pelvis_translation3_link" />
    <child link="ground_pelvis_rotation1_link" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="0 0 1.0" />
    <limit lower="-1.57079633" upper="1.57079633" effort="0" velocity="0" />
  </joint>
  <!-- ground_pelvis (CustomJoint) rotation2: revolute joint equal to coordinate pelvis_list -->
  <joint name="ground_pelvis_rotation2" type="revolute">
    <parent link="ground_pelvis_rotation1_link" />
    <child link="ground_pelvis_rotation2_link" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="1.0 0 0" />
    <limit lower="-1.57079633" upper="1.57079633" effort="0" velocity="0" />
  </joint>
  <!-- ground_pelvis (CustomJoint) rotation3: revolute joint equal to coordinate pelvis_rotation -->
  <joint name="ground_pelvis_rotation3" type="revolute">
    <parent link="ground_pelvis_rotation2_link" />
    <child link="pelvis" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="0 1.0 0" />
    <limit lower="-1.57079633" upper="1.57079633" effort="0" velocity="0" />
  </joint>
  <!-- hip_r (CustomJoint) rotation1: revolute joint equal to coordinate hip_flexion_r -->
  <joint name="hip_r_rotation1" type="revolute">
    <parent link="pelvis" />
    <child link="hip_r_rotation1_link" />
    <origin xyz="-0.0707 -0.0661 0.0835" rpy="0 0 0" />
    <axis xyz="0 0 1.0" />
    <limit lower="-2.0943951" upper="2.0943951" effort="0" velocity="0" />
  </joint>
  <!-- hip_r (CustomJoint) rotation2: revolute joint equal to coordinate hip_adduction_r -->
  <joint name="hip_r_rotation2" type="revolute">
    <parent link="hip_r_rotation1_link" />
    <child link="hip_r_rotation2_link" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="1.0 0 0" />
    <limit lower="-2.0943951" upper="2.0943951" effort="0" velocity="0" />
  </joint>
  <!-- hip_r (CustomJoint) rotation3: revolute joint equal to coordinate hip_rotation_r -->
  <joint name="hip_r_rotation3" type="revolute">
    <parent link="hip_r_rotation2_link" />
    <child link="femur_r" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="0 1.0 0" />
    <limit lower="-2.0943951" upper="2.0943951" effort="0" velocity="0" />
  </joint>
  <!-- knee_r (CustomJoint) translation1: prismatic joint a SimmSpline of coordinate knee_angle_r -->
  <joint name="knee_r_translation1" type="prismatic">
    <parent link="femur_r" />
    <child link="knee_r_translation1_link" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="1.0 0 0" />
    <limit lower="-0.005175702607106155" upper="0.004388103565961775" effort="0" velocity="0" />
  </joint>
  <!-- knee_r (CustomJoint) translation2: prismatic joint a SimmSpline of coordinate knee_angle_r -->
  <joint name="knee_r_translation2" type="prismatic">
    <parent link="knee_r_translation1_link" />
    <child link="knee_r_translation2_link" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="0 1.0 0" />
    <limit lower="-0.42259992476506636" upper="-0.39521801494962483" effort="0" velocity="0" />
  </joint>
  <!-- knee_r (CustomJoint) rotation1: revolute joint equal to coordinate knee_angle_r -->
  <joint name="knee_r_rotation1" type="revolute">
    <parent link="knee_r_translation2_link" />
    <child link="tibia_r" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="0 0 1.0" />
    <limit lower="-2.0943951" upper="0.17453293" effort="0" velocity="0" />
  </joint>
  <!-- ankle_r (CustomJoint) rotation1: revolute joint equal to coordinate ankle_angle_r -->
  <joint name="ankle_r_rotation1" type="revolute">
    <parent link="tibia_r" />
    <child link="talus_r" />
    <origin xyz="0 -0.43 0" rpy="0 0 0" />
    <axis xyz="-0.10501354951145875 -0.17402244919041737 0.9791263154449344" />
    <limit lower="-1.57079633" upper="1.57079633" effort="0" velocity="0" />
  </joint>
  <!-- subtalar_r (CustomJoint) rotation1: revolute joint equal to coordinate subtalar_angle_r -->
  <joint name="subtalar_r_rotation1" type="revolute">
    <parent link="talus_r" />
    <child link="calcn_r" />
    <origin xyz="-0.04877 -0.04195 0.00792" rpy="0 0 0" />
    <axis xyz="0.7871796068877029 0.6047474576089907 -0.12094948952179817" />
    <limit lower="-1.57079633" upper="1.57079633" effort="0" velocity="0" />
  </joint>
  <!-- mtp_r (CustomJoint) rotation1: revolute joint equal to coordinate mtp_angle_r -->
  <joint name="mtp_r_rotation1" type="revolute">
    <parent link="calcn_r" />
    <child link="toes_r" />
    <origin xyz="0.1788 -0.002 0.00108" rpy="0 0 0" />
    <axis xyz="-0.5809543982451424 0 0.8139361075413872" />
    <limit lower="-1.57079633" upper="1.57079633" effort="0" velocity="0" />
  </joint>
  <!-- hip_l (CustomJoint) rotation1: revolute joint equal to coordinate hip_flexion_l -->
  <joint name="hip_l_rotation1" type="revolute">
    <parent link="pelvis" />
    <child link="hip_l_rotation1_link" />
    <origin xyz="-0.0707 -0.0661 -0.0835" rpy="0 0 0" />
    <axis xyz="0 0 1.0" />
    <limit lower="-2.0943951" upper="2.0943951" effort="0" velocity="0" />
  </joint>
  <!-- hip_l (CustomJoint) rotation2: revolute joint equal to coordinate hip_adduction_l -->
  <joint name="hip_l_rotation2" type="revolute">
    <parent link="hip_l_rotation1_link" />
    <child link="hip_l_rotation2_link" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="-1.0 0 0" />
    <limit lower="-2.0943951" upper="2.0943951" effort="0" velocity="0" />
  </joint>
  <!-- hip_l (CustomJoint) rotation3: revolute joint equal to coordinate hip_rotation_l -->
  <joint name="hip_l_rotation3" type="revolute">
    <parent link="hip_l_rotation2_link" />
    <child link="femur_l" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="0 -1.0 0" />
    <limit lower="-2.0943951" upper="2.0943951" effort="0" velocity="0" />
  </joint>
  <!-- knee_l (CustomJoint) translation1: prismatic joint a SimmSpline of coordinate knee_angle_l -->
  <joint name="knee_l_translation1" type="prismatic">
    <parent link="femur_l" />
    <child link="knee_l_translation1_link" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="1.0 0 0" />
    <limit lower="-0.005175702607106155" upper="0.004388103565961775" effort="0" velocity="0" />
  </joint>
  <!-- knee_l (CustomJoint) translation2: prismatic joint a SimmSpline of coordinate knee_angle_l -->
  <joint name="knee_l_translation2" type="prismatic">
    <parent link="knee_l_translation1_link" />
    <child link="knee_l_translation2_link" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="0 1.0 0" />
    <limit lower="-0.42259992476506636" upper="-0.39521801494962483" effort="0" velocity="0" />
  </joint>
  <!-- knee_l (CustomJoint) rotation1: revolute joint equal to coordinate knee_angle_l -->
  <joint name="knee_l_rotation1" type="revolute">
    <parent link="knee_l_translation2_link" />
    <child link="tibia_l" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="0 0 1.0" />
    <limit lower="-2.0943951" upper="0.17453293" effort="0" velocity="0" />
  </joint>
  <!-- ankle_l (CustomJoint) rotation1: revolute joint equal to coordinate ankle_angle_l -->
  <joint name="ankle_l_rotation1" type="revolute">
    <parent link="tibia_l" />
    <child link="talus_l" />
    <origin xyz="0 -0.43 0" rpy="0 0 0" />
    <axis xyz="0.10501354951145875 0.17402244919041737 0.9791263154449344" />
    <limit lower="-1.57079633" upper="1.57079633" effort="0" velocity="0" />
  </joint>
  <!-- subtalar_l (CustomJoint) rotation1: revolute joint equal to coordinate subtalar_angle_l -->
  <joint name="subtalar_l_rotation1" type="revolute">
    <parent link="talus_l" />
    <child link="calcn_l" />
    <origin xyz="-0.04877 -0.04195 -0.00792" rpy="0 0 0" />
    <axis xyz="-0.7871796068877029 -0.6047474576089907 -0.12094948952179817" />
    <limit lower="-1.57079633" upper="1.57079633" effort="0" velocity="0" />
  </joint>
  <!-- mtp_l (CustomJoint) rotation1: revolute joint equal to coordinate mtp_angle_l -->
  <joint name="mtp_l_rotation1" type="revolute">
    <parent link="calcn_l" />
    <child link="toes_l" />
    <origin xyz="0.1788 -0.002 -0.00108" rpy="0 0 0" />
    <axis xyz="0.5809543982451424 0 0.8139361075413872" />
    <limit lower="-1.57079633" upper="1.57079633" effort="0" velocity="0" />
  </joint>
  <!-- back (CustomJoint) rotation1: revolute joint equal to coordinate lumbar_extension -->
  <joint name="back_rotation1" type="revolute">
    <parent link="pelvis" />
    <child link="back_rotation1_link" />
    <origin xyz="-0.1007 0.0815 0" rpy="0 0 0" />
    <axis xyz="0 0 1.0" />
    <limit lower="-1.57079633" upper="1.57079633" effort="0" velocity="0" />
  </joint>
  <!-- back (CustomJoint) rotation2: revolute joint equal to coordinate lumbar_bending -->
  <joint name="back_rotation2" type="revolute">
    <parent link="back_rotation1_link" />
    <child link="back_rotation2_link" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="1.0 0 0" />
    <limit lower="-1.57079633" upper="1.57079633" effort="0" velocity="0" />
  </joint>
  <!-- back (CustomJoint) rotation3: revolute joint equal to coordinate lumbar_rotation -->
  <joint name="back_rotation3" type="revolute">
    <parent link="back_rotation2_link" />
    <child link="torso" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="0 1.0 0" />
    <limit lower="-1.57079633" upper="1.57079633" effort="0" velocity="0" />
  </joint>
</robot>