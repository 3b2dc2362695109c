"""Reading numpydoc docstrings for the tests that hold them to the signatures (test_docstrings.py and others).

In the manner of python-control's ``control/tests/docstrings_test.py``: the
signature is the truth; `sections` splits a docstring by its numpydoc
headings, `documented` gives the names a Parameters (or Attributes) section
documents, `expected` the names a signature takes, and `public_callables` the
public functions, classes and methods of some modules.
"""
from __future__ import annotations

import inspect
import re

HEADER = re.compile(r"^(?P<indent> *)(?P<title>[A-Z][A-Za-z ]+)\n(?P=indent)-{3,}\n", re.MULTILINE)


def sections(doc: str) -> dict:
    """numpydoc section title -> its text."""
    doc = inspect.cleandoc(doc or "")
    found = list(HEADER.finditer(doc))
    return {m["title"]: doc[m.end(): found[i + 1].start() if i + 1 < len(found) else len(doc)]
            for i, m in enumerate(found)}


def documented(text: str) -> set:
    """The names a Parameters (or Attributes) section documents: ``name : type`` or ``a, b : type`` lines."""
    names = set()
    for line in text.splitlines():
        m = re.match(r"^(\*{0,2}\w+(?:, \*{0,2}\w+)*)\s*(?::|$)", line)
        if m:
            names.update(m.group(1).split(", "))
    return names


def expected(signature: inspect.Signature) -> set:
    names = set()
    for p in signature.parameters.values():
        if p.name in ("self", "cls"):
            continue
        star = {inspect.Parameter.VAR_POSITIONAL: "*", inspect.Parameter.VAR_KEYWORD: "**"}.get(p.kind, "")
        names.add(star + p.name)
    return names


def public_callables(modules) -> list:
    """(label, callable, docstring sections to read) for every public function, class and method of ``modules``."""
    out = []
    for module in modules:
        for name in module.__all__:
            obj = getattr(module, name)
            home = getattr(obj, "__module__", None) or ""
            if home != module.__name__ and not (hasattr(module, "__path__") and home.startswith(module.__name__ + ".")):
                continue  # a constant, or re-exported from the module that defines it (checked there); a package
                # answers for what its own submodules define
            if inspect.isclass(obj):
                if not getattr(obj, "_is_protocol", False):  # a typing.Protocol is never built: no parameters
                    out.append((f"{module.__name__}.{name}", obj, ("Parameters", "Attributes")))
                for meth_name, meth in inspect.getmembers(obj, inspect.isfunction):
                    if not meth_name.startswith("_"):
                        out.append((f"{module.__name__}.{name}.{meth_name}", meth, ("Parameters",)))
                for meth_name, meth in inspect.getmembers(obj, inspect.ismethod):  # classmethods
                    if not meth_name.startswith("_"):
                        out.append((f"{module.__name__}.{name}.{meth_name}", meth, ("Parameters",)))
            elif inspect.isfunction(obj):
                out.append((f"{module.__name__}.{name}", obj, ("Parameters",)))
    return out
