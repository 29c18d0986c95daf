<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
  <ForwardTool name="forward_gait2392">
    <model_file>/tmp/tmpkb6axbo_/subject01_simbody_pelvis_locked.osim</model_file>
    <replace_force_set>false</replace_force_set>
    <force_set_files />
    <results_directory>/tmp/tmpkb6axbo_</results_directory>
    <output_precision>20</output_precision>
    <initial_time>0.0</initial_time>
    <final_time>0.5</final_time>
    <solve_for_equilibrium_for_auxiliary_states>false</solve_for_equilibrium_for_auxiliary_states>
    <maximum_number_of_integrator_steps>1000000</maximum_number_of_integrator_steps>
    <maximum_integrator_step_size>1</maximum_integrator_step_size>
    <minimum_integrator_step_size>1e-08</minimum_integrator_step_size>
    <integrator_error_tolerance>1e-07</integrator_error_tolerance>
    <AnalysisSet name="Analyses"><objects /><groups /></AnalysisSet>
    <ControllerSet name="Controllers">
      <objects>
        <ControlSetController name="controls">
          <controls_file>/work/main/tests/reference/data/forward_gait2392_controls.sto</controls_file>
        </ControlSetController>
      </objects>
      <groups />
    </ControllerSet>
    <external_loads_file />
    <states_file>/work/main/tests/reference/data/forward_gait2392_initial_states.sto</states_file>
    <use_specified_dt>false</use_specified_dt>
  </ForwardTool>
</OpenSimDocument>
