"""``load_model``: the one front door to a model, from an .osim file (or, later, a converted folder)."""
from __future__ import annotations

import dataclasses
import os
from pathlib import Path

from biomech.errors import ModelError
from biomech.model.build import build_model
from biomech.model.model import Model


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
        import warnings  # only on the deprecated path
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
    from biomech.model.named_models import resolve_model_folder
    folder = resolve_model_folder(path_or_name, subject)
    if folder is not None:
        return _load_converted(folder, muscles)
    if not path.exists():
        raise ModelError(f"{path_or_name}: no such model file (expected an OpenSim .osim file)")
    raise ModelError(f"{path}: unknown model format (expected an OpenSim .osim file)")


def _load_osim(path: Path, with_muscles: bool) -> Model:
    from biomech.io.osim import read_osim
    from biomech.io.osim_muscles import read_muscle_paths

    spec = read_osim(path)
    model = build_model(spec)
    if not with_muscles:
        return model
    reader = spec._reader
    paths = read_muscle_paths(reader, set(model.coord_names))
    if not paths:
        return model
    muscle_set = make_muscle_set(model, paths, source=os.path.basename(str(path)))
    return dataclasses.replace(model, muscles=muscle_set)


def _load_converted(path: Path, with_muscles: bool) -> Model:
    """A folder written by ``biomech convert``: URDF skeleton + sidecar (biomech.io.sidecar)."""
    from biomech.io.sidecar import read_converted_model
    from biomech.path.geometry import CompiledPaths
    from biomech.path.muscle_set import MuscleSet

    spec, paths, params = read_converted_model(path, muscles=with_muscles)
    model = build_model(spec)
    if not paths:
        return model
    compiled = CompiledPaths(model, paths)  # wrap surfaces included: the sidecar stores them resolved
    return dataclasses.replace(model, muscles=MuscleSet(tuple(p.name for p in paths), params, compiled, tuple(paths)))


def make_muscle_set(model: Model, paths, source: str):
    from biomech.path.geometry import CompiledPaths
    from biomech.path.muscle_set import MuscleSet
    from biomech.muscle.parameters import parse_muscle_properties

    compiled = CompiledPaths(model, paths)
    params = parse_muscle_properties([p.element for p in paths], source)
    return MuscleSet(tuple(p.name for p in paths), params, compiled, tuple(paths))
