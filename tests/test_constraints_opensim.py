"""Body constraints (PointOnLine, Point, Weld, ConstantDistance) against OpenSim 4.6
(tests/reference/make_constraints.py): assembly, constrained accelerations, inverse dynamics;
and identities of the constraint equations."""
from __future__ import annotations

import gzip
from pathlib import Path

import numpy as np
import pytest

from biomech.forward.constraints import constrained_accelerations
from biomech.inverse.dynamics import generalized_forces
from biomech.model.constraints import assemble, constraint_terms
from biomech.model.load import load_model

REPO = Path(__file__).resolve().parents[1]
REF = REPO / "tests" / "reference" / "data"


@pytest.fixture(scope="module", params=["bouncingblock", "testmodel"])
def case(request, tmp_path_factory):
    if request.param == "bouncingblock":
        path = tmp_path_factory.mktemp("bb") / "bouncing_block.osim"
        path.write_bytes(gzip.decompress((REPO / "data/opensim-models-zoo/BouncingBlock/bouncing_block.osim.gz").read_bytes()))
    else:
        path = REF / "constraints_test_model.osim"
    model = load_model(path, muscles=False)
    ref = dict(np.load(REF / f"constraints_{request.param}.npz"))
    order = [list(ref["coord_names"]).index(n) for n in model.coord_names]
    for k in ("q0", "q", "u", "udot", "tau"):
        ref[k] = ref[k][:, order]
    return request.param, model, ref


def test_constraints_are_read(case):
    name, model, _ = case
    kinds = sorted(c.kind for c in model.spec.constraints)
    assert kinds == (["point_on_line"] * 2 if name == "bouncingblock" else ["constant_distance", "point", "weld"])


def test_assembly_matches_opensim(case):
    name, model, ref = case
    worst = 0.0
    for q0, q_os in zip(ref["q0"], ref["q"]):
        e_os, _, _ = constraint_terms(model, q_os)
        assert np.abs(e_os).max() < 1e-8  # OpenSim's assembled pose satisfies our equations
        q = assemble(model, q0)
        worst = max(worst, float(np.abs(q - q_os).max()))
    print(f"{name}: assembled coordinates vs OpenSim, max {worst:.1e}")
    assert worst < 1e-6


def test_constrained_accelerations_match_opensim(case):
    name, model, ref = case
    worst = 0.0
    for q, u, ud in zip(ref["q"], ref["u"], ref["udot"]):
        _, G, _ = constraint_terms(model, q, u, compat=True)
        assert np.abs(G @ u).max() < 1e-9  # OpenSim's projected speeds satisfy our velocity equations
        a, _ = constrained_accelerations(model, q, u, compat=True)
        worst = max(worst, float(np.abs(a - ud).max()))
    print(f"{name}: constrained accelerations vs OpenSim realizeAcceleration, max {worst:.1e}")
    assert worst < 1e-8


def test_inverse_dynamics_ignores_constraints_as_opensim(case):
    """OpenSim's InverseDynamicsSolver (and Tool) ignore constraints: so does biomech's ID."""
    name, model, ref = case
    tau = generalized_forces(model, ref["q"], ref["u"], ref["udot"], simbody_compat=True)
    assert np.abs(tau - ref["tau"]).max() < 1e-8


def test_constraint_jacobian_and_bias_are_derivatives(case):
    """G = de/dq along the speeds, b = d(G v)/dt - G a, by central differences (exact speeds)."""
    _, model, ref = case
    q, v = ref["q"][0], ref["u"][0]
    h = 1e-6
    e_p, G_p, _ = constraint_terms(model, q + h * v, v)
    e_m, G_m, _ = constraint_terms(model, q - h * v, v)
    _, G, b = constraint_terms(model, q, v)
    assert np.abs((e_p - e_m) / (2 * h) - G @ v).max() < 1e-7
    assert np.abs((G_p @ v - G_m @ v) / (2 * h) - b).max() < 1e-5
