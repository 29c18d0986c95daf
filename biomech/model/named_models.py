"""The models bundled with biomech, by name.

They live inside the installed package (``biomech/models/<name>/<variant>/``, each variant a
converted folder: ``<name>.urdf`` + ``<name>.sidecar.json``), so ``load_model("lowerlimb43")``
works from any installation, not only from a source checkout.

=================  =================================================================
name               what
=================  =================================================================
``lowerlimb43``    gait2392 (Delp et al. 1990; Anderson & Pandy): 23 coordinates, 43
                   MTUs per leg and 6 trunk muscles (92 Thelen2003 muscles). Variants:
                   ``generic`` (default) and ``subject01`` (scaled to the subject of
                   the sample walk).
``lowerlimb43-2d`` the sagittal variant: pelvis tilt, tx, ty; hip flexion, knee, ankle
                   per leg; lumbar extension (10 coordinates); the other coordinates
                   locked at their defaults; the same 92 muscles.
=================  =================================================================
"""
from __future__ import annotations

from importlib import resources
from pathlib import Path

from biomech.errors import ModelError

#: name -> (folder under biomech/models, variants, default variant)
BUNDLED = {
    "lowerlimb43": ("lowerlimb43", ("generic", "subject01"), "generic"),
    "lowerlimb43-2d": ("lowerlimb43-2d", ("generic", "subject01"), "generic"),
}


def models_root() -> Path:
    """The folder of the bundled models inside the installed package."""
    return Path(str(resources.files("biomech") / "models"))


def bundled_names() -> list[str]:
    return list(BUNDLED)


def bundled_model_dir(name: str, subject: str | None = None) -> Path:
    """The converted folder of bundled model ``name`` (``subject``: a variant, e.g.
    'subject01'; None for the generic model)."""
    if name not in BUNDLED:
        raise ModelError(f"{name!r} is not a bundled model (bundled: {', '.join(BUNDLED)})")
    folder, variants, default = BUNDLED[name]
    variant = default if subject is None else subject
    if variant not in variants:
        raise ModelError(f"bundled model {name!r} has no variant {subject!r} (has: {', '.join(variants)})")
    path = models_root() / folder / variant
    if not path.is_dir():
        raise ModelError(f"bundled model {name!r} ({variant}) is missing from the installation: {path} does not "
                         "exist (reinstall biomech, or run scripts/make_bundled_models.py in a source checkout)")
    return path


def resolve_model_folder(path_or_name, subject: str | None = None) -> Path | None:
    """The converted folder (or sidecar/URDF path) that ``path_or_name`` designates: a bundled
    name, or an existing folder, ``.urdf`` or ``.sidecar.json``; None if it is none of these."""
    if isinstance(path_or_name, str) and path_or_name in BUNDLED:
        return bundled_model_dir(path_or_name, subject)
    path = Path(path_or_name)
    if path.is_dir() or (path.is_file() and (path.suffix.lower() == ".urdf" or path.name.endswith(".sidecar.json"))):
        if subject is not None:
            raise ModelError(f"{path}: variant={subject!r} only selects a variant of a bundled model "
                             f"({', '.join(BUNDLED)})")
        return path
    if isinstance(path_or_name, str) and not path.exists() and not path.suffix and len(path.parts) == 1:
        raise ModelError(f"{path_or_name!r} is neither a bundled model ({', '.join(BUNDLED)}) nor an existing "
                         "file or folder")
    return None
