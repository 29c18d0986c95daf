# Over 600 lines: one solver (problem and Jacobians, set-up, damped Gauss-Newton/Newton per frame) sharing _Problem.
"""Marker-based inverse kinematics: one weighted least-squares problem per frame.

For each frame the coordinates q minimise OpenSim's InverseKinematicsSolver cost (Simbody's
``Assembler`` with a ``Markers`` goal and one ``QValue`` goal per coordinate task)::

    C(q) = 1/2 sum_i w_i |m_i(q) - o_i|^2 / sum_i w_i  +  1/2 sum_j w_j (q_j - t_j)^2

over the markers i observed in the frame (o_i the measured positions, m_i the model's, in m;
a marker missing in a frame (NaN) is skipped, and the normalising sum runs over the markers
present, as Simbody does) and the coordinate tasks j (targets t_j in rad or m).

Semantics of OpenSim 4.6 (``AssemblySolver::setupGoals``, ``InverseKinematicsTool::run``):

- coordinate ranges are bounds only for coordinates the model marks ``clamped``
  (``bounds="clamped"``, default; ``"all"`` bounds every coordinate by its range, ``"none"``
  none);
- locked coordinates are held at their default value and a coordinate task on one is dropped;
- CoordinateCouplerConstraints are enforced exactly: the dependent coordinate follows
  ``scale * f(independent)`` (OpenSim enforces them with ``constraint_weight``; with the
  default, infinite, weight that is the same thing);
- the frames solved are those nearest to t0 and t1 in the marker table; the first frame starts
  from the model's default pose (or ``q0``), every other one from the previous solutions
  (OpenSim: from the previous solution; see ``warm_start``).

Solver: Gauss–Newton, then Newton near the solution, safeguarded by Levenberg–Marquardt
damping, on the free coordinates (unlocked, not dependent). Each iteration evaluates
Pinocchio's forward kinematics and world-frame joint Jacobian (``pin.computeJointJacobians``)
once. The Jacobian of every marker is the LOCAL_WORLD_ALIGNED Jacobian of a frame at the
marker (``v_k + w_k x p`` from the columns of the joints supporting the marker's body),
built for all markers in one vectorised step and mapped to the user's coordinates through
the coordinate map (``J_pin @ dq_pin/dq @ dq/dx``). The Newton Hessian is exact:
Gauss–Newton's ``J'J`` plus the second-order marker terms (``d2 m / dq_j dq_k = w_j x
dm/dq_k`` for j an ancestor of k) and the curvature of the coordinate map, so the final
convergence is quadratic; far from a minimum (long Gauss–Newton steps) or where that
Hessian is not positive definite, Gauss–Newton steps are taken. Bounds: variables on a
bound whose gradient points outwards are held, the others take the box-constrained step (a
small QP by ``qpsolvers``/daqp when the free step leaves the box). Frames are warm-started
from the previous solutions (linear extrapolation by default); with bounds, the first frame
is also solved without them and then with them from that solution projected into the box,
and the better of the two kept (from a far start the box can stop the descent on a face).
"""
from __future__ import annotations

import bisect
import time as _time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy.linalg import lapack as _lapack

import biomech.validate as validate
from biomech.dataframe import to_dataframe
from biomech.errors import DataError
from biomech.io.ik_setup import IKSetup, IKTaskSet
from biomech.io.storage import write_storage
from biomech.numerics.coordinates import coordinate_label, natural_quintic
from biomech.options import require_object
from biomech.spec import functions as _fn

__all__ = ["IKResult", "inverse_kinematics", "marker_jacobians"]

BOUNDS = ("clamped", "all", "none")


# ----------------------------------------------------------------------------- result


@dataclass(frozen=True)
class IKResult:
    """Inverse-kinematics solution of a marker trial.

    Attributes:
        time: (n,) s, the marker table's time stamps of the frames solved.
        q: (n, nq) coordinates, rad for rotations and m for translations, model order.
        coord_names, coord_motion: the model's coordinate names and motion types.
        marker_names: the markers in use (tracked and present in model and file), in file order.
        marker_weights: (n_markers,) their weights.
        marker_error: (n, n_markers) distance model-to-measured marker, m; NaN where a marker is
            missing in a frame.
        marker_error_rms: (n,) m, RMS of ``marker_error`` over the markers present
            (OpenSim divides by all markers in use; the two agree when none is missing).
        marker_error_max: (n,) m, the largest marker error.
        worst_marker: (n,) names of the marker with the largest error.
        total_squared_error: (n,) m^2, sum of squared marker errors (OpenSim's column).
        markers_present: (n,) number of markers used in each frame.
        cost: (n,) the minimised cost C(q) (see the module docstring).
        iterations: (n,) Levenberg–Marquardt iterations (Jacobian evaluations) per frame.
        converged: (n,) True where the estimated error left fell below ``tol``.
        timings: wall times (s): ``setup``, ``solve`` (all frames), ``per_frame``.
    """

    time: np.ndarray
    q: np.ndarray
    coord_names: tuple
    coord_motion: tuple
    marker_names: tuple
    marker_weights: np.ndarray
    marker_error: np.ndarray
    marker_error_rms: np.ndarray
    marker_error_max: np.ndarray
    worst_marker: np.ndarray
    total_squared_error: np.ndarray
    markers_present: np.ndarray
    cost: np.ndarray
    iterations: np.ndarray
    converged: np.ndarray
    timings: dict = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return int(self.time.shape[0])

    def column(self, coord: str) -> np.ndarray:
        """(n,) values of one coordinate, rad or m."""
        try:
            return self.q[:, self.coord_names.index(coord)]
        except ValueError:
            raise DataError(f"no coordinate {coord!r} in this result "
                            f"(has: {', '.join(self.coord_names)})") from None

    def q_opensim_units(self) -> np.ndarray:
        """(n, nq) with rotational coordinates in degrees, the others unchanged (OpenSim's
        rule for ``inDegrees=yes`` motion files)."""
        rot = np.array([m == "rotational" for m in self.coord_motion], dtype=bool)
        return np.where(rot, np.rad2deg(self.q), self.q)

    def write(self, out_dir, name: str) -> list[Path]:
        """Write ``<out_dir>/<name>_ik.mot`` (coordinates; rotational ones in degrees,
        ``inDegrees=yes``, as OpenSim's InverseKinematicsTool) and
        ``<out_dir>/<name>_ik_marker_errors.sto`` (OpenSim's columns ``total_squared_error``
        m^2, ``marker_error_RMS`` m, ``marker_error_max`` m, then ``<marker>_error`` m per
        marker in use, NaN where the marker is missing, with write_storage's warning). The
        folder is created if needed.

        Returns:
            The two paths written.
        """

        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        mot = write_storage(out / f"{name}_ik.mot", self.time, list(self.coord_names),
                            self.q_opensim_units(), name="Coordinates", in_degrees=True,
                            header={"Units": "S.I. units (second, meters, Newtons, ...); "
                                             "rotational coordinates in degrees"})
        labels = (["total_squared_error", "marker_error_RMS", "marker_error_max"]
                  + [f"{m}_error" for m in self.marker_names])
        data = np.column_stack([self.total_squared_error, self.marker_error_rms,
                                self.marker_error_max, self.marker_error])
        # NaN marks a marker missing in a frame (write_storage warns that OpenSim's legacy
        # Storage reader stops at NaN; TimeSeriesTable reads it)
        err = write_storage(out / f"{name}_ik_marker_errors.sto", self.time, labels, data,
                            name="Model Marker Errors from IK", in_degrees=False,
                            header={"missing_markers": "NaN in <marker>_error columns"})
        return [Path(mot), Path(err)]

    def to_pandas(self):
        """Coordinates (rad or m) as a DataFrame with a time index (s), ``attrs['units']`` and the
        per-frame marker RMS error (m) in the column ``marker_error_rms`` (needs the optional
        ``pandas`` extra)."""
        units = {c: ("rad" if m == "rotational" else "m") for c, m in zip(self.coord_names, self.coord_motion)}
        df = to_dataframe(self.time, list(self.coord_names), self.q, units, name="inverse kinematics")
        df["marker_error_rms"] = self.marker_error_rms
        df.attrs["units"]["marker_error_rms"] = "m"
        return df

    def __repr__(self) -> str:
        return (f"IKResult({self.time.size} frames, {len(self.coord_names)} coordinates, {len(self.marker_names)} "
                f"markers, {int(np.sum(~np.asarray(self.converged, bool)))} not converged)")


# ----------------------------------------------------------------------------- fast scalar maps


def _scalar_function(f):
    """``g(x) -> (f(x), f'(x), f''(x))`` for a Python float x. The coordinate map and the
    couplers are evaluated once per iteration at single points, where numpy's per-call
    overhead dominates; known OpenSim functions are evaluated in plain float arithmetic with
    the same formulas (and the same extrapolation) as :mod:`biomech.spec.functions`."""
    if isinstance(f, _fn.Multiplier):
        inner, s = _scalar_function(f.inner), float(f.scale)

        def mult(x):
            v, d, dd = inner(x)
            return s * v, s * d, s * dd
        return mult
    if isinstance(f, _fn.Linear):
        a, b = float(f.slope), float(f.intercept)
        return lambda x: (a * x + b, a, 0.0)
    if isinstance(f, _fn.Constant):
        c = float(f.c)
        return lambda x: (c, 0.0, 0.0)
    if isinstance(f, _fn.PiecewiseCubic):
        xs, ys, bs, cs, ds = (np.asarray(a, dtype=float).tolist() for a in (f.x, f.y, f.b, f.c, f.d))
        x0, xn, kmax = xs[0], xs[-1], max(len(xs) - 2, 0)
        roundoff = _fn.SIMM_ROUNDOFF

        def cubic(x):
            if x < x0:
                return ys[0] + (x - x0) * bs[0], bs[0], 0.0
            if x > xn:
                return ys[-1] + (x - xn) * bs[-1], bs[-1], 0.0
            k = min(max(bisect.bisect_right(xs, x) - 1, 0), kmax)
            if abs(x - xn) <= roundoff:
                return ys[-1], bs[-1], 2.0 * cs[-1]
            dx = x - xs[k]
            return (ys[k] + dx * (bs[k] + dx * (cs[k] + dx * ds[k])),
                    bs[k] + dx * (2.0 * cs[k] + 3.0 * dx * ds[k]),
                    2.0 * cs[k] + 6.0 * dx * ds[k])
        return cubic
    if isinstance(f, _fn.PiecewiseLinear):
        xs, ys, sl = f.x.tolist(), f.y.tolist(), f.slopes.tolist()
        kmax = len(xs) - 2

        def linear(x):
            k = min(max(bisect.bisect_right(xs, x) - 1, 0), kmax)
            return ys[k] + sl[k] * (x - xs[k]), sl[k], 0.0
        return linear
    if isinstance(f, _fn.Polynomial):
        c = [float(v) for v in f.coefficients]
        dc = [v * (len(c) - 1 - i) for i, v in enumerate(c[:-1])]
        ddc = [v * (len(dc) - 1 - i) for i, v in enumerate(dc[:-1])]

        def horner(coef, x):
            v = 0.0
            for a in coef:
                v = v * x + a
            return v

        return lambda x: (horner(c, x), horner(dc, x), horner(ddc, x))
    return lambda x: (float(f.value(x)), float(f.d1(x)), float(f.d2(x)))


# ----------------------------------------------------------------------------- the problem


# -[p]x as a (3, 3) matrix, flattened row-major: entries (row, col) = sign * p[component]
_SKEW_POS = np.array([1, 2, 3, 5, 6, 7])            # (0,1) (0,2) (1,0) (1,2) (2,0) (2,1)
_SKEW_COMP = np.array([2, 1, 2, 0, 1, 0])
_SKEW_SIGN = np.array([1.0, -1.0, -1.0, 1.0, 1.0, -1.0])
_RSKEW_COMP = _SKEW_COMP                              # +[r]x has the opposite signs
_RSKEW_SIGN = -_SKEW_SIGN


class _Problem:
    """Everything fixed over a trial, and the evaluation of residuals, Jacobians and the
    Newton Hessian at a point x of the free coordinates.

    Residuals: ``r = [sqrt(w_i / W) (m_i(q) - o_i) for markers; sqrt(w_j) (q_j - t_j) for
    tasks]`` so that the cost is ``r.r / 2``.
    """

    def __init__(self, model, marker_idx, task_coord, task_weight, bounds, constrained: bool = True):
        self.pm = model.pin
        self.data = model.data()
        nq = model.nq
        cmap = model.cmap
        # --- free coordinates: not locked, not the dependent of a coupler
        couplers = model.couplers if constrained else ()
        dependent = {model.coord_index(c.dependent) for c in couplers}
        locked = (np.asarray(model.coord_locked, dtype=bool) if constrained
                  else np.zeros(nq, dtype=bool))
        self.free = np.array([c for c in range(nq) if not locked[c] and c not in dependent], dtype=int)
        nf = self.free.size
        self.nf = nf
        self.nq = nq
        self.q_fixed = np.asarray(model.coord_default, dtype=float).copy()
        self.E0 = np.zeros((nq, nf))
        self.E0[self.free, np.arange(nf)] = 1.0
        self.couplers = [(model.coord_index(c.dependent), model.coord_index(c.independent),
                          _scalar_function(c.function), float(c.scale_factor))
                         for c in couplers]
        # --- coordinate map: pin dof k = f_k(q[pin_coord[k]])
        self.pin_coord = cmap.pin_coord.copy()
        # multi-coordinate joints: their six dofs are q_pin = phi(q[coords]) with the dense
        # Jacobian G_b = d phi / dq (exact speeds; biomech.model.joint_blocks)
        self.blocks = tuple(cmap.blocks)
        in_block = np.zeros(cmap.npin, dtype=bool)
        for b in self.blocks:
            in_block[b.pin_dofs] = True
        self.nonident = [(k, int(cmap.pin_coord[k]), _scalar_function(f))
                         for k, f in enumerate(cmap.functions) if not f.is_identity and not in_block[k]]
        self.npin = cmap.npin
        self.EP0 = self.E0[self.pin_coord]
        # --- markers: location in the frame of the Pinocchio joint carrying the body
        fids = [int(model.marker_frame_ids[i]) for i in marker_idx]
        joints = [int(self.pm.frames[f].parentJoint) for f in fids]
        self.nm = nm = len(fids)
        local = np.empty((4, nm))
        for i, (f, mi) in enumerate(zip(fids, marker_idx)):
            local[:3, i] = self.pm.frames[f].placement.act(np.asarray(model.marker_location[mi], dtype=float))
        local[3] = 1.0
        self.local = local
        self.joint_list = sorted(set(joints))
        mj = np.array([self.joint_list.index(j) for j in joints], dtype=int)
        # p[i, a] = (T_flat @ local)[3 mj[i] + a, i] with T_flat (3 nb, 4)
        self.pos_index = ((3 * mj[:, None] + np.arange(3)[None, :]) * nm
                          + np.arange(nm)[:, None]).ravel()
        mask = np.zeros((nm, self.npin))
        for i, j in enumerate(joints):
            for s in self.pm.supports[j]:
                if s > 0:
                    mask[i, self.pm.joints[s].idx_v] = 1.0
        self.mask = mask
        self.maskT = mask.T.copy()
        self.A = np.zeros((nm, 3, 6))  # [I, -[p]x] per marker: point Jacobian = A @ J6
        self.A[:, [0, 1, 2], [0, 1, 2]] = 1.0
        self.skew_index = (np.arange(nm)[:, None] * 18 + 3 + (_SKEW_POS // 3) * 6
                           + (_SKEW_POS % 3)).ravel()
        # --- coordinate tasks
        self.task_coord = np.asarray(task_coord, dtype=int)
        self.task_sqrtw = np.sqrt(np.asarray(task_weight, dtype=float))
        # --- bounds on the free coordinates
        lo = np.full(nf, -np.inf)
        hi = np.full(nf, np.inf)
        if bounds != "none":
            rng = np.asarray(model.coord_range, dtype=float)
            use = (np.ones(nq, dtype=bool) if bounds == "all"
                   else np.asarray(model.coord_clamped, dtype=bool))
            sel = use[self.free]
            lo[sel] = rng[self.free[sel], 0]
            hi[sel] = rng[self.free[sel], 1]
        self.lo, self.hi = lo, hi
        self.bounded = bool(np.isfinite(lo).any() or np.isfinite(hi).any())
        self.ones_pin = np.ones(self.npin)
        self.nrows = 3 * nm + self.task_coord.size
        self.diag = np.arange(nf) * (nf + 1)
        self.diag_pin = np.arange(self.npin) * (self.npin + 1)
        # ancestor[j, k] = 1 when Pinocchio dof j supports dof k (or j == k)
        anc = np.zeros((self.npin, self.npin))
        for jid in range(1, self.pm.njoints):
            k = self.pm.joints[jid].idx_v
            for s in self.pm.supports[jid]:
                if s > 0:
                    anc[self.pm.joints[s].idx_v, k] = 1.0
        self.ancestor = anc
        # free coordinates driving a dof that supports every marker (the root joint's)
        common = mask.all(axis=0) if nm else np.zeros(self.npin, dtype=bool)
        root_coords = set(self.pin_coord[common].tolist())
        self.root = np.array([c in root_coords for c in self.free], dtype=bool)
        self.R = np.zeros((3, nm, 3))  # [r_i]x side by side
        self.rskew_index = (np.arange(nm)[:, None] * 3 + (_SKEW_POS // 3) * (3 * nm)
                            + (_SKEW_POS % 3)).ravel()

    def frame_weights(self, sw):
        """(3 nm, npin) factor of the marker Jacobian rows for one frame's weights sw (nm,)."""
        return np.repeat(self.mask * sw[:, None], 3, axis=0)

    def configuration(self, x):
        """q (nq,), dq/dx E (nq, nf), q_pin (npin,), and f_k', f_k'' of the map (npin,)."""
        q = self.q_fixed.copy()
        q[self.free] = x
        if self.couplers:
            E = self.E0.copy()
            for dep, ind, fun, scale in self.couplers:
                v, d, _ = fun(float(q[ind]))
                q[dep] = scale * v
                E[dep] = (scale * d) * E[ind]
            EP = E[self.pin_coord]
        else:
            E, EP = self.E0, self.EP0
        qp = q[self.pin_coord]
        d1 = self.ones_pin.copy()
        d2 = None
        if self.nonident:
            d2 = np.zeros(self.npin)
            for k, c, fun in self.nonident:
                qp[k], d1[k], d2[k] = fun(float(q[c]))
        for b in self.blocks:
            qp[b.pin_dofs] = b.q_pin(q[b.coords][None])[0]
            d1[b.pin_dofs] = 0.0  # their rows of d q_pin / d x: block_jacobians
        return q, E, EP, qp, d1, d2

    def block_jacobians(self, q):
        """Per multi-coordinate joint, ``G_b = d q_pin[dofs] / d q[coords]`` (6, 3) at q (nq,)
        and ``D_b`` (3, 6, 3) its derivatives along each coordinate (``D_b[j] = dG_b/dq_j``,
        central differences of the exact Jacobian, h = 1e-6: about 1e-10 relative)."""
        out = []
        h = 1e-6
        for b in self.blocks:
            qb = np.repeat(q[b.coords][None], 7, axis=0)
            qb[1:4] += h * np.eye(3)
            qb[4:7] -= h * np.eye(3)
            G, _ = b.velocity_map(qb, np.zeros_like(qb), compat=False)
            out.append((G[0], (G[1:4] - G[4:7]) / (2 * h)))
        return out

    def _positions(self):
        L = self.data.oMi.tolist()
        T = np.array([L[j].homogeneous for j in self.joint_list])[:, :3].reshape(-1, 4)
        return (T @ self.local).ravel()[self.pos_index].reshape(self.nm, 3)

    def pose(self, x):
        """q (nq,) and marker positions in ground (nm, 3) m at x (forward kinematics only)."""
        q, _, _, qp, _, _ = self.configuration(x)
        pin.forwardKinematics(self.pm, self.data, qp)
        return q, self._positions()

    def cost(self, q, p, obs, sw, target):
        rm = (p - obs) * sw[:, None]
        c = rm.ravel() @ rm.ravel()
        if self.task_coord.size:
            rt = self.task_sqrtw * (q[self.task_coord] - target)
            c += rt @ rt
        return 0.5 * c

    def evaluate(self, x, obs, sw, fw, target):
        """Residuals and first-order terms at x.

        obs (nm, 3) measured positions (zeros where missing), sw (nm,) sqrt of normalised
        weights (0 where missing), fw = frame_weights(sw), target (ntasks,) task targets.
        Returns a dict: r (nrows,), J (nrows, nf), q, p (nm, 3) and the pieces the Newton
        Hessian needs."""
        q, E, EP, qp, d1, d2 = self.configuration(x)
        pin.computeJointJacobians(self.pm, self.data, qp)
        p = self._positions()
        J6 = self.data.J
        A = self.A
        A.reshape(-1)[self.skew_index] = (p[:, _SKEW_COMP] * _SKEW_SIGN).ravel()
        Jm = A.reshape(3 * self.nm, 6) @ J6  # d m_i / d q_pin, (3 nm, npin)
        Jm *= fw
        G = d1[:, None] * EP  # d q_pin / d x, (npin, nf)
        blk = self.block_jacobians(q) if self.blocks else ()
        for b, (Gb, _) in zip(self.blocks, blk):
            G[b.pin_dofs] = Gb @ E[b.coords]
        nm3 = 3 * self.nm
        J = np.empty((self.nrows, self.nf))
        r = np.empty(self.nrows)
        J[:nm3] = Jm @ G
        rm = (p - obs) * sw[:, None]
        r[:nm3] = rm.ravel()
        if self.task_coord.size:
            J[nm3:] = self.task_sqrtw[:, None] * E[self.task_coord]
            r[nm3:] = self.task_sqrtw * (q[self.task_coord] - target)
        return {"r": r, "J": J, "q": q, "p": p, "Jm": Jm, "rm": rm, "w": J6[3:].copy(), "G": G,
                "E": E, "d1": d1, "d2": d2, "blk": blk}

    def second_order(self, ev):
        """sum_i r_i . d2 r_i / dx2 (nf, nf): the part of the exact Hessian that Gauss–Newton
        drops. Marker terms: for joints j, k supporting marker i with j an ancestor of (or
        equal to) k, d2 m_i / dq_j dq_k = w_j x (d m_i / dq_k) (w_j the joint's world
        axis, zero for a prismatic joint); plus the curvature of the coordinate map
        (f_k'' of CustomJoint splines) and of the couplers (their f'')."""
        Jm, rm, w = ev["Jm"], ev["rm"], ev["w"]
        nm = self.nm
        # C[:, k] = sum_i (d m_i / dq_k) x r_i = -sum_i [r_i]x (d m_i / dq_k)
        R = self.R
        R.ravel()[self.rskew_index] = (rm[:, _RSKEW_COMP] * _RSKEW_SIGN).ravel()
        C = R.reshape(3, 3 * nm) @ Jm
        # T[j, k] = w_j . C[:, k] for j an ancestor of (or equal to) k; symmetric Hessian
        T = (w.T @ C) * self.ancestor
        T *= -1.0
        S = T + T.T
        S.ravel()[self.diag_pin] -= T.ravel()[self.diag_pin]
        G = ev["G"]
        H2 = G.T @ (S @ G)
        d2 = ev["d2"]
        if self.blocks:  # curvature of the blocks' map: sum_k g_pin[k] d2 phi_k / dq dq
            g_pin = Jm.T @ ev["r"][:3 * nm]
            E = ev["E"]
            for b, (_, Db) in zip(self.blocks, ev["blk"]):
                Hb = np.einsum("k,jki->ij", g_pin[b.pin_dofs], Db)
                Eb = E[b.coords]
                H2 = H2 + Eb.T @ (0.5 * (Hb + Hb.T)) @ Eb
        if d2 is not None or self.couplers:
            g_pin = Jm.T @ ev["r"][:3 * nm]  # d cost / d q_pin
            hq = np.zeros(self.nq)
            for k, c, _ in self.nonident:
                hq[c] += g_pin[k] * d2[k]
            if self.couplers:
                q, r, d1 = ev["q"], ev["r"], ev["d1"]
                gq = np.zeros(self.nq)  # d cost / d q, every coordinate taken as independent
                np.add.at(gq, self.pin_coord, g_pin * d1)
                for b, (Gb, _) in zip(self.blocks, ev["blk"]):
                    gq[b.coords] += Gb.T @ g_pin[b.pin_dofs]
                if self.task_coord.size:
                    np.add.at(gq, self.task_coord, self.task_sqrtw * r[3 * nm:])
                for dep, ind, fun, scale in self.couplers:
                    hq[ind] += gq[dep] * scale * fun(float(q[ind]))[2]
            E = ev["E"]
            if E is self.E0:  # no couplers: E selects the free coordinates
                H2.ravel()[self.diag] += hq[self.free]
            else:
                H2 = H2 + (E.T * hq) @ E
        return H2


def marker_jacobians(model, q, marker_names=None) -> np.ndarray:
    """Jacobians of model marker positions in ground with respect to the coordinates, as the
    solver builds them: (n_markers, 3, nq) in m/rad or m/m at one pose q (nq,). Every
    coordinate is treated as independent (locks and couplers ignored); ``marker_names``
    defaults to all the model's markers."""
    names = list(model.marker_names) if marker_names is None else list(marker_names)
    idx = [model.marker_names.index(n) for n in names]
    prob = _Problem(model, idx, [], [], "none", constrained=False)
    sw = np.ones(len(idx))
    ev = prob.evaluate(np.asarray(q, dtype=float), np.zeros((len(idx), 3)), sw,
                       prob.frame_weights(sw), np.zeros(0))
    return ev["J"].reshape(len(idx), 3, model.nq)


# ----------------------------------------------------------------------------- setup


def _task_lists(model, markers, tasks):
    """(marker weights dict or {}, applied coordinate tasks, coordinate file, setup)."""

    if tasks is None:
        return {}, (), None, None
    if isinstance(tasks, IKSetup):
        ts = tasks.tasks
        return ts.marker_weights, ts.applied_coordinate_tasks, ts.coordinate_file, tasks
    if isinstance(tasks, IKTaskSet):
        return tasks.marker_weights, tasks.applied_coordinate_tasks, tasks.coordinate_file, None
    if isinstance(tasks, dict):
        return {str(k): float(v) for k, v in tasks.items()}, (), None, None
    raise DataError(f"tasks must be an IKSetup, an IKTaskSet, a {{marker: weight}} dict or None, "
                    f"got {type(tasks).__name__}")


def _markers_in_use(model, markers, weights):
    """Indices into the marker table and the model, and weights, of the markers tracked:
    OpenSim's rule (file order; with a task set only markers that have an applied task)."""
    in_model = {n: i for i, n in enumerate(model.marker_names)}
    use_file, use_model, w = [], [], []
    for k, name in enumerate(markers.marker_names):
        if name not in in_model:
            continue
        if weights and name not in weights:
            continue
        wk = weights.get(name, 1.0) if weights else 1.0
        if not (np.isfinite(wk) and wk >= 0):
            raise DataError(f"marker task {name!r}: weight must be finite and >= 0, got {wk!r}")
        use_file.append(k)
        use_model.append(in_model[name])
        w.append(wk)
    if weights:
        absent = [n for n in weights if n not in in_model or n not in markers.marker_names]
        if absent:
            where = markers.path or "the marker table"
            warnings.warn(f"marker tasks without a marker in both model {model.name!r} and {where}, "
                          f"ignored: {', '.join(absent)}", stacklevel=3)
    if not use_file:
        raise DataError(f"no marker of {markers.path or 'the marker table'} is both in model "
                        f"{model.name!r} and tracked (file markers: {', '.join(markers.marker_names[:10])}"
                        f"{' ...' if len(markers.marker_names) > 10 else ''})")
    return np.array(use_file, dtype=int), np.array(use_model, dtype=int), np.array(w)


def _coordinate_targets(model, ctasks, coordinate_file, coordinates, times):
    """Task coordinate indices, weights and targets (n_frames, ntasks)."""
    idx, wts, cols = [], [], []
    table = None
    for t in ctasks:
        if t.name not in model.coord_names:
            raise DataError(f"coordinate task {t.name!r}: model {model.name!r} has no such coordinate "
                            f"(has: {', '.join(model.coord_names)})")
        c = model.coord_index(t.name)
        if model.coord_locked[c]:
            continue  # OpenSim: a locked coordinate keeps its value; the task is dropped
        if t.value_type == "default_value":
            col = np.full(times.size, float(model.coord_default[c]))
        elif t.value_type == "manual_value":
            col = np.full(times.size, float(t.value))
        elif t.value_type == "from_file":
            if table is None:
                table = _load_coordinates(model, coordinates if coordinates is not None else coordinate_file)
            col = _interpolate_column(model, table, t.name, times)
        else:
            raise DataError(f"coordinate task {t.name!r}: unknown value_type {t.value_type!r}")
        idx.append(c)
        wts.append(float(t.weight))
        cols.append(col)
    targets = np.column_stack(cols) if cols else np.zeros((times.size, 0))
    return np.array(idx, dtype=int), np.array(wts), targets


def _load_coordinates(model, source):

    if source is None:
        raise DataError("coordinate tasks take their value from_file but no coordinate file is given")
    return require_object(source, "coordinates of the from_file coordinate tasks", "bm.inverse_kinematics")


def _interpolate_column(model, table, name, times):
    """Coordinate ``name`` of a motion table at ``times`` (rad or m): the natural quintic
    spline through the samples (OpenSim's GCVSplineSet of degree 5, zero error variance)."""

    labels = [coordinate_label(lab) for lab in table.labels]
    if name not in labels:
        raise DataError(f"{table.path or 'coordinate table'}: no column for coordinate task {name!r} "
                        f"(has: {', '.join(table.labels)})")
    y = np.asarray(table.data[:, labels.index(name)], dtype=float)
    if table.in_degrees and model.coord_motion[model.coord_index(name)] == "rotational":
        y = np.deg2rad(y)
    t = np.asarray(table.time, dtype=float)
    if not np.all(np.isfinite(y)):
        raise DataError(f"{table.path or 'coordinate table'}: column {name!r} holds NaN or infinite values")
    if t.size >= 6:
        return natural_quintic(t, y)(times)
    return np.interp(times, t, y)


def _frame_window(time, t0, t1):
    """First and last row (inclusive) nearest to t0 and t1, clipped to the table (OpenSim)."""
    start = time[0] if t0 is None else max(float(t0), time[0])
    final = time[-1] if t1 is None else min(float(t1), time[-1])
    if final < start:
        raise DataError(f"time window {t0}–{t1} s does not overlap the marker data "
                        f"({time[0]:g}–{time[-1]:g} s)")
    return int(np.argmin(np.abs(time - start))), int(np.argmin(np.abs(time - final)))


# ----------------------------------------------------------------------------- the solver


# Over 100 lines: argument checks, set-up and the frame loop of one solver, in the order OpenSim's IKTool runs them.
def inverse_kinematics(model, markers, tasks=None, *, t0: float | None = None, t1: float | None = None,
                       q0: np.ndarray | None = None, bounds: str = "clamped",
                       coordinates=None, tol: float = 1e-8, max_iterations: int = 100,
                       warm_start: str = "extrapolate", newton: bool = True) -> IKResult:
    """Joint coordinates that best fit measured markers, frame by frame (OpenSim's IK).

    Args:
        model: a :class:`~biomech.model.model.Model` with markers.
        markers: a :class:`~biomech.io.trc.MarkerTable` (positions in m, NaN where missing).
        tasks: an :class:`~biomech.io.ik_setup.IKSetup` or ``IKTaskSet`` (marker weights and
            coordinate tasks), a ``{marker: weight}`` dict, or None (every marker in both the
            model and the file, weight 1, no coordinate tasks).
        t0, t1: time window, s; the frames nearest to them are the first and last solved.
            Default: the setup's ``time_range`` when ``tasks`` is an IKSetup, else the whole table.
        q0: (nq,) initial pose of the first frame (rad, m); default the model's default pose.
        bounds: "clamped" (OpenSim: ranges of clamped coordinates), "all" or "none".
        coordinates: a motion file path or :class:`~biomech.io.storage.Table` for ``from_file``
            coordinate tasks; default the task set's coordinate file.
        tol: convergence threshold (rad or m) on the error left in every free coordinate after
            the last step, which is taken: the step itself, or its estimate from the observed
            convergence rate (quadratic for Newton, linear for Gauss–Newton steps).
        max_iterations: per frame; a frame that does not converge is flagged in ``converged``
            and reported by a warning.
        warm_start: initial guess of each frame after the first: "previous" (the previous
            frame's solution, as OpenSim) or "extrapolate" (linear extrapolation of the two
            previous solutions, clipped to the bounds; default: fewer iterations, same optimum).
        newton: use the exact Hessian near the solution (quadratic convergence); False for
            Gauss–Newton throughout.

    Returns:
        :class:`IKResult`.

    Raises:
        DataError: no usable marker, a coordinate task on an unknown coordinate, a missing
            coordinate file or column, a window outside the data, a bad ``bounds``.
    """
    tic = _time.perf_counter()
    if bounds not in BOUNDS:
        raise DataError(f"bounds must be one of {', '.join(BOUNDS)}, got {bounds!r}")
    if warm_start not in ("previous", "extrapolate"):
        raise DataError(f"warm_start must be 'previous' or 'extrapolate', got {warm_start!r}")
    if len(model.marker_names) == 0:
        raise DataError(f"model {model.name!r} has no markers")
    weights, ctasks, cfile, setup = _task_lists(model, markers, tasks)
    if setup is not None and setup.time_range is not None:
        t0 = setup.time_range[0] if t0 is None else t0
        t1 = setup.time_range[1] if t1 is None else t1
    time = np.asarray(markers.time, dtype=float)
    i0, i1 = _frame_window(time, t0, t1)
    frames = np.arange(i0, i1 + 1)
    times = time[frames]
    file_idx, model_idx, w = _markers_in_use(model, markers, weights)
    task_coord, task_weight, targets = _coordinate_targets(model, ctasks, cfile, coordinates, times)
    prob = _Problem(model, model_idx, task_coord, task_weight, bounds)

    obs_all = np.asarray(markers.xyz, dtype=float)[frames][:, file_idx, :]  # (n, nm, 3)
    validate.plausible(obs_all.reshape(obs_all.shape[0], -1),
                       [f"{markers.marker_names[i]}_{ax}" for i in file_idx for ax in "XYZ"],
                       str(markers.path or "the marker table"), "marker", allow_nan=True)
    present = np.isfinite(obs_all).all(axis=2)
    obs_all = np.where(present[..., None], obs_all, 0.0)
    wp = np.where(present, w[None, :], 0.0)
    wsum = wp.sum(axis=1)
    sw_all = np.sqrt(np.divide(wp, wsum[:, None], out=np.zeros_like(wp), where=wsum[:, None] > 0))
    if frames.size and not present.any():  # the default pose for every frame would be no result at all
        raise DataError(f"{markers.path or 'the marker table'}: no tracked marker has data in the window "
                        f"[{times[0]:g}, {times[-1]:g}] s (every value of the {len(file_idx)} markers in use is "
                        "missing); choose a window with marker data")

    if q0 is None:
        x = prob.q_fixed[prob.free].copy()
    else:
        q0 = np.asarray(q0, dtype=float)
        if q0.shape != (model.nq,) or not np.all(np.isfinite(q0)):
            raise DataError(f"q0 must be {model.nq} finite coordinate values, got shape {q0.shape}")
        x = q0[prob.free].copy()
    x = np.clip(x, prob.lo, prob.hi)
    setup_time = _time.perf_counter() - tic

    n = frames.size
    X = np.empty((n, prob.nf))
    Q = np.empty((n, model.nq))
    P = np.empty((n, prob.nm, 3))
    cost = np.empty(n)
    iters = np.zeros(n, dtype=int)
    conv = np.zeros(n, dtype=bool)
    tic = _time.perf_counter()
    npres = present.sum(axis=1)
    for k in range(n):
        if k >= 1 and npres[k] == 0:
            guess = X[k - 1]  # nothing observed: keep the previous pose
        elif k >= 2 and warm_start == "extrapolate":
            guess = np.clip(2.0 * X[k - 1] - X[k - 2], prob.lo, prob.hi)
        elif k >= 1:
            guess = X[k - 1]
        else:
            guess = x
        args = (obs_all[k], sw_all[k], targets[k], tol, max_iterations, newton, int(frames[k]),
                float(times[k]))
        x, q, p, c, it, ok = _solve_frame(prob, guess, *args)
        if k == 0 and prob.bounded:
            # From a far start the box can stop the descent on a face: also solve without
            # bounds, then with them from that solution projected into the box; keep the better.
            free = _solve_frame(prob, guess, *args, use_bounds=False)
            other = _solve_frame(prob, np.clip(free[0], prob.lo, prob.hi), *args)
            if other[3] < c:
                x, q, p, c, ok = other[0], other[1], other[2], other[3], other[5]
            it += free[4] + other[4]
        X[k], Q[k], P[k], cost[k], iters[k], conv[k] = x, q, p, c, it, ok
    solve_time = _time.perf_counter() - tic

    err = np.linalg.norm(P - np.where(present[..., None], obs_all, np.nan), axis=2)
    err = np.where(present, err, np.nan)
    sq = np.where(present, err, 0.0) ** 2
    total = sq.sum(axis=1)
    rms = np.divide(np.sqrt(total), np.sqrt(npres), out=np.full(n, np.nan), where=npres > 0)
    worst = np.argmax(np.where(present, err, -np.inf), axis=1)
    emax = np.where(npres > 0, err[np.arange(n), worst], np.nan)
    names = tuple(model.marker_names[i] for i in model_idx)
    worst_names = np.array([names[j] if npres[k] else "" for k, j in enumerate(worst)], dtype=object)
    conv &= npres > 0  # a frame without any marker is flagged: its pose was not measured
    if (npres == 0).any():
        warnings.warn(f"{int((npres == 0).sum())} frame(s) have none of the tracked markers; "
                      f"their marker errors are NaN and their pose is the previous frame's "
                      f"(coordinate tasks applied) "
                      f"(first at t = {times[npres == 0][0]:g} s)", stacklevel=2)
    if not conv.all():
        bad = np.flatnonzero(~conv)
        warnings.warn(f"inverse kinematics did not converge to tol={tol:g} within {max_iterations} "
                      f"iterations in {bad.size} frame(s) (first at t = {times[bad[0]]:g} s)", stacklevel=2)
    return IKResult(time=times, q=Q, coord_names=tuple(model.coord_names),
                    coord_motion=tuple(model.coord_motion), marker_names=names,
                    marker_weights=w, marker_error=err, marker_error_rms=rms, marker_error_max=emax,
                    worst_marker=worst_names, total_squared_error=total, markers_present=npres,
                    cost=cost, iterations=iters, converged=conv,
                    timings={"setup": setup_time, "solve": solve_time,
                             "per_frame": solve_time / max(n, 1)})


#: Newton steps are tried once the Gauss–Newton step is shorter than this (rad or m): far
#: from a minimum, with large residuals, the exact Hessian is often indefinite and
#: Gauss–Newton is the better model.
NEWTON_RADIUS = 0.05
LAM0 = 1.0


def _damped_solve(H, g, lam, mu, free, lb=None, ub=None):
    """The step s minimising 1/2 s'(H + lam diag|H| + mu I)s + g's over the free variables (a
    boolean mask, or None for all; the others keep s = 0), within lb <= s <= ub when given
    (a box QP, solved by qpsolvers/daqp when the unconstrained minimiser leaves the box).
    Returns None when the matrix is not positive definite on the free variables."""
    if free is not None:
        idx = np.flatnonzero(free)
        Hf, gf = H[np.ix_(idx, idx)], g[idx]
    else:
        idx = None
        Hf, gf = H, g
    n = gf.size
    if n == 0:
        return np.zeros_like(g)
    A = Hf.copy()
    d = A.ravel()[:: n + 1]
    A.ravel()[:: n + 1] = d + lam * np.abs(d) + mu
    _, sf, info = _lapack.dposv(A, -gf)
    if info != 0:
        return None
    if lb is not None:
        lf, uf = (lb, ub) if idx is None else (lb[idx], ub[idx])
        if (sf < lf).any() or (sf > uf).any():
            sf = _box_qp(A, gf, lf, uf)
    if idx is None:
        return sf
    s = np.zeros_like(g)
    s[idx] = sf
    return s


def _box_qp(A, g, lb, ub):
    """min 1/2 s'As + g's subject to lb <= s <= ub (A positive definite), by qpsolvers/daqp."""
    import qpsolvers

    lb = np.minimum(lb, 0.0)  # the current point is feasible: keep s = 0 feasible
    ub = np.maximum(ub, 0.0)
    s = qpsolvers.solve_qp(0.5 * (A + A.T), g, lb=lb, ub=ub, solver="daqp")
    if s is None or not np.all(np.isfinite(s)):  # fall back to a projected diagonal step
        s = -g / np.maximum(np.diag(A), 1e-300)
    return np.clip(s, lb, ub)


def _solve_frame(prob, x, obs, sw, target, tol, max_iterations, newton, frame, t,
                 use_bounds=True):
    """Levenberg–Marquardt-safeguarded (projected) Gauss–Newton / Newton from x for one frame.

    Each iteration minimises ``1/2 s'(H + lam diag|H| + mu I)s + g's`` over the free
    variables, with H Gauss–Newton's ``J'J``, or the exact Hessian once the Gauss–Newton step
    is shorter than NEWTON_RADIUS (when that is positive definite on the free variables).
    With bounds (``use_bounds``): variables on a bound whose gradient pushes outwards are held
    (as in projected Newton, Bertsekas 1982), the others take the box-constrained minimiser.
    A step that raises the cost is rejected and lam raised. Converged when the error left
    after the step (estimated from the convergence rate of the last two steps, or the step
    itself) is below tol in every coordinate; that last step is taken. Returns x, q, marker
    positions, cost, iterations, converged."""
    if prob.nf == 0:  # every coordinate locked or dependent: nothing to solve
        q, p = prob.pose(x)
        return x, q, p, prob.cost(q, p, obs, sw, target), 0, True
    fw = prob.frame_weights(sw)
    ev = prob.evaluate(x, obs, sw, fw, target)
    r = ev["r"]
    f = 0.5 * (r @ r)
    lam = 0.0
    lo, hi, bounded = prob.lo, prob.hi, prob.bounded and use_bounds
    it = 0
    Hgn = Hn = g = prev = None
    prev_newton = False
    while it < max_iterations:
        it += 1
        if Hgn is None:
            Jt = ev["J"].T.copy()  # contiguous: the products below are several times faster
            Hgn = Jt @ ev["J"]
            g = Jt @ ev["r"]
            Hn = None
            free = None
            if bounded:
                held = ((x <= lo) & (g > 0.0)) | ((x >= hi) & (g < 0.0))
                free = ~held if held.any() else None
            mu = 1e-12 * (1.0 + np.abs(Hgn.ravel()[prob.diag]).max())
        lb, ub = (lo - x, hi - x) if bounded else (None, None)
        step = _damped_solve(Hgn, g, lam, mu, free, lb, ub)
        if step is None:  # only with mu at rounding level: fall back to a least-squares step
            step = -np.linalg.lstsq(Hgn + mu * np.eye(prob.nf), g, rcond=None)[0]
        is_newton = False
        if newton and np.abs(step).max() < NEWTON_RADIUS:
            if Hn is None:
                Hn = Hgn + prob.second_order(ev)
            sn = _damped_solve(Hn, g, lam, mu, free, lb, ub)
            if sn is not None:
                step, is_newton = sn, True
        if bounded:
            step = np.clip(x + step, lo, hi) - x
        size = float(np.abs(step).max())
        # error left after taking this step: C |s|^2 after Newton steps, rho |s| / (1 - rho)
        # otherwise, with the rates estimated from the previous step; for Newton C is taken
        # as at least 100 (and 10 times its estimate): the observed constants of these
        # problems range over 0.5-80 and the estimate from one pair of steps is rough
        left = size
        if prev is not None and prev > 0.0:
            rho = size / prev
            if rho < 0.5:
                left = (max(100.0, 10.0 * rho / prev) * size * size if is_newton and prev_newton
                        else size * rho / (1.0 - rho))
        if left < tol or size < tol:
            # converged: take the last (small) step and evaluate the pose there
            xn = x + step
            qn, pn = prob.pose(xn)
            fn = prob.cost(qn, pn, obs, sw, target)
            if fn <= f * (1.0 + 1e-14):
                return xn, qn, pn, fn, it, True
            return x, ev["q"], ev["p"], f, it, True
        xn = x + step
        evn = prob.evaluate(xn, obs, sw, fw, target)
        rn = evn["r"]
        fn = 0.5 * (rn @ rn)
        if fn <= f * (1.0 + 1e-14):  # (a rise at rounding level is no rise)
            x, ev, f = xn, evn, fn
            Hgn = None
            prev, prev_newton = size, is_newton
            lam = 0.0 if lam < 1e-6 else 0.1 * lam
        else:
            lam = 1e-4 if lam == 0.0 else 10.0 * lam
            prev = None
            if lam > 1e12:
                break
    return x, ev["q"], ev["p"], f, it, False
