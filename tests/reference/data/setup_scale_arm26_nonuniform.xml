<?xml version='1.0' encoding='UTF-8'?>
<OpenSimDocument Version="20302">
	<ScaleTool name="arm26_scaled">
		<mass> 4.00000000 </mass>
		<height>    1803.40000000 </height>
		<age>      99.00000000 </age>
		<notes> This is an example setup file for scale.exe. </notes>
		<GenericModelMaker name="">
			<model_file> ../../../data/arm26/arm26.osim </model_file>
			<marker_set_file> Unassigned </marker_set_file>
		</GenericModelMaker>
		<ModelScaler name="">
			<apply> true </apply>
			<scaling_order> manualScale </scaling_order>
			<MeasurementSet name="gait2392">
				<objects>
					</objects>
				<groups />
			</MeasurementSet>
			<ScaleSet name="gait2392_Scale">
				<objects>
					<Scale name="">
						<scales> 1.10000000 0.90000000 1.20000000 </scales>
						<segment> r_humerus </segment>
						<apply> true </apply>
					</Scale>
					<Scale name="">
						<scales> 0.95000000 1.15000000 1.05000000 </scales>
						<segment> r_ulna_radius_hand </segment>
						<apply> true </apply>
					</Scale>
				</objects>
				<groups />
			</ScaleSet>
			<marker_file> ../../../data/gait2392/subject01_static.trc </marker_file>
			<time_range>       1.00000000       2.00000000 </time_range>
			<preserve_mass_distribution> false </preserve_mass_distribution>
			<output_model_file> Unassigned </output_model_file>
			<output_scale_file> Unassigned </output_scale_file>
		</ModelScaler>
		<MarkerPlacer name="">
			<apply> false </apply>
			<IKTaskSet name="gait2392_Scale">
				<objects>
					<IKMarkerTask name="Sternum">
						<apply> true </apply>
						<weight>       1.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="R.Acromium">
						<apply> true </apply>
						<weight>       1.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="L.Acromium">
						<apply> true </apply>
						<weight>       1.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="Top.Head">
						<apply> true </apply>
						<weight>       1.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="R.ASIS">
						<apply> true </apply>
						<weight>    1000.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="L.ASIS">
						<apply> true </apply>
						<weight>    1000.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="V.Sacral">
						<apply> true </apply>
						<weight>    1000.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="R.Thigh.Upper">
						<apply> true </apply>
						<weight>       1.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="R.Thigh.Front">
						<apply> true </apply>
						<weight>       1.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="R.Thigh.Rear">
						<apply> true </apply>
						<weight>       1.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="R.Knee.Lat">
						<apply> true </apply>
						<weight>    1000.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="R.Knee.Med">
						<apply> true </apply>
						<weight>    1000.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="R.Shank.Upper">
						<apply> true </apply>
						<weight>       1.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="R.Shank.Front">
						<apply> true </apply>
						<weight>       1.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="R.Shank.Rear">
						<apply> true </apply>
						<weight>       1.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="R.Ankle.Lat">
						<apply> true </apply>
						<weight>    1000.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="R.Ankle.Med">
						<apply> true </apply>
						<weight>    1000.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="R.Heel">
						<apply> true </apply>
						<weight>    1000.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="R.Midfoot.Sup">
						<apply> true </apply>
						<weight>       1.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="R.Midfoot.Lat">
						<apply> true </apply>
						<weight>       1.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="R.Toe.Lat">
						<apply> true </apply>
						<weight>       1.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="R.Toe.Med">
						<apply> true </apply>
						<weight>       1.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="R.Toe.Tip">
						<apply> true </apply>
						<weight>    1000.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="L.Thigh.Upper">
						<apply> true </apply>
						<weight>       1.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="L.Thigh.Front">
						<apply> true </apply>
						<weight>       1.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="L.Thigh.Rear">
						<apply> true </apply>
						<weight>       1.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="L.Knee.Lat">
						<apply> true </apply>
						<weight>    1000.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="L.Knee.Med">
						<apply> true </apply>
						<weight>    1000.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="L.Shank.Upper">
						<apply> true </apply>
						<weight>       1.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="L.Shank.Front">
						<apply> true </apply>
						<weight>       1.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="L.Shank.Rear">
						<apply> true </apply>
						<weight>       1.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="L.Ankle.Lat">
						<apply> true </apply>
						<weight>    1000.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="L.Ankle.Med">
						<apply> true </apply>
						<weight>    1000.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="L.Heel">
						<apply> true </apply>
						<weight>    1000.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="L.Midfoot.Sup">
						<apply> true </apply>
						<weight>       1.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="L.Midfoot.Lat">
						<apply> true </apply>
						<weight>       1.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="L.Toe.Lat">
						<apply> true </apply>
						<weight>       1.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="L.Toe.Med">
						<apply> true </apply>
						<weight>       1.00000000 </weight>
					</IKMarkerTask>
					<IKMarkerTask name="L.Toe.Tip">
						<apply> true </apply>
						<weight>    1000.00000000 </weight>
					</IKMarkerTask>
					<IKCoordinateTask name="subtalar_angle_r">
						<apply> true </apply>
						<weight>    1000.00000000 </weight>
						<value_type> default_value </value_type>
						<value>       0.00000000 </value>
					</IKCoordinateTask>
					<IKCoordinateTask name="mtp_angle_r">
						<apply> true </apply>
						<weight>    1000.00000000 </weight>
						<value_type> default_value </value_type>
						<value>       0.00000000 </value>
					</IKCoordinateTask>
					<IKCoordinateTask name="subtalar_angle_l">
						<apply> true </apply>
						<weight>    1000.00000000 </weight>
						<value_type> default_value </value_type>
						<value>       0.00000000 </value>
					</IKCoordinateTask>
					<IKCoordinateTask name="mtp_angle_l">
						<apply> true </apply>
						<weight>    1000.00000000 </weight>
						<value_type> default_value </value_type>
						<value>       0.00000000 </value>
					</IKCoordinateTask>
					<IKCoordinateTask name="lumbar_extension">
						<apply> true </apply>
						<weight>    1000.00000000 </weight>
						<value_type> manual_value </value_type>
						<value>       0.00000000 </value>
					</IKCoordinateTask>
				</objects>
				<groups />
			</IKTaskSet>
			<marker_file> ../../../data/gait2392/subject01_static.trc </marker_file>
			<coordinate_file> </coordinate_file>
			<time_range>       1.00000000       2.00000000 </time_range>
			<output_motion_file> Unassigned </output_motion_file>
			<output_model_file> Unassigned </output_model_file>
			<output_marker_file> Unassigned </output_marker_file>
			<max_marker_movement>      -1.00000000 </max_marker_movement>
		</MarkerPlacer>
	</ScaleTool>
</OpenSimDocument>