"""Force elements of forward dynamics: compliant contact (Hunt-Crossley, smooth sphere/half-space),
CoordinateLimitForce, the jumper dropped onto the ground, stop events."""
import warnings

import numpy as np
import pytest

import biomech as bm
from biomech.forward.contact import ContactModel
from biomech.forward.dynamics import ForwardModel
from biomech.forward.events import body_height, contact_force
from biomech.forward.forces import CoordinateForces
from biomech.forward.integrate import integrate
from biomech.spec.forces import (ContactGeometrySpec, ForceSpecs, SmoothSphereHalfSpaceForceSpec,
                                 checked_forces)
from conftest import DATA

JUMPER = DATA / "jumper" / "DynamicJumperModel.osim"
G = 9.80665


@pytest.fixture(scope="module")
def jumper():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return bm.load_model(JUMPER, muscles=False)


def test_hunt_crossley_sphere_on_ground(jumper):
    """One sphere pressed into the platform by d at normal and tangential speeds: Simbody's
    Hertz-Hunt-Crossley law with the stiffness/dissipation blend of two equal surfaces."""
    specs = checked_forces(jumper.spec)
    cm = ContactModel(jumper, specs)
    k = cm.names.index("foot_r.r_heel_lat.platform")
    slot = cm.sphere_slot[k]
    R, c_local = cm.radius[k], cm.center_local[k]
    d, vn, vt = 2e-4, 0.3, np.array([0.05, 0.0, 0.02])  # vn > 0: approaching (moving down)
    X = np.tile(np.eye(4), (1 + len(jumper.body_names), 1, 1))
    X[1:, 1, 3] = 10.0  # every other body well above the ground
    X[slot, :3, 3] = np.array([0.3, R - d, -0.1]) - c_local
    twists = np.zeros((X.shape[0], 6))
    twists[slot, :3] = np.array([vt[0], -vn, vt[2]])  # a translating body: point velocity = linear part
    slots, W, F = cm.evaluate(X, twists)
    Fk = F[k]
    kk, c = 1e8 / 2, 0.5  # k1 s1 with s1 = 1/2; c1 s1 + c2 s2
    f = 4.0 / 3.0 * kk * d * np.sqrt(R * kk * d) * (1 + 1.5 * c * vn)
    us = ud = 0.9
    uv = 0.6
    vs = np.linalg.norm(vt)
    vr = vs / 0.1
    ff = f * (min(vr, 1.0) * (ud + 2 * (us - ud) / (1 + vr * vr)) + uv * vs)
    np.testing.assert_allclose(Fk, np.array([0.0, f, 0.0]) - ff * vt / vs, rtol=1e-12)
    # the wrench acts at the middle of the overlap
    point = np.array([0.3, -d / 2, -0.1])
    np.testing.assert_allclose(W[k, 3:], np.cross(point, Fk), rtol=1e-10, atol=1e-9)
    others = cm.sphere_slot != slot
    assert np.all(F[others] == 0)  # the spheres of the other bodies are in the air


def test_smooth_sphere_half_space(jumper):
    """SmoothSphereHalfSpaceForce (Serrancoli & Falisse): the smoothed Hertz and Hunt-Crossley
    terms, with k = stiffness^(2/3) / 2."""
    geom = {"floor": ContactGeometrySpec("floor", "ContactHalfSpace", "ground",
                                         np.array([[0, 1, 0, 0], [-1, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])),
            "ball": ContactGeometrySpec("ball", "ContactSphere", "calcn_r", np.eye(4), 0.03)}
    spec = SmoothSphereHalfSpaceForceSpec("s", "ball", "floor", 1e6, 2.0, 0.8, 0.8, 0.5, 0.2, 1e-5, 300.0, 50.0)
    cm = ContactModel(jumper, ForceSpecs(smooth_contacts=(spec,), geometry=geom))
    slot = 1 + jumper.body_index("calcn_r")
    d, vn = 0.004, 0.1
    X = np.tile(np.eye(4), (1 + len(jumper.body_names), 1, 1))
    X[slot, 1, 3] = 0.03 - d
    tw = np.zeros((X.shape[0], 6))
    tw[slot, 1] = -vn
    _, _, F = cm.evaluate(X, tw)
    k = 0.5 * 1e6 ** (2 / 3)
    fh = 4 / 3 * k * np.sqrt(0.03 * k) * (d * d + 1e-5) ** 0.75 * (0.5 + 0.5 * np.tanh(300 * d))
    f = fh * (1 + 1.5 * 2.0 * vn) * (0.5 + 0.5 * np.tanh(50 * (vn + 2 / (3 * 2.0))))
    np.testing.assert_allclose(F[0], [0.0, f, 0.0], rtol=1e-12)


def test_coordinate_limit_force_is_opensims(jumper):
    """CoordinateLimitForce: quintic step stiffnesses past the limits, damping scaled by them;
    derivatives against finite differences."""
    spec = [s for s in checked_forces(jumper.spec).limit_forces if s.name == "KneeLimit_r"][0]
    cf = CoordinateForces(jumper, [spec])
    c = jumper.coord_index("knee_angle_r")
    w = np.pi / 180
    K, damp, trans, up, lo = 20 / w, 0.25 / w, 10 * w, 0.0, -120 * w

    def step(x, x0, x1):
        t = np.clip((x - x0) / (x1 - x0), 0, 1)
        return 10 * t ** 3 - 15 * t ** 4 + 6 * t ** 5

    for angle, speed in ((5 * w, 0.5), (15 * w, -1.0), (-60 * w, 2.0), (-125 * w, 0.3), (-135 * w, -0.2)):
        q = np.zeros(jumper.nq)
        v = np.zeros(jumper.nq)
        q[c], v[c] = angle, speed
        tau, dq, dv = cf.evaluate(q, v)
        ku, kl = K * step(angle, up, up + trans), K * (1 - step(angle, lo - trans, lo))
        expect = -ku * (angle - up) + kl * (lo - angle) - damp * (ku / K + kl / K) * speed
        np.testing.assert_allclose(tau[c], expect, rtol=1e-12, atol=1e-12)
        h = 1e-7
        qp, qm = q.copy(), q.copy()
        qp[c] += h
        qm[c] -= h
        np.testing.assert_allclose(dq[c], (cf.evaluate(qp, v)[0][c] - cf.evaluate(qm, v)[0][c]) / (2 * h),
                                   rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(dv[c], -damp * (ku / K + kl / K), rtol=1e-12, atol=1e-12)


def _drop_model(jumper, height):
    """The jumper with every coordinate but the pelvis locked, its lowest sphere `height` m
    above the platform."""
    free = [n for n in jumper.coord_names if n.startswith("pelvis")]
    locked = [n for n in jumper.coord_names if n not in free]
    q = jumper.default_q()
    fm = ForwardModel(jumper, q_fixed=q, locked=locked)
    x = fm.initial_state(q)
    ev = fm.evaluate(0.0, x)
    cm = fm.contact
    centers = np.einsum("kij,kj->ki", ev.X[cm.sphere_slot, :3, :3], cm.center_local) + ev.X[cm.sphere_slot, :3, 3]
    q[jumper.coord_index("pelvis_ty")] += height - (centers[:, 1] - cm.radius).min()
    fm = ForwardModel(jumper, q_fixed=q, locked=locked)
    return fm, fm.initial_state(q)


def test_jumper_dropped_onto_the_ground_comes_to_rest_on_its_weight(jumper):
    fm, x0 = _drop_model(jumper, 0.005)
    res = integrate(fm, x0, 0.0, 0.8, method="semi-implicit", step=2e-3, jacobian_interval=2,
                    t_eval=np.linspace(0.6, 0.8, 5))
    weight = jumper.total_mass * G
    grf = np.array([fm.evaluate(t, x).contact_force[:, 1].sum() for t, x in zip(res.time, res.x)])
    speed = np.abs(res.x[:, fm.layout.w]).max()
    print(f"jumper at rest: vertical GRF / body weight = {grf[-1] / weight:.6f}, largest speed {speed:.1e}")
    assert speed < 1e-3
    np.testing.assert_allclose(grf, weight, rtol=0.01)


def test_stop_events_at_the_free_fall_time(jumper):
    """A body-height event and a touch-down event fire when the free fall of d takes the lowest
    sphere to the ground: t = sqrt(2 d / g)."""
    d = 0.01
    fm, x0 = _drop_model(jumper, d)
    ev = fm.evaluate(0.0, x0)
    y0 = ev.X[1 + jumper.body_index("pelvis"), 1, 3]
    fall = body_height(fm, "pelvis", height=y0 - d, direction=-1.0)
    touch = contact_force(fm, threshold=1.0, direction=1.0)
    t_fall = np.sqrt(2 * d / G)
    res = integrate(fm, x0, 0.0, 0.2, rtol=1e-8, atol=1e-10, events=[fall])
    assert res.status == 1 and abs(res.t_events[0][0] - t_fall) < 1e-6
    res = integrate(fm, x0, 0.0, 0.2, rtol=1e-8, atol=1e-10, events=[touch])
    assert res.status == 1 and t_fall < res.t_events[0][0] < t_fall + 1e-4
