"""``load_model``: the one front door to a model, from an .osim file (or, later, a converted folder)."""
from __future__ import annotations

import dataclasses
import os
import warnings
from pathlib import Path

from biomech.errors import ModelError
from biomech.io.force_set import read_force_set
from biomech.io.osim_model import read_osim_model
from biomech.io.sidecar import read_converted_model
from biomech.model.actuators import ActuatorSet, actuators_from_specs
from biomech.model.build import build_model
from biomech.model.model import Model
from biomech.model.named_models import resolve_model_folder
from biomech.path.geometry import CompiledPaths
from biomech.path.muscle_set import MuscleSet
from biomech.spec.model import ModelSpec
from biomech.spec.muscle_parameters import MuscleParameters


def load_model(path_or_name, *, muscles: bool = True, variant: str | None = None,
               subject: str | None = None) -> Model:
    """Load a model.

    Parameters
    ----------
    path_or_name : str or Path
        An OpenSim 4.x ``.osim`` file; a bundled model's name (``"lowerlimb43"``,
        ``"lowerlimb43-2d"``, see :mod:`biomech.model.named_models`); or a folder written by
        ``biomech convert`` (URDF + sidecar), or its ``.urdf`` or ``.sidecar.json``.
    muscles : bool
        Import the muscles (paths and properties). False loads the skeleton only.
    variant : str, optional
        A bundled model's variant, e.g. ``"subject01"`` (default: the generic model); the same
        name as the command line's ``--variant`` and the manifests' ``variant``.
    subject : str, optional
        Deprecated name of ``variant``.
    """
    if subject is not None:
        warnings.warn("load_model(subject=) is deprecated: use variant=", DeprecationWarning, stacklevel=2)
        if variant is not None and variant != subject:
            raise ModelError(f"give variant= only (subject={subject!r} is its deprecated name)")
        variant = subject
    subject = variant
    path = Path(path_or_name)
    if path.suffix.lower() == ".osim":
        if subject is not None:
            raise ModelError(f"{path}: variant={subject!r} only selects a variant of a bundled model")
        return _load_osim(path, muscles)
    folder = resolve_model_folder(path_or_name, subject)
    if folder is not None:
        return _load_converted(folder, muscles)
    if not path.exists():
        raise ModelError(f"{path_or_name}: no such model file (expected an OpenSim .osim file)")
    raise ModelError(f"{path}: unknown model format (expected an OpenSim .osim file)")


def _load_osim(path: Path, with_muscles: bool) -> Model:
    return model_from_spec(read_osim_model(path, muscles=with_muscles))


def _load_converted(path: Path, with_muscles: bool) -> Model:
    """A folder written by ``biomech convert``: URDF skeleton + sidecar (biomech.io.sidecar)."""
    return model_from_spec(read_converted_model(path, muscles=with_muscles))


def model_from_spec(spec: ModelSpec) -> Model:
    """The skeleton built from ``spec``, with its muscles (paths compiled, wrap surfaces
    included) when the spec has them."""
    model = build_model(spec)
    if not spec.muscle_paths:
        return model
    return dataclasses.replace(model, muscles=make_muscle_set(model, spec.muscle_paths, spec.muscle_parameters))


def make_muscle_set(model: Model, paths, params: MuscleParameters) -> MuscleSet:
    """A :class:`MuscleSet` of ``model`` from muscle paths and their parameters (same order)."""
    compiled = CompiledPaths(model, tuple(paths))
    return MuscleSet(tuple(p.name for p in paths), params, compiled, tuple(paths))


def read_actuators(path, model: Model) -> ActuatorSet:
    """Actuators of an OpenSim force-set XML file (e.g. ``gait2392_SO_Residual_Actuators.xml``),
    checked against ``model`` (coordinates and bodies must exist)."""
    return actuators_from_specs(model, read_force_set(path), os.path.basename(str(path)))
