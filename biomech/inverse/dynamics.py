"""Inverse dynamics: generalized forces from motion and external loads.

``tau = J^T rnea(phi(q), J v, J a + Jdot v, f_ext)`` through the coordinate map; gravity
and the external loads act, muscles do not (OpenSim's ``forces_to_exclude = Muscles``).
Residuals are the wrench the root joint (pelvis) has to supply: a consistent trial needs
little of it.
"""
from __future__ import annotations

import time as _time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from biomech.errors import DataError
from biomech.dataframe import to_dataframe
from biomech.io.storage import write_storage
from biomech.model.loads import SampledLoad, body_support, row_cross, sample_external_loads, world_wrench
from biomech.model.simbody_compat import simbody_acceleration_correction
from biomech.numerics.coordinates import CoordinateSeries, prepare_coordinates
from biomech.options import require_object

#: Residual thresholds of Hicks, Uchida, Seth, Rajagopal & Delp (2015) "Is my model good
#: enough?", J Biomech Eng 137:020905 (RRA guidance): peak residual force below 5% of the
#: peak external force (here taken as body weight), peak residual moment below 1% of
#: COM height times the peak external force.
RESIDUAL_FORCE_LIMIT = 0.05
RESIDUAL_MOMENT_LIMIT = 0.01


def generalized_force_labels(model) -> list[str]:
    """OpenSim's InverseDynamicsTool column names: ``<coord>_moment`` for rotational
    coordinates, ``<coord>_force`` otherwise."""
    return [f"{n}_moment" if m == "rotational" else f"{n}_force" for n, m in zip(model.coord_names, model.coord_motion)]


@dataclass(frozen=True)
class InverseDynamicsResult:
    """Joint moments of a trial.

    ``tau`` (n, nq): N m for rotational, N for translational coordinates, in the model's
    coordinate order. ``residual_force`` (n, 3) N and ``residual_moment`` (n, 3) N m: the
    root joint's wrench in ground axes about the root body's centre of mass.
    """

    time: np.ndarray
    tau: np.ndarray
    coord_names: tuple
    labels: tuple
    kinematics: CoordinateSeries
    residual_force: np.ndarray
    residual_moment: np.ndarray
    root_body: str
    body_weight: float
    com_height: float
    timings: dict = field(default_factory=dict)

    def column(self, coord: str) -> np.ndarray:
        try:
            return self.tau[:, self.coord_names.index(coord)]
        except ValueError:
            raise DataError(f"no coordinate {coord!r} in this result (has: {', '.join(self.coord_names)})") from None

    def residual_summary(self) -> dict:
        """Peak and RMS residuals, as % of body weight (force) and of body weight times COM
        height (moment), with the Hicks et al. 2015 limits."""
        fmag = np.linalg.norm(self.residual_force, axis=1)
        mmag = np.linalg.norm(self.residual_moment, axis=1)
        bw, h = self.body_weight, self.com_height
        peak_f = 100.0 * fmag.max() / bw
        peak_m = 100.0 * mmag.max() / (bw * h)
        return {"root_body": self.root_body,
                "force_peak_N": float(fmag.max()), "force_rms_N": float(np.sqrt(np.mean(fmag ** 2))),
                "force_peak_pct_bw": float(peak_f),
                "moment_peak_Nm": float(mmag.max()), "moment_rms_Nm": float(np.sqrt(np.mean(mmag ** 2))),
                "moment_peak_pct_bw_h": float(peak_m),
                "force_ok": bool(peak_f <= 100 * RESIDUAL_FORCE_LIMIT),
                "moment_ok": bool(peak_m <= 100 * RESIDUAL_MOMENT_LIMIT)}

    def output_files(self, out_dir, name: str) -> dict:
        """The files :meth:`write` writes, by kind: ``id`` (``<name>_id.sto``) and ``residuals``."""
        out = Path(out_dir)
        return {"id": out / f"{name}_id.sto", "residuals": out / f"{name}_id_residuals.sto"}

    def write(self, out_dir, name: str) -> list[Path]:
        """Write ``<out_dir>/<name>_id.sto`` as OpenSim's InverseDynamicsTool does (N m and N) and
        ``<name>_id_residuals.sto`` (root residual force FX FY FZ N, moment MX MY MZ N m); returns
        the paths written."""
        files = self.output_files(out_dir, name)
        files["id"].parent.mkdir(parents=True, exist_ok=True)
        write_storage(files["id"], self.time, list(self.labels), self.tau, name="Inverse Dynamics", in_degrees=False)
        write_storage(files["residuals"], self.time, ["FX", "FY", "FZ", "MX", "MY", "MZ"],
                      np.column_stack([self.residual_force, self.residual_moment]), name="Residuals")
        return list(files.values())

    def to_pandas(self):
        """The generalized forces as a DataFrame: time index (s), OpenSim's column names, units in
        ``attrs['units']`` (needs the optional ``pandas`` extra)."""
        units = {lab: ("N m" if lab.endswith("_moment") else "N") for lab in self.labels}
        return to_dataframe(self.time, list(self.labels), self.tau, units, name="inverse dynamics")

    def __repr__(self) -> str:
        return (f"InverseDynamicsResult({self.time.size} frames {self.time[0]:.3f}-{self.time[-1]:.3f} s, "
                f"{len(self.coord_names)} coordinates, root {self.root_body!r})") if self.time.size else \
            "InverseDynamicsResult(0 frames)"


def _root_joint(model) -> tuple[int, int]:
    """(first Pinocchio joint of the root body's chain, model body index of the root body)."""
    for b, jid in enumerate(model.body_joint_ids):
        if jid:  # supports[j] is the path universe -> j: its second entry is the chain's first joint
            return int(model.pin.supports[int(jid)][1]), b
    return 0, -1


def generalized_forces(model, q, v, a, loads: list[SampledLoad] | None = None, data: pin.Data | None = None,
                       with_residuals: bool = False, simbody_compat: bool = False):
    """Generalized forces (n, nq) for q, v, a (n, nq) (or (nq,)); ``loads`` sampled at the
    same frames. With ``with_residuals`` also returns the root wrench (force (n, 3) N,
    moment (n, 3) N m about the root body's COM, ground axes) and the root body index.
    ``simbody_compat`` reproduces Simbody's approximate velocity terms of CustomJoints whose
    rotations share one coordinate (see :mod:`biomech.model.simbody_compat`)."""
    q = np.asarray(q, dtype=float)
    single = q.ndim == 1
    tau, res_f, res_m, root_b, _ = _solve(model, q, v, a, loads, data, with_residuals, simbody_compat)
    if single:
        tau = tau[0]
    if with_residuals:
        return tau, res_f, res_m, root_b
    return tau


def _com_frames(n: int) -> range:
    """The frames whose whole-body centre of mass sets the COM height (about ten)."""
    return range(0, n, max(1, n // 10))


def _solve(model, q, v, a, loads, data, with_residuals: bool, simbody_compat: bool, com_frames=()):
    """:func:`generalized_forces` for (n, nq) arrays; also the whole-body centres of mass
    (len(com_frames), 3) m in ground at the frames ``com_frames``.

    Per frame only Pinocchio runs: kinematics and joint Jacobians when there are loads, RNEA,
    and the root joint's wrench and the root body's COM read through live references into
    ``data`` (boost.python's vector proxies follow the data); the loads' wrenches, their
    generalized forces ``J^T w`` and the residuals are formed for all frames at once after."""
    q, v, a = (np.asarray(x, dtype=float).reshape(-1, model.nq) for x in (q, v, a))
    n = q.shape[0]
    d = data if data is not None else model.data()
    cmap = model.cmap
    # CoordinateMap.states and .tau_user, with the coordinate functions' derivatives
    # evaluated once (the same arithmetic)
    qp, d1, d2 = cmap.values_and_derivatives(q)
    vc = v[..., cmap.pin_coord]
    vp = d1 * vc
    ap = d1 * a[..., cmap.pin_coord] + d2 * vc * vc
    if simbody_compat:
        ap = ap + simbody_acceleration_correction(model, q, v)
    tau_pin = np.empty((n, cmap.npin))
    root_j, root_b = _root_joint(model)
    pm = model.pin
    loads = loads or None
    need_frames = bool(loads) and any(L.force_frame >= 0 or L.point_frame >= 0 or L.point is None for L in loads)
    J = np.empty((n, 6, cmap.npin)) if loads else None
    root = with_residuals and root_j > 0
    root_w = np.zeros((n, 6))  # root joint wrench without the loads: world axes, about the origin
    root_c = np.zeros((n, 3))  # root body COM in ground
    frame_bodies = sorted({b for L in loads for b in (L.body, L.force_frame, L.point_frame) if b >= 0}) \
        if need_frames else []
    X = {b: np.empty((n, 4, 4)) for b in frame_bodies}  # placements of the bodies loads are given in
    fids = [int(model.body_frame_ids[b]) for b in frame_bodies]
    if root:
        fr = pm.frames[int(model.body_frame_ids[root_b])]
        com_j = fr.placement.act(model.spec.bodies[root_b].com)  # root body COM in its joint's frame
        M_root, f_root, M_com = d.oMi[root_j], d.f[root_j], d.oMi[int(fr.parentJoint)]
    com_at = {k: i for i, k in enumerate(com_frames)}
    com = np.empty((len(com_at), 3))
    oMf = d.oMf
    rnea, jacobians, kinematics = pin.rnea, pin.computeJointJacobians, pin.forwardKinematics
    center_of_mass, position = pin.centerOfMass, pin.KinematicLevel.POSITION
    for k, (qk, vk, ak) in enumerate(zip(qp, vp, ap)):
        if loads:
            jacobians(pm, d, qk)
            J[k] = d.J
            if need_frames:
                pin.updateFramePlacements(pm, d)
                for b, fid in zip(frame_bodies, fids):
                    X[b][k] = oMf[fid].homogeneous
        elif root or k in com_at:
            kinematics(pm, d, qk)
        if k in com_at:
            com[com_at[k]] = center_of_mass(pm, d, position)
        tau_pin[k] = rnea(pm, d, qk, vk, ak)
        if root:
            root_w[k] = M_root.act(f_root).vector
            root_c[k] = M_com.act(com_j)
    if loads:
        # rnea(f_ext) = rnea - sum_l J_l^T w_l, with w_l the load's wrench about the ground origin
        support = body_support(model, sorted({L.body for L in loads}))
        for L in loads:
            W = world_wrench(L, X)
            tau_pin -= np.einsum("nc,ncj->nj", W, J) * support[L.body]
            root_w -= W
    res_f = root_w[:, :3]
    res_m = root_w[:, 3:] - row_cross(root_c, res_f)
    tau = (d1 * tau_pin) @ cmap.selection
    return tau, res_f, res_m, root_b, com


def inverse_dynamics(model, coordinates, external_loads=None, *, t0: float | None = None,
                         t1: float | None = None, lowpass: float | None = None,
                         differentiator: str = "quintic", simbody_compat: bool = False) -> InverseDynamicsResult:
    """Inverse dynamics of a trial, as OpenSim's InverseDynamicsTool runs it.

    ``coordinates``: a :class:`~biomech.io.storage.Table`; ``external_loads``: an
    :class:`~biomech.io.external_loads.ExternalLoads` or None (files: :func:`biomech.tools.inverse_dynamics.inverse_dynamics`,
    ``bm.inverse_dynamics``); ``lowpass`` in Hz (None: no filter). ``simbody_compat``
    reproduces OpenSim's approximate velocity terms for coupled CustomJoints (the walker knee);
    the default is the exact dynamics.
    """
    tic = _time.perf_counter()
    require_object(coordinates, "coordinates", "bm.inverse_dynamics")
    require_object(external_loads, "external_loads", "bm.inverse_dynamics")
    kin = prepare_coordinates(model, coordinates, t0, t1, lowpass, differentiator)
    loads = None
    if external_loads is not None:
        loads = sample_external_loads(model, external_loads, kin.time)
    toc = _time.perf_counter()
    # a fresh work buffer (pin.Data(model) costs a third of model.createData(), same content)
    tau, rf, rm, root_b, com = _solve(model, kin.q, kin.v, kin.a, loads, pin.Data(model.pin), True, simbody_compat,
                                      com_frames=_com_frames(kin.q.shape[0]))
    done = _time.perf_counter()
    g = float(np.linalg.norm(model.gravity))
    bw = model.total_mass * g
    return InverseDynamicsResult(
        time=kin.time, tau=np.atleast_2d(tau), coord_names=model.coord_names,
        labels=tuple(generalized_force_labels(model)), kinematics=kin,
        residual_force=rf, residual_moment=rm,
        root_body=model.body_names[root_b] if root_b >= 0 else "",
        body_weight=bw, com_height=_mean_height(model, com),
        timings={"prepare_s": toc - tic, "solve_s": done - toc})


def _mean_height(model, com: np.ndarray) -> float:
    """Mean height along -gravity of centres of mass (k, 3) (m); 1 m without any."""
    up = -model.gravity / np.linalg.norm(model.gravity)
    h = [float(up @ c) for c in com]
    return float(np.mean(h)) if h else 1.0
