<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
	<!-- Static optimization of the Hamner run (tests/reference/make_static_optimization_running.py): residuals on the 6 pelvis coordinates (optimal force 100 N or N m) and reserves (10 N m) on every other unlocked coordinate; controls unbounded. -->
	<ForceSet name="so_hamner_run_actuators">
		<objects>
			<CoordinateActuator name="residual_pelvis_tilt">
				<min_control>-Inf</min_control>
				<max_control>Inf</max_control>
				<coordinate>pelvis_tilt</coordinate>
				<optimal_force>100</optimal_force>
			</CoordinateActuator>
			<CoordinateActuator name="residual_pelvis_list">
				<min_control>-Inf</min_control>
				<max_control>Inf</max_control>
				<coordinate>pelvis_list</coordinate>
				<optimal_force>100</optimal_force>
			</CoordinateActuator>
			<CoordinateActuator name="residual_pelvis_rotation">
				<min_control>-Inf</min_control>
				<max_control>Inf</max_control>
				<coordinate>pelvis_rotation</coordinate>
				<optimal_force>100</optimal_force>
			</CoordinateActuator>
			<CoordinateActuator name="residual_pelvis_tx">
				<min_control>-Inf</min_control>
				<max_control>Inf</max_control>
				<coordinate>pelvis_tx</coordinate>
				<optimal_force>100</optimal_force>
			</CoordinateActuator>
			<CoordinateActuator name="residual_pelvis_ty">
				<min_control>-Inf</min_control>
				<max_control>Inf</max_control>
				<coordinate>pelvis_ty</coordinate>
				<optimal_force>100</optimal_force>
			</CoordinateActuator>
			<CoordinateActuator name="residual_pelvis_tz">
				<min_control>-Inf</min_control>
				<max_control>Inf</max_control>
				<coordinate>pelvis_tz</coordinate>
				<optimal_force>100</optimal_force>
			</CoordinateActuator>
			<CoordinateActuator name="reserve_hip_flexion_r">
				<min_control>-Inf</min_control>
				<max_control>Inf</max_control>
				<coordinate>hip_flexion_r</coordinate>
				<optimal_force>10</optimal_force>
			</CoordinateActuator>
			<CoordinateActuator name="reserve_hip_adduction_r">
				<min_control>-Inf</min_control>
				<max_control>Inf</max_control>
				<coordinate>hip_adduction_r</coordinate>
				<optimal_force>10</optimal_force>
			</CoordinateActuator>
			<CoordinateActuator name="reserve_hip_rotation_r">
				<min_control>-Inf</min_control>
				<max_control>Inf</max_control>
				<coordinate>hip_rotation_r</coordinate>
				<optimal_force>10</optimal_force>
			</CoordinateActuator>
			<CoordinateActuator name="reserve_knee_angle_r">
				<min_control>-Inf</min_control>
				<max_control>Inf</max_control>
				<coordinate>knee_angle_r</coordinate>
				<optimal_force>10</optimal_force>
			</CoordinateActuator>
			<CoordinateActuator name="reserve_ankle_angle_r">
				<min_control>-Inf</min_control>
				<max_control>Inf</max_control>
				<coordinate>ankle_angle_r</coordinate>
				<optimal_force>10</optimal_force>
			</CoordinateActuator>
			<CoordinateActuator name="reserve_hip_flexion_l">
				<min_control>-Inf</min_control>
				<max_control>Inf</max_control>
				<coordinate>hip_flexion_l</coordinate>
				<optimal_force>10</optimal_force>
			</CoordinateActuator>
			<CoordinateActuator name="reserve_hip_adduction_l">
				<min_control>-Inf</min_control>
				<max_control>Inf</max_control>
				<coordinate>hip_adduction_l</coordinate>
				<optimal_force>10</optimal_force>
			</CoordinateActuator>
			<CoordinateActuator name="reserve_hip_rotation_l">
				<min_control>-Inf</min_control>
				<max_control>Inf</max_control>
				<coordinate>hip_rotation_l</coordinate>
				<optimal_force>10</optimal_force>
			</CoordinateActuator>
			<CoordinateActuator name="reserve_knee_angle_l">
				<min_control>-Inf</min_control>
				<max_control>Inf</max_control>
				<coordinate>knee_angle_l</coordinate>
				<optimal_force>10</optimal_force>
			</CoordinateActuator>
			<CoordinateActuator name="reserve_ankle_angle_l">
				<min_control>-Inf</min_control>
				<max_control>Inf</max_control>
				<coordinate>ankle_angle_l</coordinate>
				<optimal_force>10</optimal_force>
			</CoordinateActuator>
			<CoordinateActuator name="reserve_lumbar_extension">
				<min_control>-Inf</min_control>
				<max_control>Inf</max_control>
				<coordinate>lumbar_extension</coordinate>
				<optimal_force>10</optimal_force>
			</CoordinateActuator>
			<CoordinateActuator name="reserve_lumbar_bending">
				<min_control>-Inf</min_control>
				<max_control>Inf</max_control>
				<coordinate>lumbar_bending</coordinate>
				<optimal_force>10</optimal_force>
			</CoordinateActuator>
			<CoordinateActuator name="reserve_lumbar_rotation">
				<min_control>-Inf</min_control>
				<max_control>Inf</max_control>
				<coordinate>lumbar_rotation</coordinate>
				<optimal_force>10</optimal_force>
			</CoordinateActuator>
			<CoordinateActuator name="reserve_arm_flex_r">
				<min_control>-Inf</min_control>
				<max_control>Inf</max_control>
				<coordinate>arm_flex_r</coordinate>
				<optimal_force>10</optimal_force>
			</CoordinateActuator>
			<CoordinateActuator name="reserve_arm_add_r">
				<min_control>-Inf</min_control>
				<max_control>Inf</max_control>
				<coordinate>arm_add_r</coordinate>
				<optimal_force>10</optimal_force>
			</CoordinateActuator>
			<CoordinateActuator name="reserve_arm_rot_r">
				<min_control>-Inf</min_control>
				<max_control>Inf</max_control>
				<coordinate>arm_rot_r</coordinate>
				<optimal_force>10</optimal_force>
			</CoordinateActuator>
			<CoordinateActuator name="reserve_elbow_flex_r">
				<min_control>-Inf</min_control>
				<max_control>Inf</max_control>
				<coordinate>elbow_flex_r</coordinate>
				<optimal_force>10</optimal_force>
			</CoordinateActuator>
			<CoordinateActuator name="reserve_pro_sup_r">
				<min_control>-Inf</min_control>
				<max_control>Inf</max_control>
				<coordinate>pro_sup_r</coordinate>
				<optimal_force>10</optimal_force>
			</CoordinateActuator>
			<CoordinateActuator name="reserve_arm_flex_l">
				<min_control>-Inf</min_control>
				<max_control>Inf</max_control>
				<coordinate>arm_flex_l</coordinate>
				<optimal_force>10</optimal_force>
			</CoordinateActuator>
			<CoordinateActuator name="reserve_arm_add_l">
				<min_control>-Inf</min_control>
				<max_control>Inf</max_control>
				<coordinate>arm_add_l</coordinate>
				<optimal_force>10</optimal_force>
			</CoordinateActuator>
			<CoordinateActuator name="reserve_arm_rot_l">
				<min_control>-Inf</min_control>
				<max_control>Inf</max_control>
				<coordinate>arm_rot_l</coordinate>
				<optimal_force>10</optimal_force>
			</CoordinateActuator>
			<CoordinateActuator name="reserve_elbow_flex_l">
				<min_control>-Inf</min_control>
				<max_control>Inf</max_control>
				<coordinate>elbow_flex_l</coordinate>
				<optimal_force>10</optimal_force>
			</CoordinateActuator>
			<CoordinateActuator name="reserve_pro_sup_l">
				<min_control>-Inf</min_control>
				<max_control>Inf</max_control>
				<coordinate>pro_sup_l</coordinate>
				<optimal_force>10</optimal_force>
			</CoordinateActuator>
		</objects>
		<groups />
	</ForceSet>
</OpenSimDocument>
