<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40600">
	<InverseKinematicsTool name="ik">
		<!--Name of the directory where results are written. Be default this is the directory in which the setup file is be  executed.-->
		<results_directory>/tmp/tmpv12xm8zz</results_directory>
		<!--Name/path to the xml .osim file.-->
		<model_file>/work/main/data/gait2392/subject01_simbody.osim</model_file>
		<!--The relative weighting of kinematic constraint errors. By default this is Infinity, which means constraints are strictly enforced as part of the optimization and are not appended to the objective (cost) function. Any other non-zero positive scalar is the penalty factor for constraint violations.-->
		<constraint_weight>20</constraint_weight>
		<!--The accuracy of the solution in absolute terms, i.e. the number of significant digits to which the solution can be trusted. Default 1e-5.-->
		<accuracy>1.0000000000000001e-05</accuracy>
		<!--The time range for the study.-->
		<time_range>0.5 2.5</time_range>
		<!--Name of the resulting inverse kinematics motion (.mot) file.-->
		<output_motion_file>/tmp/tmpv12xm8zz/ik.mot</output_motion_file>
		<!--Flag (true or false) indicating whether or not to report errors from the inverse kinematics solution. Default is true.-->
		<report_errors>true</report_errors>
		<!--Markers and coordinates to be considered (tasks) and their weightings. The sum of weighted-squared task errors composes the cost function.-->
		<IKTaskSet name="gait2392_IK">
			<objects>
				<IKMarkerTask name="Sternum">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="R.Acromium">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>0.5</weight>
				</IKMarkerTask>
				<IKMarkerTask name="L.Acromium">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>0.5</weight>
				</IKMarkerTask>
				<IKMarkerTask name="Top.Head">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>0.10000000000000001</weight>
				</IKMarkerTask>
				<IKMarkerTask name="R.ASIS">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>10</weight>
				</IKMarkerTask>
				<IKMarkerTask name="L.ASIS">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>10</weight>
				</IKMarkerTask>
				<IKMarkerTask name="V.Sacral">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>10</weight>
				</IKMarkerTask>
				<IKMarkerTask name="R.Thigh.Upper">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="R.Thigh.Front">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="R.Thigh.Rear">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="R.Shank.Upper">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="R.Shank.Front">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="R.Shank.Rear">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="R.Heel">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>10</weight>
				</IKMarkerTask>
				<IKMarkerTask name="R.Midfoot.Sup">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="R.Midfoot.Lat">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="R.Toe.Lat">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="R.Toe.Med">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="R.Toe.Tip">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>10</weight>
				</IKMarkerTask>
				<IKMarkerTask name="L.Thigh.Upper">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="L.Thigh.Front">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="L.Thigh.Rear">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="L.Shank.Upper">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="L.Shank.Front">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="L.Shank.Rear">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="L.Heel">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>10</weight>
				</IKMarkerTask>
				<IKMarkerTask name="L.Midfoot.Sup">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="L.Midfoot.Lat">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="L.Toe.Lat">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="L.Toe.Med">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="L.Toe.Tip">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>10</weight>
				</IKMarkerTask>
				<IKCoordinateTask name="subtalar_angle_r">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>1000</weight>
					<!--Indicates the source of the coordinate value for this task.  Possible values are default_value (use default value of coordinate, as specified in the model file, as the fixed target value), manual_value (use the value specified in the value property of this task as the fixed target value), or from_file (use the coordinate values from the coordinate data specified by the coordinates_file property).-->
					<value_type>default_value</value_type>
					<!--This value will be used as the desired (or prescribed) coordinate value if value_type is set to manual_value.-->
					<value>0</value>
				</IKCoordinateTask>
				<IKCoordinateTask name="mtp_angle_r">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>1000</weight>
					<!--Indicates the source of the coordinate value for this task.  Possible values are default_value (use default value of coordinate, as specified in the model file, as the fixed target value), manual_value (use the value specified in the value property of this task as the fixed target value), or from_file (use the coordinate values from the coordinate data specified by the coordinates_file property).-->
					<value_type>default_value</value_type>
					<!--This value will be used as the desired (or prescribed) coordinate value if value_type is set to manual_value.-->
					<value>0</value>
				</IKCoordinateTask>
				<IKCoordinateTask name="subtalar_angle_l">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>1000</weight>
					<!--Indicates the source of the coordinate value for this task.  Possible values are default_value (use default value of coordinate, as specified in the model file, as the fixed target value), manual_value (use the value specified in the value property of this task as the fixed target value), or from_file (use the coordinate values from the coordinate data specified by the coordinates_file property).-->
					<value_type>default_value</value_type>
					<!--This value will be used as the desired (or prescribed) coordinate value if value_type is set to manual_value.-->
					<value>0</value>
				</IKCoordinateTask>
				<IKCoordinateTask name="mtp_angle_l">
					<!--Whether or not this task will be used during inverse kinematics solve, default is true.-->
					<apply>true</apply>
					<!--Weight given to the task when solving inverse kinematics problems, default is 0.-->
					<weight>1000</weight>
					<!--Indicates the source of the coordinate value for this task.  Possible values are default_value (use default value of coordinate, as specified in the model file, as the fixed target value), manual_value (use the value specified in the value property of this task as the fixed target value), or from_file (use the coordinate values from the coordinate data specified by the coordinates_file property).-->
					<value_type>default_value</value_type>
					<!--This value will be used as the desired (or prescribed) coordinate value if value_type is set to manual_value.-->
					<value>0</value>
				</IKCoordinateTask>
			</objects>
			<groups />
		</IKTaskSet>
		<!--TRC file (.trc) containing the time history of observations of marker positions obtained during a motion capture experiment. Markers in this file that have a corresponding task and model marker are included.-->
		<marker_file>/work/main/data/gait2392/subject01_walk1.trc</marker_file>
		<!--The name of the storage (.sto or .mot) file containing the time history of coordinate observations. Coordinate values from this file are included if there is a corresponding model coordinate and task. -->
		<coordinate_file></coordinate_file>
		<!--Flag indicating whether or not to report model marker locations. Note, model marker locations are expressed in Ground.-->
		<report_marker_locations>true</report_marker_locations>
	</InverseKinematicsTool>
</OpenSimDocument>
