"""One name and one meaning per option across the command line, the Python facade and the
session manifests (biomech.options is the one definition). Walks every CLI parser, the facade's
signatures and biomech.pipeline.config.TRIAL_KEYS; fails when one of them diverges."""
import argparse
import inspect

import pytest

import biomech as bm
from biomech.cli import build_parser
from biomech.cli import mtu as mtu_cli
from biomech.errors import DataError
from biomech.options import OPTIONS, TENDON_CHOICES, TENDON_CHOICES_BY_COMMAND, check_lowpass
from biomech.pipeline.config import DEPRECATED_KEYS, TRIAL_KEYS, trial_config
from conftest import DATA

#: the names each concept must not have any more (other than as a deprecated alias)
RETIRED = {"lowpass_hz", "opensim_compat", "formulation", "formulations", "subject_variant"}
WALK = {"name": "walk", "model": "lowerlimb43", "coordinates": str(DATA / "gait2392/subject01_walk1_ik.mot")}
FACADE = ("inverse_dynamics", "static_optimization", "inverse_kinematics", "simulate", "load_model",
          "compliant_static_optimization")


def _subparsers(parser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            yield from action.choices.items()


def _cli_options():
    """(command, action) for every option of every command."""
    for command, sub in _subparsers(build_parser()):
        for action in sub._actions:
            if action.option_strings:
                yield command, action


def test_cli_flags_are_the_shared_options():
    seen = set()
    for command, action in _cli_options():
        assert action.dest not in RETIRED, f"biomech {command}: {action.option_strings} stores {action.dest!r}"
        for name, o in OPTIONS.items():
            if action.dest != name and o.flag not in action.option_strings:
                continue
            where = f"biomech {command} {action.option_strings}"
            assert action.dest == name, f"{where}: the flag of {name!r} stores {action.dest!r}"
            flags = set(action.option_strings)
            assert flags <= {o.flag, *o.flag_aliases}, f"{where}: {name!r} is spelled {o.flag}"
            if o.flag in flags:
                seen.add((command, name))
                if o.type is not bool:
                    expected_type = o.parse or o.type
                    assert action.type is expected_type or (expected_type is str and action.type is None), \
                        f"{where}: type {action.type} for {name!r}"
                    expected = TENDON_CHOICES_BY_COMMAND.get(command, o.choices) if name == "tendon" else o.choices
                    assert (tuple(action.choices) if action.choices is not None else None) == expected, where
            else:  # a deprecated alias: it must warn
                assert "deprecated" in (action.help or ""), f"{where}: alias of {o.flag} without deprecation"
    # the commands that take these options take them by the one name
    for command, name in [("inverse-dynamics", "lowpass"), ("muscle-analysis", "lowpass"),
                          ("static-optimization", "lowpass"), ("analyze", "lowpass"),
                          ("inverse-dynamics", "simbody_compat"), ("static-optimization", "simbody_compat"),
                          ("analyze", "simbody_compat"), ("static-optimization", "tendon"), ("analyze", "tendon"),
                          ("analyze", "variant"), ("analyze", "steps")]:
        assert (command, name) in seen, f"biomech {command} has no {OPTIONS[name].flag}"


def test_facade_keywords_are_the_shared_options():
    for fname in FACADE:
        params = inspect.signature(getattr(bm, fname)).parameters
        for p in params:
            assert p not in RETIRED, f"bm.{fname}({p}=) is a retired name"
    assert "lowpass" in inspect.signature(bm.inverse_dynamics).parameters
    assert "simbody_compat" in inspect.signature(bm.inverse_dynamics).parameters
    assert "tendon" in inspect.signature(bm.static_optimization).parameters
    assert "variant" in inspect.signature(bm.load_model).parameters
    kin = inspect.signature(bm.inverse_kinematics).parameters
    assert kin["t0"].kind is inspect.Parameter.KEYWORD_ONLY and kin["t1"].kind is inspect.Parameter.KEYWORD_ONLY


def test_manifest_keys_are_the_shared_options():
    for name, o in OPTIONS.items():
        if o.key is None:
            continue
        assert o.key in TRIAL_KEYS, f"manifest key {o.key!r} of option {name!r} is missing from TRIAL_KEYS"
        for alias in o.key_aliases:
            assert alias not in TRIAL_KEYS and DEPRECATED_KEYS[alias] == o.key
    assert not (RETIRED & set(TRIAL_KEYS))
    for name in ("lowpass", "simbody_compat", "variant", "steps"):
        assert OPTIONS[name].meaning in TRIAL_KEYS[OPTIONS[name].key], f"manifest {name!r} means something else"
    assert tuple(bm.static_optimization.__globals__["_solve"].__globals__["FORMULATIONS"]) == TENDON_CHOICES


@pytest.mark.parametrize("bad", [0, -6.0, float("nan"), float("inf")])
def test_a_bad_lowpass_gets_the_same_verdict_everywhere(bad, tmp_path, capsys):
    """Python facade, every CLI command that filters, and the manifest refuse the same values,
    naming the option (None/none: no filter, the one meaning)."""
    with pytest.raises(DataError, match="lowpass"):
        bm.inverse_dynamics(bm.load_model("lowerlimb43"), WALK["coordinates"], lowpass=bad)
    with pytest.raises(DataError, match="lowpass"):
        trial_config(dict(WALK, lowpass=bad))
    for command in ("inverse-dynamics", "muscle-analysis", "static-optimization", "analyze"):
        with pytest.raises(SystemExit) as exc:
            build_parser().parse_args([command, "--model", "lowerlimb43", "--coordinates", WALK["coordinates"],
                                       "--out", str(tmp_path), "--lowpass", str(bad)])
        assert exc.value.code == 2
        assert "--lowpass" in capsys.readouterr().err


def test_lowpass_at_or_above_nyquist_is_refused():
    with pytest.raises(DataError, match="Nyquist"):
        check_lowpass(60.0, 100.0)
    with pytest.raises(DataError, match="Nyquist"):  # the walking IK is sampled at 100 Hz
        bm.inverse_dynamics(bm.load_model("lowerlimb43"), WALK["coordinates"], lowpass=50.0)
    assert check_lowpass(None) is None and check_lowpass(6) == 6.0
    assert build_parser().parse_args(["inverse-dynamics", "--model", "m", "--coordinates", "c", "--out", "o",
                                      "--lowpass", "none"]).lowpass is None


def test_deprecated_flags_still_work_and_warn():
    with pytest.warns(DeprecationWarning, match="--opensim-compat is deprecated: use --simbody-compat"):
        a = build_parser().parse_args(["inverse-dynamics", "--model", "m", "--coordinates", "c", "--out", "o",
                                       "--opensim-compat"])
    assert a.simbody_compat is True
    with pytest.warns(DeprecationWarning, match="--formulation is deprecated: use --tendon"):
        a = build_parser().parse_args(["analyze", "--formulation", "rigid", "--tendon", "compliant",
                                       "--formulation", "fully-activated"])
    assert a.tendon == ["rigid", "compliant", "fully-activated"]


def test_mtu_choices_match_the_muscle_layer():
    """The mtu-simulate choices are spelled out (no physics import to build the parser)."""
    from biomech.muscle.curves import CURVE_FAMILIES
    from biomech.muscle.simulate import TENDON_FORMULATIONS
    assert mtu_cli.MTU_TENDONS == tuple(TENDON_FORMULATIONS)
    assert mtu_cli.CURVE_FAMILIES == tuple(CURVE_FAMILIES)
