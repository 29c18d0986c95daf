<?xml version='1.0' encoding='UTF-8'?>
<OpenSimDocument Version="20302">
	<ScaleTool name="subject01">
		<mass> -1.00000000 </mass>
		<height>    1803.40000000 </height>
		<age>      99.00000000 </age>
		<notes> This is an example setup file for scale.exe. </notes>
		<GenericModelMaker name="">
			<model_file> ../../../data/gait2392/gait2392_thelen2003muscle.osim </model_file>
			<marker_set_file> ../../../data/gait2392/gait2392_Scale_MarkerSet.xml </marker_set_file>
		</GenericModelMaker>
		<ModelScaler name="">
			<apply> true </apply>
			<scaling_order> manualScale </scaling_order>
			<MeasurementSet name="gait2392">
				<objects>
					<Measurement name="torso">
						<apply> true </apply>
						<MarkerPairSet name="">
							<objects>
								<MarkerPair name="">
									<markers> V.Sacral Top.Head </markers>
								</MarkerPair>
							</objects>
							<groups />
						</MarkerPairSet>
						<BodyScaleSet name="">
							<objects>
								<BodyScale name="torso">
									<axes> X Y Z </axes>
								</BodyScale>
							</objects>
							<groups />
						</BodyScaleSet>
					</Measurement>
					<Measurement name="pelvis">
						<apply> true </apply>
						<MarkerPairSet name="">
							<objects>
								<MarkerPair name="">
									<markers> R.ASIS L.ASIS </markers>
								</MarkerPair>
							</objects>
							<groups />
						</MarkerPairSet>
						<BodyScaleSet name="">
							<objects>
								<BodyScale name="pelvis">
									<axes> X Y Z </axes>
								</BodyScale>
							</objects>
							<groups />
						</BodyScaleSet>
					</Measurement>
					<Measurement name="thigh">
						<apply> true </apply>
						<MarkerPairSet name="">
							<objects>
								<MarkerPair name="">
									<markers> R.ASIS R.Knee.Lat </markers>
								</MarkerPair>
								<MarkerPair name="">
									<markers> L.ASIS L.Knee.Lat </markers>
								</MarkerPair>
							</objects>
							<groups />
						</MarkerPairSet>
						<BodyScaleSet name="">
							<objects>
								<BodyScale name="femur_r">
									<axes> X Y Z </axes>
								</BodyScale>
								<BodyScale name="femur_l">
									<axes> X Y Z </axes>
								</BodyScale>
								<BodyScale name="patella_r">
									<axes> X Y Z </axes>
								</BodyScale>
								<BodyScale name="patella_l">
									<axes> X Y Z </axes>
								</BodyScale>
							</objects>
							<groups />
						</BodyScaleSet>
					</Measurement>
					<Measurement name="shank">
						<apply> true </apply>
						<MarkerPairSet name="">
							<objects>
								<MarkerPair name="">
									<markers> R.Knee.Lat R.Ankle.Lat </markers>
								</MarkerPair>
								<MarkerPair name="">
									<markers> L.Knee.Lat L.Ankle.Lat </markers>
								</MarkerPair>
							</objects>
							<groups />
						</MarkerPairSet>
						<BodyScaleSet name="">
							<objects>
								<BodyScale name="tibia_r">
									<axes> X Y Z </axes>
								</BodyScale>
								<BodyScale name="tibia_l">
									<axes> X Y Z </axes>
								</BodyScale>
								<BodyScale name="talus_r">
									<axes> X Y Z </axes>
								</BodyScale>
								<BodyScale name="talus_l">
									<axes> X Y Z </axes>
								</BodyScale>
							</objects>
							<groups />
						</BodyScaleSet>
					</Measurement>
					<Measurement name="foot">
						<apply> true </apply>
						<MarkerPairSet name="">
							<objects>
								<MarkerPair name="">
									<markers> R.Heel R.Toe.Tip </markers>
								</MarkerPair>
								<MarkerPair name="">
									<markers> L.Heel L.Toe.Tip </markers>
								</MarkerPair>
							</objects>
							<groups />
						</MarkerPairSet>
						<BodyScaleSet name="">
							<objects>
								<BodyScale name="calcn_r">
									<axes> X Y Z </axes>
								</BodyScale>
								<BodyScale name="calcn_l">
									<axes> X Y Z </axes>
								</BodyScale>
								<BodyScale name="toes_r">
									<axes> X Y Z </axes>
								</BodyScale>
								<BodyScale name="toes_l">
									<axes> X Y Z </axes>
								</BodyScale>
							</objects>
							<groups />
						</BodyScaleSet>
					</Measurement>
				</objects>
				<groups />
			</MeasurementSet>
			<ScaleSet name="gait2392_Scale">
				<objects>
					<Scale name="">
						<scales> 1.10000000 0.95000000 1.05000000 </scales>
						<segment> pelvis </segment>
						<apply> true </apply>
					</Scale>
					<Scale name="">
						<scales> 0.92000000 1.15000000 1.04000000 </scales>
						<segment> femur_r </segment>
						<apply> true </apply>
					</Scale>
					<Scale name="">
						<scales> 1.06000000 0.97000000 0.90000000 </scales>
						<segment> femur_l </segment>
						<apply> true </apply>
					</Scale>
					<Scale name="">
						<scales> 1.08000000 0.93000000 1.12000000 </scales>
						<segment> tibia_r </segment>
						<apply> true </apply>
					</Scale>
					<Scale name="">
						<scales> 0.96000000 1.07000000 1.01000000 </scales>
						<segment> tibia_l </segment>
						<apply> true </apply>
					</Scale>
					<Scale name="">
						<scales> 1.12000000 0.90000000 1.03000000 </scales>
						<segment> calcn_r </segment>
						<apply> true </apply>
					</Scale>
					<Scale name="">
						<scales> 0.90000000 1.10000000 1.20000000 </scales>
						<segment> toes_l </segment>
						<apply> true </apply>
					</Scale>
					<Scale name="">
						<scales> 1.05000000 1.10000000 0.94000000 </scales>
						<segment> torso </segment>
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