"""``biomech check-paths``: jumps of muscle lengths and moment arms over coordinate ranges."""
from __future__ import annotations


def _check_paths(a):
    from biomech.path.continuity import check_paths, format_jumps  # paid when the command runs
    from biomech.tools.load import load_model  # paid when the command runs
    model = load_model(a.model)
    jumps = check_paths(model, n_samples=a.samples, coordinates=a.coordinate or None)
    print(format_jumps(jumps))
    print(f"{len(jumps)} discontinuities in {model.nm} muscles")


def register(sub) -> None:
    c = sub.add_parser("check-paths", help="find jumps of muscle lengths and moment arms over coordinate ranges")
    c.add_argument("--model", required=True)
    c.add_argument("--coordinate", action="append", help="only these coordinates (repeatable)")
    c.add_argument("--samples", type=int, default=361)
    c.set_defaults(func=_check_paths)
