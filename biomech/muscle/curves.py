"""The common interface of the curve families and their selection by name.

A curve family is six vectorized functions, each returning ``(value, first derivative)``:

``active_force_length(l, p)``
    f_L(l~M) and df_L/dl~M, l~M = fiber length / optimal fiber length.
``passive_force_length(l, p)``
    f_PE(l~M) and its derivative (normalized by max isometric force).
``force_velocity(v, p, activation=1.0)``
    f_V(v~M) and df_V/dv~M, v~M = fiber velocity / (v_max l_opt), lengthening positive.
    Only thelen2003 depends on activation (Thelen's activation-dependent v_max).
``force_velocity_inverse(f, p, activation=1.0)``
    v~M(f_V) and dv~M/df_V: the fiber velocity the family's *dynamics* use for a given
    force-velocity multiplier (OpenSim's calcdlceN for Thelen, fvInvCurve for Millard).
``tendon_force_length(l, p)``
    f_T(l~T) and df_T/dl~T, l~T = tendon length / tendon slack length.
``tendon_force_length_inverse(f, p)``
    l~T(f_T) and dl~T/df_T.

Arguments broadcast: ``l``, ``v``, ``f`` have shape ``(..., nm)`` (muscles on the last axis)
and ``p`` is a :class:`~biomech.spec.muscle_parameters.MuscleParameters` with nm muscles (any object
with the needed ``(nm,)`` attributes works). ``get_curves("native")`` dispatches each muscle to
the family named in ``p.family``.
"""
from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType
from typing import Callable

import numpy as np

from biomech.errors import ModelError
from biomech.muscle import curves_degroote2016, curves_millard2012, curves_thelen2003, curves_zajac1989

__all__ = ["CurveFamily", "get_curves", "CURVE_FAMILIES", "by_family"]

_FUNCTIONS = ("active_force_length", "passive_force_length", "force_velocity",
              "force_velocity_inverse", "tendon_force_length", "tendon_force_length_inverse")


@dataclass(frozen=True)
class CurveFamily:
    """Six curve functions with the signatures described in :mod:`biomech.muscle.curves`."""

    name: str
    active_force_length: Callable
    passive_force_length: Callable
    force_velocity: Callable
    force_velocity_inverse: Callable
    tendon_force_length: Callable
    tendon_force_length_inverse: Callable

    @classmethod
    def from_module(cls, name: str, module: ModuleType) -> "CurveFamily":
        return cls(name=name, **{f: getattr(module, f) for f in _FUNCTIONS})


def _load(name: str) -> CurveFamily:
    m = {"degroote2016": curves_degroote2016, "thelen2003": curves_thelen2003, "zajac1989": curves_zajac1989,
         "millard2012": curves_millard2012}.get(name)
    if m is None:
        raise ModelError(f"unknown curve family {name!r}; available: "
                         f"{', '.join(CURVE_FAMILIES)} or 'native'")
    return CurveFamily.from_module(name, m)


#: Names accepted by :func:`get_curves` besides 'native'.
CURVE_FAMILIES = ("degroote2016", "thelen2003", "zajac1989", "millard2012")


def by_family(p, x_arrays: tuple, call: Callable, n_out: int = 2):
    """Evaluate ``call(family, p_subset, *x_subsets)`` for each family present in ``p.family``.

    ``x_arrays`` are arrays broadcastable to ``(..., nm)``; the results (``n_out`` arrays of the
    broadcast shape) are scattered back on the muscle axis.
    """
    fam = np.asarray(p.family)
    nm = len(fam)
    shape = np.broadcast_shapes(*(np.shape(x) for x in x_arrays), (nm,))
    xs = [np.broadcast_to(np.asarray(x, dtype=float), shape) for x in x_arrays]
    if nm and np.all(fam == fam[0]):  # one family: no split needed
        return tuple(call(get_curves(str(fam[0])), p, *xs))
    out = [np.full(shape, np.nan) for _ in range(n_out)]
    for name in np.unique(fam):
        mask = fam == name
        family = get_curves(str(name))
        res = call(family, p.select(mask), *(x[..., mask] for x in xs))
        for o, r in zip(out, res):
            o[..., mask] = r
    return tuple(out)


class _NativeCurves:
    """Each muscle evaluated with the family of its OpenSim class (``p.family``)."""

    name = "native"

    @staticmethod
    def active_force_length(l, p):
        return by_family(p, (l,), lambda f, q, x: f.active_force_length(x, q))

    @staticmethod
    def passive_force_length(l, p):
        return by_family(p, (l,), lambda f, q, x: f.passive_force_length(x, q))

    @staticmethod
    def force_velocity(v, p, activation=1.0):
        return by_family(p, (v, activation), lambda f, q, x, a: f.force_velocity(x, q, a))

    @staticmethod
    def force_velocity_inverse(fv, p, activation=1.0):
        return by_family(p, (fv, activation), lambda f, q, x, a: f.force_velocity_inverse(x, q, a))

    @staticmethod
    def tendon_force_length(l, p):
        return by_family(p, (l,), lambda f, q, x: f.tendon_force_length(x, q))

    @staticmethod
    def tendon_force_length_inverse(ft, p):
        return by_family(p, (ft,), lambda f, q, x: f.tendon_force_length_inverse(x, q))


_CACHE: dict[str, CurveFamily] = {}


def get_curves(name) -> CurveFamily:
    """The curve family called ``name`` ('degroote2016', 'thelen2003', 'zajac1989',
    'millard2012', or 'native' for each muscle's own family). A CurveFamily passes through."""
    if not isinstance(name, str):
        return name
    if name == "native":
        return _NativeCurves  # type: ignore[return-value]
    if name not in _CACHE:
        _CACHE[name] = _load(name)
    return _CACHE[name]
