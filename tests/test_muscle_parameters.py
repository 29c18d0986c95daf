"""Muscle property import: real .osim files, OpenSim 4.6 class defaults
(tests/reference/data/muscle_class_defaults.json from make_muscle_curves.py), errors."""
from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from biomech.errors import ModelError
from biomech.muscle import MuscleParameters, default_parameters, parse_muscle_properties
from biomech.io.osim_muscle_properties import _MILLARD_CURVES

DATA = Path(__file__).parents[1] / "data"
REF = Path(__file__).parent / "reference" / "data"
FIELD = {"pennation_angle_at_optimal": "pennation_at_optimal", "appliesForce": "applies_force"}


def muscles_of(path: Path) -> list[ET.Element]:
    root = ET.fromstring(path.read_bytes().replace(b"::", b"__"))
    forces = root.find("Model/ForceSet/objects")
    return [e for e in forces if "Muscle" in e.tag]


def parse(xml: str, source="test.osim") -> MuscleParameters:
    return parse_muscle_properties([ET.fromstring(xml)], source)


FILES = ["gait2392/gait2392_thelen2003muscle.osim", "gait2392/gait2392_millard2012muscle.osim",
         "gait10dof18musc/subject01.osim", "arm26/arm26.osim",
         "opencap-dropjump/LaiArnoldModified2017_poly_withArms_weldHand_scaled.osim"]


@pytest.mark.parametrize("name", FILES)
def test_real_files_match_their_xml_text(name):
    elems = muscles_of(DATA / name)
    p = parse_muscle_properties(elems, name)
    assert p.n_muscles == len(elems) > 0
    assert list(p.names) == [e.get("name") for e in elems]
    for i, e in enumerate(elems):
        for prop in ("max_isometric_force", "optimal_fiber_length", "tendon_slack_length",
                     "pennation_angle_at_optimal", "max_contraction_velocity", "FmaxTendonStrain",
                     "KshapeActive", "Flen", "activation_time_constant", "fiber_damping"):
            text = e.findtext(prop)
            if text is not None:
                assert getattr(p, FIELD.get(prop, prop))[i] == float(text), (e.get("name"), prop)
        for group, props in _MILLARD_CURVES.items():
            sub = e.find(group)
            for prop, fld, _ in props:
                text = None if sub is None else sub.findtext(prop)
                if text is not None and fld not in ("afl_minimum_value",):
                    assert getattr(p, fld)[i] == float(text), (e.get("name"), group, prop)
    for key in ("max_isometric_force", "optimal_fiber_length", "tendon_slack_length",
                "activation_time_constant", "deactivation_time_constant", "minimum_activation"):
        assert np.all(np.isfinite(getattr(p, key)))


def test_thelen_file_defaults_for_omitted_properties():
    p = parse_muscle_properties(muscles_of(DATA / "gait2392/gait2392_thelen2003muscle.osim"), "g")
    assert set(p.family) == {"thelen2003"}
    # the file sets the OpenSim 2.x/3.x values explicitly ...
    assert np.all(p.KshapeActive == 0.5) and np.all(p.Flen == 1.8) and np.all(p.Af == 0.3)
    # ... and omits these, which take Thelen2003Muscle's 4.6 defaults
    assert np.all(p.fv_linear_extrap_threshold == 0.95)
    assert np.all(p.maximum_pennation_angle == math.acos(0.1))
    assert np.all(p.minimum_activation == 0.01) and np.all(p.min_control == 0.01)
    assert np.all(np.isnan(p.fiber_damping)) and np.all(np.isnan(p.afl_minimum_value))


def test_millard_effective_values():
    lai = parse_muscle_properties(muscles_of(
        DATA / "opencap-dropjump/LaiArnoldModified2017_poly_withArms_weldHand_scaled.osim"), "lai")
    assert np.all(lai.fiber_damping == 0.01) and np.all(lai.use_fiber_damping)
    assert np.all(lai.fse_stiffness_at_one_norm_force == 1.375 / 0.049)  # empty -> computed
    g10 = parse_muscle_properties(muscles_of(DATA / "gait10dof18musc/subject01.osim"), "g10")
    assert np.all(g10.fiber_damping == 0.1)  # default: damped model
    assert np.all(g10.fpe_stiffness_at_one_norm_force == 2.0 / 0.7)
    # undamped compliant: OpenSim raises minimum_value and the slopes at vmax
    und = default_parameters("Millard2012EquilibriumMuscle", 1, fiber_damping=0.0005,
                             afl_minimum_value=0.0)
    assert und.fiber_damping[0] == 0 and not und.use_fiber_damping[0]
    assert und.afl_minimum_value[0] == 0.1
    assert und.fv_concentric_slope_at_vmax[0] == 0.125 and und.fv_eccentric_slope_at_vmax[0] == 0.075
    # damped or rigid: minimum_value and the slopes at vmax go to 0
    rig = default_parameters("Millard2012EquilibriumMuscle", 1, fiber_damping=0.0,
                             ignore_tendon_compliance=True)
    assert rig.afl_minimum_value[0] == 0 and rig.fv_concentric_slope_at_vmax[0] == 0


def test_class_defaults_match_opensim():
    ref = json.loads((REF / "muscle_class_defaults.json").read_text())
    for cls in ("Thelen2003Muscle", "Thelen2003Muscle_Deprecated", "Millard2012EquilibriumMuscle",
                "DeGrooteFregly2016Muscle", "Schutte1993Muscle_Deprecated", "Delp1990Muscle_Deprecated"):
        p = parse(f'<{cls} name="m"/>')
        checked = 0
        for prop, value in ref[cls].items():
            fld = FIELD.get(prop, prop)
            if not hasattr(p, fld):  # default_fiber_length: not needed by the physics
                continue
            mine = getattr(p, fld)[0]
            if isinstance(value, bool) or isinstance(value, str):
                assert mine == value, (cls, prop)
            else:
                # the JSON holds OpenSim's toString() text: 6 significant digits
                assert mine == pytest.approx(value, rel=1e-5), (cls, prop)
            checked += 1
        assert checked >= 10, cls
    for group, props in _MILLARD_CURVES.items():
        for prop, _, default in props:
            if default is not None:
                assert default == pytest.approx(ref[group][prop], rel=1e-5), (group, prop)


def test_unknown_class_and_legacy_forms():
    p = parse('<FancyMuscle name="x"><max_isometric_force>500</max_isometric_force></FancyMuscle>')
    assert p.family[0] == "unknown" and p.osim_class[0] == "FancyMuscle"
    assert p.max_isometric_force[0] == 500 and p.optimal_fiber_length[0] == 0.1
    # OpenSim 3.x Millard: time constants in a nested activation model
    p = parse('<Millard2012EquilibriumMuscle name="m"><MuscleFirstOrderActivationDynamicModel>'
              '<activation_time_constant>0.02</activation_time_constant>'
              '</MuscleFirstOrderActivationDynamicModel></Millard2012EquilibriumMuscle>')
    assert p.activation_time_constant[0] == 0.02 and p.deactivation_time_constant[0] == 0.04
    p = parse('<Thelen2003Muscle name="t"><isDisabled>true</isDisabled></Thelen2003Muscle>')
    assert not p.applies_force[0]
    p = parse('<Schutte1993Muscle_Deprecated name="s"><damping>0.2</damping>'
              '<active_force_length_curve><SimmSpline><x> 0 1 2</x><y>0 1 0</y></SimmSpline>'
              '</active_force_length_curve></Schutte1993Muscle_Deprecated>')
    assert p.family[0] == "schutte1993" and p.damping[0] == 0.2 and p.time_scale[0] == 0.1
    x, y = p.active_force_length_curve[0]
    assert x.tolist() == [0, 1, 2] and y.tolist() == [0, 1, 0]
    assert p.tendon_force_length_curve[0] is None


@pytest.mark.parametrize("xml,match", [
    ('<Thelen2003Muscle name="bad"><max_isometric_force>lots</max_isometric_force></Thelen2003Muscle>',
     r"f\.osim: muscle 'bad': property <max_isometric_force> is 'lots'"),
    ('<Thelen2003Muscle><Flen>1.5</Flen></Thelen2003Muscle>', "no name"),
    ('<Thelen2003Muscle name="b"><Flen>0.9</Flen></Thelen2003Muscle>', "Flen"),
    ('<Thelen2003Muscle name="b"><optimal_fiber_length>0</optimal_fiber_length></Thelen2003Muscle>',
     "optimal_fiber_length"),
    ('<Millard2012EquilibriumMuscle name="m"><FiberForceLengthCurve><curviness>0.5</curviness>'
     '</FiberForceLengthCurve></Millard2012EquilibriumMuscle>', "all set or all empty"),
    ('<DeGrooteFregly2016Muscle name="d"><ignore_passive_fiber_force>maybe'
     '</ignore_passive_fiber_force></DeGrooteFregly2016Muscle>', "true or false"),
])
def test_errors_name_file_muscle_and_property(xml, match):
    with pytest.raises(ModelError, match=match):
        parse(xml, "f.osim")


def test_duplicate_names_rejected():
    e = ET.fromstring('<Thelen2003Muscle name="a"/>')
    with pytest.raises(ModelError, match="duplicate"):
        parse_muscle_properties([e, e], "f.osim")


def test_parameters_are_immutable_arrays():
    p = default_parameters("Thelen2003Muscle", 3, optimal_fiber_length=[0.1, 0.2, 0.3])
    with pytest.raises(ValueError):
        p.optimal_fiber_length[0] = 1.0
    q = p.select([2, 0])
    assert q.names.tolist() == ["muscle2", "muscle0"] and q.optimal_fiber_length.tolist() == [0.3, 0.1]
    r = p.replace(Flen=1.6)
    assert r.Flen.tolist() == [1.6] * 3 and p.Flen.tolist() == [1.4] * 3
    both = MuscleParameters.concatenate([p, default_parameters("DeGrooteFregly2016Muscle", 1)])
    assert both.family.tolist() == ["thelen2003"] * 3 + ["degroote2016"]
    assert np.isnan(both.FmaxTendonStrain[3]) and np.isnan(both.tendon_strain_at_one_norm_force[0])
    np.testing.assert_allclose(p.fiber_width, 0.0)


def test_with_curve_family_fills_only_missing_curve_properties():
    from biomech.muscle import with_curve_family
    th = default_parameters("Thelen2003Muscle", 1, FmaxMuscleStrain=0.5, FmaxTendonStrain=0.033)
    mi = default_parameters("Millard2012EquilibriumMuscle", 1, FiberForceLengthCurve_strain_at_one_norm_force=0.8)
    dg = default_parameters("DeGrooteFregly2016Muscle", 1, tendon_strain_at_one_norm_force=0.06)
    p = MuscleParameters.concatenate([th, mi, dg])
    q = with_curve_family(p, "degroote2016")
    # OpenSim replaceMuscles: Thelen FmaxMuscleStrain/FmaxTendonStrain, Millard curve strains
    assert q.passive_fiber_strain_at_one_norm_force.tolist() == [0.5, 0.8, 0.6]
    assert q.tendon_strain_at_one_norm_force.tolist() == [0.033, 0.049, 0.06]
    assert q.active_force_width_scale.tolist() == [1.0, 1.0, 1.0]
    assert np.isnan(q.maximum_pennation_angle[2])  # geometry untouched
    r = with_curve_family(p, "thelen2003")
    assert r.FmaxTendonStrain.tolist() == [0.033, 0.049, 0.06] and r.KshapeActive.tolist() == [0.45] * 3
    m = with_curve_family(p, "millard2012")
    assert m.fse_strain_at_one_norm_force.tolist() == [0.033, 0.049, 0.06]
    assert m.fse_stiffness_at_one_norm_force[2] == pytest.approx(1.375 / 0.06)
    assert m.afl_minimum_value[1] == p.afl_minimum_value[1]
