"""Two ways to derive the regressor Y on the recursive tape, and what the code of each costs.

    python benchmarks/bench_regressor.py [--robots rrr puma560 panda]

``derive`` differentiates the tape's Newton–Euler torques by forward mode,
one pass per inertial parameter (`derive.recursive.Tape.derivatives`, what
`derive.regressor` does).  The alternative re-runs the Newton–Euler
recursion once per inertial column with that parameter 1 and every other 0
(the link velocities and accelerations are shared through the tape).  For
each robot this script prints, for both, the SymPy operations after CSE,
the CasADi instructions and the time to build and lower the columns, and
checks that both give the same Y at a random state.

Same run, same machine: the two are timed one after the other.
"""
from __future__ import annotations

import argparse
import os
import pathlib
import shlex
import sys
import time
from types import SimpleNamespace

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import casadi  # noqa: E402
import numpy as np  # noqa: E402
import sympy  # noqa: E402

from derive import codegen  # noqa: E402
from derive.description import load_robot  # noqa: E402
from derive.emit_casadi import build_function  # noqa: E402
from derive.lagrange import derive_dynamics  # noqa: E402
from derive.recursive import Tape, _Links, _rnea  # noqa: E402
from derive.regressor import PER_JOINT  # noqa: E402


def unit_columns(model):
    """The regressor's exprs with the 10 inertial columns of each link from a recursion with unit parameters."""
    robot, n = model.robot, model.n
    tape = Tape()
    links = _Links(tape, robot, model.q)
    zero, one = sympy.Integer(0), sympy.Integer(1)
    columns = {}
    for j in range(n):
        for k in range(10):
            bary = []
            for i in range(n):
                v = [one if (i, m) == (j, k) else zero for m in range(10)]
                bary.append(SimpleNamespace(mass=v[0], first=tuple(v[1:4]), inertia=tuple(v[4:10])))
            tau, _ = _rnea(tape, links, SimpleNamespace(barycentric=bary), model.qd, model.qdd,
                           model.params.gravity)
            columns[j, k] = [tape.let(t) for t in tau]
    forward = model.regressor.Y  # the armature and friction columns are the same in both
    exprs = []
    for i in range(n):
        for j in range(n):
            base = i * PER_JOINT * n + PER_JOINT * j
            exprs += [columns[j, k][i] for k in range(10)] + list(forward[base + 10:base + PER_JOINT])
    return tuple(exprs), tuple(tape.assignments)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=["rrr", "puma560", "panda"])
    args = parser.parse_args(argv)
    print("command:", shlex.join([sys.executable] + sys.argv), "| cores:", os.cpu_count())
    print(f"{'robot':10} {'form':16} {'ops':>7} {'CasADi':>7} {'build s':>8} {'lower s':>8}")
    for name in args.robots:
        stages = {}
        model = derive_dynamics(load_robot(ROOT / "derive" / "robots" / f"{name}.toml"), lagrangian=False,
                                progress=lambda message, step=None: stages.setdefault(message, time.perf_counter()))
        total = time.perf_counter() - stages["regressor"]  # the last stage without the closed form: Y and Y_sl
        spec = next(forms[0] for forms in codegen.function_specs(model) if forms[0].name == "regressor")
        start = time.perf_counter()
        low = codegen.lower(model, spec)
        forward = (low, total, time.perf_counter() - start)
        start = time.perf_counter()
        exprs, tape = unit_columns(model)
        built = time.perf_counter() - start
        start = time.perf_counter()
        other = codegen.lower(model, codegen.FunctionSpec(spec.name, spec.doc, spec.inputs, spec.output, exprs,
                                                          False, "recursive", tape))
        unit = (other, built, time.perf_counter() - start)
        values = []
        rng = np.random.default_rng(1)
        state = [rng.uniform(-2, 2, model.n) for _ in range(3)]
        for label, (lowered, build, lowering) in (("forward mode", forward), ("unit recursion", unit)):
            f = build_function(lowered)
            values.append(np.array(f(*state, casadi.DM(model.params.defaults))))
            note = "  (Y and Y_sl)" if label == "forward mode" else "  (Y)"
            print(f"{name:10} {label:16} {lowered.ops:7d} {f.n_instructions():7d} {build:8.2f} {lowering:8.2f}{note}")
        assert np.allclose(values[0], values[1], rtol=1e-12, atol=1e-12), name
    return 0


if __name__ == "__main__":
    sys.exit(main())
