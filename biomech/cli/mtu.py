"""``biomech mtu-simulate``: one muscle of a model as an isolated MTU under a prescribed MTU
length and excitation (:func:`biomech.tools.mtu.run_mtu_simulation`)."""
from __future__ import annotations

from biomech.options import OPTIONS, TENDON_CHOICES_BY_COMMAND

#: choices of --tendon and --curves, spelled out so that building the parser imports no physics;
#: tests/test_option_names.py checks them against biomech.muscle.simulate.TENDON_FORMULATIONS
#: and biomech.muscle.curves.CURVE_FAMILIES
MTU_TENDONS = TENDON_CHOICES_BY_COMMAND["mtu-simulate"]
CURVE_FAMILIES = ("degroote2016", "thelen2003", "zajac1989", "millard2012")


def _command(a) -> int:
    from biomech.tools.mtu import run_mtu_simulation  # paid when the command runs

    path = run_mtu_simulation(a.model, a.muscle, a.length, a.excitation, a.out, tendon=a.tendon,
                              curves=a.curves, t0=a.t0, t1=a.t1, max_step=a.max_step,
                              activation_dynamics=not a.no_activation_dynamics)
    print(f"wrote {path}")
    return 0


def register(subparsers) -> None:
    """Add ``mtu-simulate`` to the ``biomech`` command line (``subparsers`` from
    ``argparse.ArgumentParser.add_subparsers``)."""
    s = subparsers.add_parser(
        "mtu-simulate", help="one muscle as an isolated MTU under prescribed length and excitation",
        description="Integrate one muscle of a model (activation and tendon dynamics) under a "
                    "prescribed MTU length and excitation; writes DIR/<muscle>_mtu.sto.")
    s.add_argument("--model", required=True, help=".osim model (or a bundled model's name)")
    s.add_argument("--muscle", required=True)
    s.add_argument("--length", required=True,
                   help=".sto with the MTU length [m] (column named after the muscle, or one column)")
    s.add_argument("--excitation", required=True,
                   help=".sto with the excitation (column named after the muscle or ending in "
                        "/<muscle>, or one column)")
    OPTIONS["tendon"].add_to(s, default="compliant", choices=MTU_TENDONS,
                             help="tendon model of the MTU: compliant, fully-activated, rigid or damped")
    s.add_argument("--curves", choices=["native", *CURVE_FAMILIES], default="native",
                   help="curve family (default: the muscle's OpenSim class)")
    s.add_argument("--t0", type=float, default=None, help="start time, s")
    s.add_argument("--t1", type=float, default=None, help="end time, s")
    s.add_argument("--max-step", type=float, default=None,
                   help="largest integration step, s (default: the excitation sample interval)")
    s.add_argument("--no-activation-dynamics", action="store_true",
                   help="take the excitation file as the activation")
    s.add_argument("--out", required=True, help="output folder")
    s.set_defaults(func=_command)
