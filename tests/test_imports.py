"""Every runtime module imports without SymPy: the runtime loads what derive wrote and never derives."""
from __future__ import annotations

import json
import subprocess
import sys

# Run in a fresh interpreter: the test session itself has imported SymPy (the derive tests need it).
CHECK = r"""
import json, pkgutil, sys
import rrr_sym
names = sorted(m.name for m in pkgutil.walk_packages(rrr_sym.__path__, prefix="rrr_sym."))
for name in names:
    __import__(name)
print(json.dumps({"modules": names, "sympy": sorted(m for m in sys.modules if m.split(".")[0] == "sympy")[:5]}))
"""


def test_every_runtime_module_imports_without_sympy():
    run = subprocess.run([sys.executable, "-c", CHECK], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    found = json.loads(run.stdout.strip().splitlines()[-1])
    # The walk really saw the runtime (a walk over nothing would pass the SymPy check trivially).
    for module in ("rrr_sym.model", "rrr_sym.trajectory", "rrr_sym.trajectory.ik", "rrr_sym.control", "rrr_sym.simulate",
                   "rrr_sym.tune", "rrr_sym.plots"):
        assert module in found["modules"]
    assert found["sympy"] == [], f"importing the runtime imported SymPy: {found['sympy']}"
