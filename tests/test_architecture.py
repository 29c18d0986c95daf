"""The layers of docs/ARCHITECTURE.md hold: import-linter's contracts (pyproject.toml) pass on
the package and fail on a copy of it with an upward import; no module imports the package
root; a function-level import of a biomech module says why on its line; no private name
(``_x``) crosses a package boundary, neither imported nor reached through a module alias."""
import ast
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "biomech"


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(ROOT).with_suffix("")
        name = ".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)
        yield name, path, ast.parse(path.read_text(encoding="utf-8"))


def _biomech_imports(tree):
    """(node, imported module, inside a function) for every import of a biomech module."""
    parents = {c: n for n in ast.walk(tree) for c in ast.iter_child_nodes(n)}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and not node.level:
            names = [node.module or ""]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            continue
        for mod in names:
            if mod == "biomech" or mod.startswith("biomech."):
                up, in_function = node, False
                while up in parents:
                    up = parents[up]
                    in_function |= isinstance(up, (ast.FunctionDef, ast.AsyncFunctionDef))
                yield node, mod, in_function


_PACKAGES = {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").is_file()}


def _package(module: str) -> str:
    """The biomech package a dotted name belongs to ('biomech' for the root and the leaf modules)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in _PACKAGES else "biomech"


def _private(attr: str) -> bool:
    return attr.startswith("_") and not attr.startswith("__")


def _private_crossings(name, tree):
    """'module:line dotted.name' for each private name of another package that module ``name``
    imports, or reaches as an attribute of an imported module or object."""
    own = _package(name)
    aliases, out = {}, []
    for node, mod, _ in _biomech_imports(tree):
        for a in node.names:
            if isinstance(node, ast.ImportFrom):
                target = f"{mod}.{a.name}"
                if _private(a.name) and _package(mod) != own:
                    out.append(f"{name}:{node.lineno} {target}")
                aliases[a.asname or a.name] = target
            elif a.asname:
                aliases[a.asname] = a.name
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and _private(node.attr)
                and node.value.id in aliases and _package(aliases[node.value.id]) != own):
            out.append(f"{name}:{node.lineno} {aliases[node.value.id]}.{node.attr}")
    return out


def test_no_private_name_crosses_a_package():
    offenders = [o for name, _, tree in _modules() for o in _private_crossings(name, tree)]
    assert not offenders, offenders


def test_the_private_name_check_sees_imports_and_attributes_but_not_its_own_package():
    tree = ast.parse("from biomech.muscle import curves_thelen2003 as th\n"
                     "from biomech.spec.functions import _hidden\n"
                     "from biomech.errors import _leaf\n"
                     "x = th._secret(th.__name__)\n")
    assert _private_crossings("biomech.forward.muscles", tree) == [
        "biomech.forward.muscles:2 biomech.spec.functions._hidden",
        "biomech.forward.muscles:3 biomech.errors._leaf",
        "biomech.forward.muscles:4 biomech.muscle.curves_thelen2003._secret"]
    assert _private_crossings("biomech.muscle.fast_compliant", tree) == [
        "biomech.muscle.fast_compliant:2 biomech.spec.functions._hidden",
        "biomech.muscle.fast_compliant:3 biomech.errors._leaf"]


def test_long_files_and_functions_say_why():
    """A file over 600 lines says why on its first line; a function over 100 lines on a comment
    line just above its ``def`` (or its first body lines)."""
    offenders = []
    for name, path, tree in _modules():
        lines = path.read_text(encoding="utf-8").splitlines()
        if len(lines) > 600 and not lines[0].startswith("# Over 600 lines:"):
            offenders.append(f"{name}: {len(lines)} lines")
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.end_lineno - node.lineno >= 100:
                start = node.decorator_list[0].lineno if node.decorator_list else node.lineno
                near = lines[max(start - 3, 0):node.body[0].lineno + 1]
                if not any("#" in ln and "100" in ln for ln in near):
                    offenders.append(f"{name}.{node.name}: {node.end_lineno - node.lineno + 1} lines")
    assert not offenders, offenders


def _lint(project: Path) -> subprocess.CompletedProcess:
    code = ("import sys; from importlinter.cli import lint_imports; "
            "sys.exit(lint_imports(config_filename='pyproject.toml', no_cache=True))")
    return subprocess.run([sys.executable, "-c", code], cwd=project, capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": os.pathsep.join([str(project), *sys.path])}, timeout=300)


def test_no_module_imports_the_package_root_or_the_old_facade():
    offenders = [f"{name}:{node.lineno} imports {mod}" for name, _, tree in _modules() if name != "biomech"
                 for node, mod, _ in _biomech_imports(tree) if mod in ("biomech", "biomech.api")]
    assert not offenders, offenders
    assert not (PACKAGE / "api.py").exists()


def test_function_level_imports_say_why():
    offenders = []
    for name, path, tree in _modules():
        lines = path.read_text(encoding="utf-8").splitlines()
        for node, mod, in_function in _biomech_imports(tree):
            if in_function and not any("#" in ln for ln in lines[node.lineno - 1:node.end_lineno]):
                offenders.append(f"{name}:{node.lineno} imports {mod} inside a function without a reason")
    assert not offenders, offenders


def test_layer_contracts_pass_and_an_upward_import_breaks_them(tmp_path):
    pytest.importorskip("importlinter")
    ok = _lint(ROOT)
    assert ok.returncode == 0, ok.stdout[-3000:] + ok.stderr[-3000:]
    # the same tree with spec/ (the bottom layer) importing the inverse layer
    copy = tmp_path / "tree"
    shutil.copytree(PACKAGE, copy / "biomech", ignore=shutil.ignore_patterns("__pycache__", "models"))
    shutil.copy(ROOT / "pyproject.toml", copy / "pyproject.toml")
    target = copy / "biomech" / "spec" / "model.py"
    target.write_text(target.read_text(encoding="utf-8") + "\nimport biomech.inverse.dynamics  # noqa\n",
                      encoding="utf-8")
    broken = _lint(copy)
    assert broken.returncode != 0, broken.stdout[-3000:]
    assert "biomech.spec.model -> biomech.inverse.dynamics" in broken.stdout, broken.stdout[-3000:]
    # and a cycle between two packages side by side (forward <-> control)
    target.write_text(target.read_text(encoding="utf-8").replace("import biomech.inverse.dynamics  # noqa\n", ""),
                      encoding="utf-8")
    for importer, imported in (("control/affine.py", "biomech.forward.state"),
                               ("forward/state.py", "biomech.control.affine")):
        f = copy / "biomech" / importer
        f.write_text(f.read_text(encoding="utf-8") + f"\nimport {imported}  # noqa\n", encoding="utf-8")
    cyclic = _lint(copy)
    assert cyclic.returncode != 0, cyclic.stdout[-3000:]
    assert "No import cycle between the packages of biomech BROKEN" in cyclic.stdout, cyclic.stdout[-3000:]
