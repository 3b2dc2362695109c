"""The layers of src/rrr_sym point down only (CONTRIBUTING.md's table), and derive/ takes only the plumbing.

Every import counts, also one inside a function, except the documented one: a result's ``plot`` methods
import ``rrr_sym.plots`` when they are called.
"""
from __future__ import annotations

import ast
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1]

#: Top to bottom; a package may import those below it (and those on its own row).
LAYERS = (
    ("cli",),
    ("sweep", "_cluster"),
    ("task",),
    ("identify", "recording", "excitation", "tune", "plan"),
    ("plots", "_study_table"),
    ("simulate",),
    ("control", "stability", "trajectory"),
    ("model",),
    ("_core", "errors"),
)
RANK = {name: k for k, row in enumerate(LAYERS) for name in row}
#: The one way up: (importing module, imported package), each inside a function that plots a result.
UPWARD = {("rrr_sym.simulate.result", "plots")}


def imports(path: pathlib.Path, module: str):
    """(imported rrr_sym package, line) of every import in a module, with relative imports resolved."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            base = (package[:len(package) - node.level + 1] if node.level else []) + (node.module or "").split(".")
            names = [base + [a.name] for a in node.names] if base == ["rrr_sym"] else [base]
        elif isinstance(node, ast.Import):
            names = [a.name.split(".") for a in node.names]
        else:
            continue
        for parts in names:
            parts = [p for p in parts if p]
            if parts[:1] == ["rrr_sym"] and len(parts) > 1:
                yield parts[1], node.lineno


def modules(top: str):
    base = ROOT / "src" if top == "rrr_sym" else ROOT
    for path in sorted((base / top).rglob("*.py")):
        parts = list(path.relative_to(base).with_suffix("").parts)
        if parts[-1] == "__main__":
            continue  # `python -m` entry points call the command line
        yield path, ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def test_every_package_has_a_layer():
    packages = {p.name if p.is_dir() else p.stem for p in (ROOT / "src" / "rrr_sym").iterdir()
                if (p.is_dir() and (p / "__init__.py").exists()) or (p.suffix == ".py" and p.stem != "__init__")}
    assert packages == set(RANK), f"packages without a layer: {sorted(packages - set(RANK))}; " \
                                  f"layers without a package: {sorted(set(RANK) - packages)}"


def test_imports_point_down():
    upward = []
    for path, module in modules("rrr_sym"):
        parts = module.split(".")
        if len(parts) < 2:
            continue  # the package's own __init__: load, Model
        here = parts[1]
        for target, line in imports(path, module):
            if target in RANK and RANK[target] < RANK[here] and (module, target) not in UPWARD:
                upward.append(f"{path.relative_to(ROOT)}:{line}: {here} imports {target}, a layer above it")
    assert not upward, "\n".join(upward)


def test_derive_takes_only_the_plumbing():
    taken = sorted({f"{path.relative_to(ROOT)}: rrr_sym.{target}" for path, module in modules("derive")
                    for target, _ in imports(path, module) if target not in ("_core", "errors")})
    assert not taken, taken
