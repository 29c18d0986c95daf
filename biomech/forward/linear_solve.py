"""Newton systems ``A = I - c J`` of the forward model, solved through their block structure.

With the state ``x = [y, s, a]`` (``y = [z, w]`` the skeleton, ``s`` tendon states, ``a``
activations) the Jacobian of :class:`~biomech.forward.dynamics.ForwardModel` has diagonal
``d(ds/dt)/ds`` and ``d(da/dt)/da`` blocks, ``ds/dt`` depends on ``a`` only through each
muscle's own activation, and ``da/dt`` on nothing else. So ``A`` is::

    [ A_yy  A_ys  A_ya ]
    [ A_sy  D_s   A_sa ]     D_s, D_a diagonal
    [  0     0    D_a  ]

and ``A x = b`` reduces to one dense system the size of the skeleton (2 nz), the Schur
complement ``S = A_yy - A_ys D_s^-1 A_sy``: ``x_a = b_a / D_a``,
``S x_y = b_y - A_ya x_a - A_ys D_s^-1 (b_s - A_sa x_a)``,
``x_s = D_s^-1 (b_s - A_sy x_y - A_sa x_a)``. For gait2392 (46 skeleton states, 184 muscle
states) this replaces an LU of 230 x 230 by one of 46 x 46.

:class:`StructuredBDF` is scipy's BDF with this factorization in place of the dense LU
(``solve_ivp(..., method=StructuredBDF, layout=...)``).
"""
from __future__ import annotations

import numpy as np
from scipy.integrate import BDF
from scipy.linalg import get_lapack_funcs, lu_factor

from biomech.errors import SolverError


class BlockLU:
    """Factorization of ``A`` (n, n) with the structure above; ``layout`` gives the slices."""

    def __init__(self, A: np.ndarray, layout):
        ny = 2 * layout.nz
        s, a = layout.s, layout.a
        self.ny, self.s, self.a = ny, s, a
        self.Dinv_s = 1.0 / np.diagonal(A[s, s]).copy()
        self.Dinv_a = 1.0 / np.diagonal(A[a, a]).copy()
        self.A_ys = A[:ny, s].copy()
        self.A_ya = A[:ny, a].copy()
        self.A_sy = A[s, :ny].copy()
        self.A_sa = A[s, a].copy()
        S = A[:ny, :ny] - self.A_ys @ (self.Dinv_s[:, None] * self.A_sy)
        self.lu = lu_factor(S, check_finite=False) if ny else None
        # LAPACK's getrs itself: scipy's lu_solve wrapper costs ~10 us of the ~13 per solve here
        self._getrs = get_lapack_funcs(("getrs",), (self.lu[0],))[0] if ny else None

    def solve(self, b: np.ndarray) -> np.ndarray:
        ny, s, a = self.ny, self.s, self.a
        xa = b[a] * self.Dinv_a
        rs = b[s] - self.A_sa @ xa
        ry = b[:ny] - self.A_ya @ xa - self.A_ys @ (self.Dinv_s * rs)
        if ny:
            xy, info = self._getrs(self.lu[0], self.lu[1], ry)
            if info != 0:
                raise SolverError(f"block LU solve: LAPACK getrs returned {info}")
        else:
            xy = ry
        xs = self.Dinv_s * (rs - self.A_sy @ xy)
        return np.concatenate([xy, xs, xa])


class StructuredBDF(BDF):
    """scipy's BDF solving its Newton systems with :class:`BlockLU` (pass ``layout=``)."""

    def __init__(self, fun, t0, y0, t_bound, *, layout, **options):
        super().__init__(fun, t0, y0, t_bound, **options)

        def lu(A):
            self.nlu += 1
            return BlockLU(A, layout)

        self.lu = lu
        self.solve_lu = lambda LU, b: LU.solve(b)
