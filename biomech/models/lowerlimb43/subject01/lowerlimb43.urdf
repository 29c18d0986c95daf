<?xml version='1.0' encoding='utf-8'?>
<robot name="lowerlimb43">
  <!-- Skeleton of 'lowerlimb43', written by biomech from subject01_simbody.osim. Units: m, kg, rad. Joints named <joint>_<axis> are the one-dof pieces of an OpenSim joint; links named *_link are massless. Which coordinate drives each joint, through which function, and the muscles and markers are in lowerlimb43.sidecar.json. -->
  <link name="ground" />
  <link name="pelvis">
    <inertial>
      <origin xyz="-0.0724376 0 0" rpy="0 0 0" />
      <mass value="11.37517129" />
      <inertia ixx="0.104233" ixy="0" ixz="0" iyy="0.0883142" iyz="0" izz="0.0587072" />
    </inertial>
  </link>
  <link name="femur_r">
    <inertial>
      <origin xyz="0 -0.1950308 0" rpy="0 0 0" />
      <mass value="8.98403823" />
      <inertia ixx="0.170221" ixy="0" ixz="0" iyy="0.044621" iyz="0" izz="0.179501" />
    </inertial>
  </link>
  <link name="tibia_r">
    <inertial>
      <origin xyz="0 -0.18455724 0" rpy="0 0 0" />
      <mass value="3.5810009" />
      <inertia ixx="0.0475694" ixy="0" ixz="0" iyy="0.00481357" iyz="0" izz="0.04823" />
    </inertial>
  </link>
  <link name="talus_r">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <mass value="0.09658802" />
      <inertia ixx="0.00119861" ixy="0" ixz="0" iyy="0.00119861" iyz="0" izz="0.00119861" />
    </inertial>
  </link>
  <link name="calcn_r">
    <inertial>
      <origin xyz="0.10270848 0.03081254 0" rpy="0 0 0" />
      <mass value="1.20735027" />
      <inertia ixx="0.00142647" ixy="0" ixz="0" iyy="0.00397375" iyz="0" izz="0.00417753" />
    </inertial>
  </link>
  <link name="toes_r">
    <inertial>
      <origin xyz="0.03553713 0.00616251 -0.01797398" rpy="0 0 0" />
      <mass value="0.20920965" />
      <inertia ixx="0.00010189" ixy="0" ixz="0" iyy="0.0011208000000000001" iyz="0" izz="0.00101891" />
    </inertial>
  </link>
  <link name="femur_l">
    <inertial>
      <origin xyz="0 -0.1950308 0" rpy="0 0 0" />
      <mass value="8.98403823" />
      <inertia ixx="0.170221" ixy="0" ixz="0" iyy="0.044621" iyz="0" izz="0.179501" />
    </inertial>
  </link>
  <link name="tibia_l">
    <inertial>
      <origin xyz="0 -0.18455724 0" rpy="0 0 0" />
      <mass value="3.5810009" />
      <inertia ixx="0.0475694" ixy="0" ixz="0" iyy="0.00481357" iyz="0" izz="0.04823" />
    </inertial>
  </link>
  <link name="talus_l">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <mass value="0.09658802" />
      <inertia ixx="0.00119861" ixy="0" ixz="0" iyy="0.00119861" iyz="0" izz="0.00119861" />
    </inertial>
  </link>
  <link name="calcn_l">
    <inertial>
      <origin xyz="0.10270848 0.03081254 0" rpy="0 0 0" />
      <mass value="1.20735027" />
      <inertia ixx="0.00142647" ixy="0" ixz="0" iyy="0.00397375" iyz="0" izz="0.00417753" />
    </inertial>
  </link>
  <link name="toes_l">
    <inertial>
      <origin xyz="0.03553713 0.00616251 0.01797398" rpy="0 0 0" />
      <mass value="0.20920965" />
      <inertia ixx="0.00010189" ixy="0" ixz="0" iyy="0.0011208000000000001" iyz="0" izz="0.00101891" />
    </inertial>
  </link>
  <link name="torso">
    <inertial>
      <origin xyz="-0.0323916 0.34551037 0" rpy="0 0 0" />
      <mass value="33.06845457" />
      <inertia ixx="1.66031" ixy="0" ixz="0" iyy="0.850707" iyz="0" izz="1.61178" />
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
    <origin xyz="-0.0724376 -0.0677245 0.0855522" rpy="0 0 0" />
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
  <!-- knee_r (CustomJoint) translation1: prismatic joint a MultiplierFunction of a SimmSpline of coordinate knee_angle_r -->
  <joint name="knee_r_translation1" type="prismatic">
    <parent link="femur_r" />
    <child link="knee_r_translation1_link" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="1.0 0 0" />
    <limit lower="-0.0059377730589764656" upper="0.005034207935013987" effort="0" velocity="0" />
  </joint>
  <!-- knee_r (CustomJoint) translation2: prismatic joint a MultiplierFunction of a SimmSpline of coordinate knee_angle_r -->
  <joint name="knee_r_translation2" type="prismatic">
    <parent link="knee_r_translation1_link" />
    <child link="knee_r_translation2_link" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="0 1.0 0" />
    <limit lower="-0.48482353768747477" upper="-0.4534099154708076" effort="0" velocity="0" />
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
    <origin xyz="0 -0.425065 0" rpy="0 0 0" />
    <axis xyz="-0.10501354951145875 -0.17402244919041737 0.9791263154449344" />
    <limit lower="-1.57079633" upper="1.57079633" effort="0" velocity="0" />
  </joint>
  <!-- subtalar_r (CustomJoint) rotation1: revolute joint equal to coordinate subtalar_angle_r -->
  <joint name="subtalar_r_rotation1" type="revolute">
    <parent link="talus_r" />
    <child link="calcn_r" />
    <origin xyz="-0.0543287 -0.0467314 0.00882271" rpy="0 0 0" />
    <axis xyz="0.7871796068877029 0.6047474576089907 -0.12094948952179817" />
    <limit lower="-1.57079633" upper="1.57079633" effort="0" velocity="0" />
  </joint>
  <!-- mtp_r (CustomJoint) rotation1: revolute joint equal to coordinate mtp_angle_r -->
  <joint name="mtp_r_rotation1" type="revolute">
    <parent link="calcn_r" />
    <child link="toes_r" />
    <origin xyz="0.183643 -0.00205417 0.00110925" rpy="0 0 0" />
    <axis xyz="-0.5809543982451424 0 0.8139361075413872" />
    <limit lower="-1.57079633" upper="1.57079633" effort="0" velocity="0" />
  </joint>
  <!-- hip_l (CustomJoint) rotation1: revolute joint equal to coordinate hip_flexion_l -->
  <joint name="hip_l_rotation1" type="revolute">
    <parent link="pelvis" />
    <child link="hip_l_rotation1_link" />
    <origin xyz="-0.0724376 -0.0677245 -0.0855522" rpy="0 0 0" />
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
  <!-- knee_l (CustomJoint) translation1: prismatic joint a MultiplierFunction of a SimmSpline of coordinate knee_angle_l -->
  <joint name="knee_l_translation1" type="prismatic">
    <parent link="femur_l" />
    <child link="knee_l_translation1_link" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="1.0 0 0" />
    <limit lower="-0.0059377730589764656" upper="0.005034207935013987" effort="0" velocity="0" />
  </joint>
  <!-- knee_l (CustomJoint) translation2: prismatic joint a MultiplierFunction of a SimmSpline of coordinate knee_angle_l -->
  <joint name="knee_l_translation2" type="prismatic">
    <parent link="knee_l_translation1_link" />
    <child link="knee_l_translation2_link" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="0 1.0 0" />
    <limit lower="-0.48482353768747477" upper="-0.4534099154708076" effort="0" velocity="0" />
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
    <origin xyz="0 -0.425065 0" rpy="0 0 0" />
    <axis xyz="0.10501354951145875 0.17402244919041737 0.9791263154449344" />
    <limit lower="-1.04719755" upper="1.04719755" effort="0" velocity="0" />
  </joint>
  <!-- subtalar_l (CustomJoint) rotation1: revolute joint equal to coordinate subtalar_angle_l -->
  <joint name="subtalar_l_rotation1" type="revolute">
    <parent link="talus_l" />
    <child link="calcn_l" />
    <origin xyz="-0.0543287 -0.0467314 -0.00882271" rpy="0 0 0" />
    <axis xyz="-0.7871796068877029 -0.6047474576089907 -0.12094948952179817" />
    <limit lower="-1.57079633" upper="1.57079633" effort="0" velocity="0" />
  </joint>
  <!-- mtp_l (CustomJoint) rotation1: revolute joint equal to coordinate mtp_angle_l -->
  <joint name="mtp_l_rotation1" type="revolute">
    <parent link="calcn_l" />
    <child link="toes_l" />
    <origin xyz="0.183643 -0.00205417 -0.00110925" rpy="0 0 0" />
    <axis xyz="0.5809543982451424 0 0.8139361075413872" />
    <limit lower="-1.04719755" upper="1.04719755" effort="0" velocity="0" />
  </joint>
  <!-- back (CustomJoint) rotation1: revolute joint equal to coordinate lumbar_extension -->
  <joint name="back_rotation1" type="revolute">
    <parent link="pelvis" />
    <child link="back_rotation1_link" />
    <origin xyz="-0.103175 0.083503 0" rpy="0 0 0" />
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