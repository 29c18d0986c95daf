"""Regenerate the bundled models in biomech/models/ from the gait2392 files in data/.

    python scripts/make_bundled_models.py            # write biomech/models/lowerlimb43*/
    python scripts/make_bundled_models.py --check    # exit 1 if the committed files differ

``lowerlimb43``: ``biomech convert`` of gait2392 (generic: gait2392_thelen2003muscle.osim;
subject01: subject01_simbody.osim, the model of the sample walk). ``lowerlimb43-2d``: the same
with every coordinate but the sagittal ones (SAGITTAL) locked at its default value.
"""
from __future__ import annotations

import argparse
import filecmp
import sys
import tempfile
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from biomech.tools.convert import convert_model  # noqa: E402

SOURCES = {
    "generic": ROOT / "data" / "gait2392" / "gait2392_thelen2003muscle.osim",
    "subject01": ROOT / "data" / "gait2392" / "subject01_simbody.osim",
}
#: the coordinates lowerlimb43-2d keeps; all others are locked at their defaults
SAGITTAL = ("pelvis_tilt", "pelvis_tx", "pelvis_ty", "hip_flexion_r", "knee_angle_r", "ankle_angle_r",
            "hip_flexion_l", "knee_angle_l", "ankle_angle_l", "lumbar_extension")


def locked_for_2d(source: Path) -> list[str]:
    from biomech.io.osim import read_osim
    names = [c.name for c in read_osim(source).coordinates]
    missing = [c for c in SAGITTAL if c not in names]
    if missing:
        raise SystemExit(f"{source}: no coordinate(s) {', '.join(missing)}")
    return [c for c in names if c not in SAGITTAL]


def build(models_dir: Path) -> list[Path]:
    written = []
    for variant, src in SOURCES.items():
        written.append(convert_model(src, models_dir / "lowerlimb43" / variant, name="lowerlimb43"))
        written.append(convert_model(src, models_dir / "lowerlimb43-2d" / variant, name="lowerlimb43-2d",
                                     lock=locked_for_2d(src)))
    return written


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="compare with the committed files instead of writing")
    args = ap.parse_args(argv)
    target = ROOT / "biomech" / "models"
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)  # gait2392 has no wrap objects: any warning is a surprise
        if not args.check:
            for out in build(target):
                print(f"wrote {out.relative_to(ROOT)}")
            return 0
        with tempfile.TemporaryDirectory() as tmp:
            build(Path(tmp))
            stale = []
            for f in sorted(Path(tmp).rglob("*")):
                if f.is_file():
                    rel = f.relative_to(tmp)
                    if not (target / rel).exists() or not filecmp.cmp(f, target / rel, shallow=False):
                        stale.append(str(rel))
    if stale:
        print("stale or missing: " + ", ".join(stale) + " (run scripts/make_bundled_models.py)")
        return 1
    print("bundled models are up to date")
    return 0


if __name__ == "__main__":
    sys.exit(main())
