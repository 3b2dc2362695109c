"""The package as pip installs it: every folder of code is listed in pyproject.toml, and a wheel carries it."""
from __future__ import annotations

import pathlib
import tomllib

ROOT = pathlib.Path(__file__).resolve().parents[1]


def listed_packages() -> set:
    return set(tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["setuptools"]["packages"])


def code_packages() -> set:
    """Every folder with an ``__init__.py`` under src/rrr_sym and derive, as a dotted package name."""
    found = set()
    for base, top in ((ROOT / "src", "rrr_sym"), (ROOT, "derive")):
        for init in (base / top).rglob("__init__.py"):
            found.add(".".join(init.parent.relative_to(base).parts))
    return found


def test_every_package_is_listed_for_the_install():
    missing = sorted(code_packages() - listed_packages())
    assert not missing, f"pyproject.toml [tool.setuptools] packages lacks {missing}: a pip install would leave them out"


def test_no_listed_package_is_gone():
    gone = sorted(p for p in listed_packages() - code_packages() if p != "rrr_sym.generated")
    assert not gone, f"pyproject.toml lists packages that do not exist: {gone}"
