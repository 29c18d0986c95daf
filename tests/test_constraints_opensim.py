"""Body constraints (PointOnLine, Point, Weld, ConstantDistance) against OpenSim 4.6
(tests/reference/make_constraints.py): assembly, constrained accelerations, inverse dynamics;
and identities of the constraint equations."""
from __future__ import annotations

import gzip
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from biomech.forward.constraints import constrained_accelerations
from biomech.inverse.dynamics import generalized_forces
from biomech.model.constraints import assemble, constraint_terms, velocity_jacobian
from biomech.tools.load import load_model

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
    _, model, ref = case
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


def _arm26_with_rod(tmp_path):
    """arm26 with a ConstantDistanceConstraint from the hand to a ground point (one dof left)."""
    from biomech.model.kinematics import body_poses

    text = gzip.decompress((REPO / "data/opensim-models-zoo/Arm26/arm26.osim.gz").read_bytes()).decode()
    plain = tmp_path / "arm26.osim"
    plain.write_text(text)
    arm = load_model(plain, muscles=False)
    q = np.zeros(arm.nq)
    q[arm.coord_index("r_shoulder_elev")], q[arm.coord_index("r_elbow_flex")] = 0.6, 1.2
    p, R = body_poses(arm, q)
    b = arm.body_index("r_ulna_radius_hand")
    x = p[b] + R[b] @ np.array([0.0, -0.25, 0.05])
    ground = x + 0.35 * np.array([1.0, 0.2, 0.4]) / np.linalg.norm([1.0, 0.2, 0.4])
    rod = """<ConstraintSet name="constraintset"><objects>
      <ConstantDistanceConstraint name="hand_rod"><isEnforced>true</isEnforced>
        <socket_body_1>/bodyset/r_ulna_radius_hand</socket_body_1><socket_body_2>/ground</socket_body_2>
        <location_body_1>0.0 -0.25 0.05</location_body_1><location_body_2>{} {} {}</location_body_2>
        <constant_distance>0.35</constant_distance></ConstantDistanceConstraint></objects></ConstraintSet>""".format(*ground)
    import re
    text = re.sub(r"<ConstraintSet[^>]*>.*?</ConstraintSet>|<ConstraintSet[^>]*/>", "", text, flags=re.DOTALL)
    text = text.replace("</ForceSet>", "</ForceSet>" + rod, 1)
    path = tmp_path / "arm26_rod.osim"
    path.write_text(text)
    return load_model(path)


def test_static_optimization_leaves_the_constraint_force_free(tmp_path):
    """Rigid SO on a constrained motion: the muscles' and reserves' generalized forces differ
    from ID's by a constraint force G^T lambda only, and replaying them through the constrained
    forward dynamics gives the motion's accelerations."""
    from biomech.inverse.static_optimization import static_optimization
    from biomech.io.storage import Table

    model = _arm26_with_rod(tmp_path)
    s_i, e_i = model.coord_index("r_shoulder_elev"), model.coord_index("r_elbow_flex")
    t = np.linspace(0, 1, 201)
    q = np.zeros((t.size, model.nq))
    q[:, s_i] = 0.7 + 0.1 * np.sin(2 * np.pi * t)
    e = 1.2
    for k in range(t.size):  # elbow from the rod by Newton
        for _ in range(30):
            q[k, e_i] = e
            r, G, _ = constraint_terms(model, q[k])
            e -= r[0] / G[0, e_i]
        q[k, e_i] = e
        assert abs(constraint_terms(model, q[k])[0][0]) < 1e-12
    table = Table(None, "rod", t, list(model.coord_names), q)
    res = static_optimization(model, table, reserves=1.0, t0=0.2, t1=0.8, accelerations="spline")
    assert (res.status == "optimal").all()
    kin = res.details.kinematics
    geo = model.muscles.paths.evaluate(model, kin.q, kin.v)
    worst_rod, worst_acc, load, incons = 0.0, 0.0, 0.0, 0.0
    for k in range(0, kin.time.size, 10):
        tau_m = geo.moment_arms[k].T @ res.muscle_force[k]
        tau_r = np.zeros(model.nq)
        for j, name in enumerate(res.actuator_names):
            tau_r[model.coord_index(name.replace("reserve_", "").split("/")[-1])] += res.actuator_force[k, j]
        r = res.details.tau_id[k] - tau_m - tau_r
        _, G, _ = constraint_terms(model, kin.q[k])
        lam = np.linalg.lstsq(G.T, r, rcond=None)[0]
        worst_rod = max(worst_rod, float(np.abs(r - G.T @ lam).max()))
        load = max(load, float(np.abs(r).max()))
        a, _ = constrained_accelerations(model, kin.q[k], kin.v[k], tau_m + tau_r)
        # the target accelerations (splines) keep the rod only approximately: the replay must give
        # their M-orthogonal projection onto G a + b = 0
        qp = model.cmap.q_pin(kin.q[k])
        J = velocity_jacobian(model, kin.q[k])
        Mp = pin.crba(model.pin, model.data(), qp)
        M = J.T @ (np.triu(Mp) + np.triu(Mp, 1).T) @ J
        _, Gv, bv = constraint_terms(model, kin.q[k], kin.v[k])
        Mi_Gt = np.linalg.solve(M, Gv.T)
        a_proj = kin.a[k] - Mi_Gt @ np.linalg.solve(Gv @ Mi_Gt, Gv @ kin.a[k] + bv)
        worst_acc = max(worst_acc, float(np.abs(a - a_proj).max()))
        incons = max(incons, float(np.abs(a - kin.a[k]).max()))
    print(f"SO with a rod: residual outside G^T lambda {worst_rod:.1e} N m (constraint force up to {load:.2f} N m); "
          f"replayed accelerations within {worst_acc:.1e} rad/s^2 of the constraint-consistent targets "
          f"(targets off the constraint by up to {incons:.1e})")
    assert load > 0.1 and worst_rod < 1e-6 * load
    assert worst_acc < 1e-8


def test_forward_simulation_with_constraints_matches_opensim(case):
    """Gravity only, from OpenSim's first state: biomech's simulate (DOP853, rtol 1e-11) against
    OpenSim's Manager (accuracy 1e-10) over 0.5 s; the constraints hold along the way."""
    from biomech.forward.simulation import simulate

    name, model, ref = case
    q0, u0 = ref["q"][0], ref["u"][0].copy()
    v0 = u0.copy()
    for g in model.cmap.angular:  # OpenSim's Ball/Free speeds are angular velocities; biomech's are rates
        G, _ = g.velocity_map(q0[g.coords][None], u0[g.coords][None])
        v0[g.coords] = G[0] @ u0[g.coords]
    res = simulate(model, initial_state={"q": q0, "v": v0}, t1=0.5, method="DOP853", rtol=1e-11, atol=1e-12,
                   t_eval=ref["sim_t"], model_forces=False, muscles=False)
    order = [list(ref["coord_names"]).index(n) for n in model.coord_names]
    sim_q = np.load(REF / f"constraints_{name}.npz")["sim_q"][:, order]
    dq = np.abs(res.q - sim_q).max()
    drift = max(np.abs(constraint_terms(model, qk)[0]).max() for qk in res.q)
    print(f"{name}: forward simulation vs OpenSim over 0.5 s, max coordinate difference {dq:.1e}; "
          f"constraint drift {drift:.1e}")
    assert dq < 1e-6
    assert drift < 1e-7


def test_static_optimization_with_a_constraint_matches_opensim():
    """arm26 with a hand rod (one degree of freedom left), a motion that keeps it: rigid SO
    against OpenSim's StaticOptimization (AnalyzeTool, its constrained forward dynamics)."""
    from biomech.inverse.static_optimization import static_optimization
    from biomech.io.storage import read_storage

    model = load_model(REF / "constraints_arm26_rod.osim")
    motion = read_storage(REF / "constraints_arm26_rod_motion.mot")
    res = static_optimization(model, motion, t0=0.2, t1=0.8)
    ref = read_storage(REF / "so_arm26_rod_activation.sto")
    assert (res.status == "optimal").all()
    assert res.time.size == ref.time.size and np.abs(res.time - ref.time).max() < 1e-9
    A = np.column_stack([ref.column(n) for n in res.muscle_names])
    d = np.abs(res.activation - A)
    import dataclasses
    free = dataclasses.replace(model, spec=dataclasses.replace(model.spec, constraints=[]))
    d_free = np.abs(static_optimization(free, motion, t0=0.2, t1=0.8).activation - A)
    print(f"arm26 rod SO vs OpenSim: activations max {d.max():.1e}, RMS {np.sqrt(np.mean(d ** 2)):.1e} "
          f"(ignoring the rod: max {d_free.max():.2f})")
    # the level of the unconstrained gait2392 parity (max 7e-3, RMS 2e-3: OpenSim's optimizer);
    # TRIlong crosses three wrap objects
    assert d.max() < 5e-3 and np.sqrt(np.mean(d ** 2)) < 1e-3
    assert d_free.max() > 0.1
