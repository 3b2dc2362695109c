"""How long the printed equations are: the shortest form per coefficient against SymPy's ``fu``.

    python benchmarks/bench_equations.py [--robots planar2r rrr scara] [--fu-max-ops N]

For every robot with the Lagrangian closed form this script groups ``M``
(upper triangle), ``C`` and ``G`` as the symbolic document does (by
barycentric parameter, by ``qd`` inside ``C``, by ``g`` inside ``G``) and
sums ``sympy.count_ops`` over the coefficients in three forms: the canonical
form of `derive.lagrange.reduce_trig` (what the document printed before),
``sympy.fu`` applied to each coefficient, and `derive.documents.trig.shortest` (what it
prints now), with the time each took.  Then, from the committed documents of
``generated/<robot>/``, the number of printed lines and the operations of the
seed arm's ``M_11``, ``G`` and ``C`` in the symbolic and the numeric
document, and, where ``pdflatex`` is installed, the pages of each PDF and
the time of its one pass.

Same run, same machine: the three forms are timed one after the other.
"""
from __future__ import annotations

import argparse
import os
import pathlib
import shlex
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import sympy  # noqa: E402

from derive.description import load_robot  # noqa: E402
from derive.documents.angles import absolute_angles  # noqa: E402
from derive.documents.trig import shortest  # noqa: E402
from derive.lagrange import derive_dynamics, reduce_trig  # noqa: E402


def coefficients(model):
    """The printed coefficients: (matrix name, coefficient) for M (upper), C and G."""
    bary = [s for b in model.params.barycentric for s in b.symbols()]
    n = model.n
    out = []

    def add(name, expr, inner):
        expr = sympy.expand(expr)
        if expr == 0:
            return
        for _, coeff in sympy.Poly(expr, *bary, *inner).terms():
            out.append((name, coeff))

    for j in range(n):
        for k in range(n):
            if k >= j:
                add("M", model.M[j, k], [])
            add("C", model.C[j, k], list(model.qd))
        add("G", model.G[j], list(model.params.gravity))
    return out


def rows(document: str) -> dict:
    """lhs -> number of printed lines, from a generated Markdown document."""
    out, current = {}, None
    for line in document.splitlines():
        if line.startswith("&\\quad") and current:
            out[current] += 1
        elif " &= " in line:
            current = line.split(" &= ")[0]
            out[current] = 1
        else:
            current = None
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", nargs="+", default=["planar2r", "rrr", "scara"])
    ap.add_argument("--fu-max-ops", type=int, default=400, help="skip fu on coefficients longer than this")
    args = ap.parse_args(argv)
    print("command:", shlex.join([sys.executable, *sys.argv]))
    print(f"cores: {os.cpu_count()}, sympy {sympy.__version__}")
    print()
    print(f"{'robot':<10} {'matrix':<6} {'coeffs':>6} {'canonical':>10} {'fu':>8} {'shortest':>9} "
          f"{'longer than fu':>15} {'t fu (s)':>9} {'t shortest (s)':>15}")
    for name in args.robots:
        model = derive_dynamics(load_robot(ROOT / "derive" / "robots" / f"{name}.toml"))
        if model.M is None:
            print(f"{name:<10} (no closed form in symbols)")
            continue
        angles = absolute_angles(model.robot, model.q)
        groups: dict = {}
        for matrix, coeff in coefficients(model):
            groups.setdefault(matrix, []).append(coeff)
        for matrix in ("M", "C", "G"):
            coeffs = groups.get(matrix, [])
            canonical = sum(sympy.count_ops(reduce_trig(c, model.q)) for c in coeffs)
            t = time.perf_counter()
            fus = [sympy.count_ops(sympy.fu(c)) if sympy.count_ops(c) <= args.fu_max_ops else None for c in coeffs]
            t_fu = time.perf_counter() - t
            t = time.perf_counter()
            ours = [sympy.count_ops(shortest(c, model.q, angles, fu=False)) for c in coeffs]
            t_ours = time.perf_counter() - t
            longer = sum(1 for a, b in zip(ours, fus) if b is not None and a > b)
            fu_total = sum(b for b in fus if b is not None)
            print(f"{name:<10} {matrix:<6} {len(coeffs):>6} {canonical:>10} {fu_total:>8} {sum(ours):>9} "
                  f"{longer:>15} {t_fu:>9.2f} {t_ours:>15.2f}")
    print()
    print("printed lines of the committed documents (generated/<robot>/*.md):")
    for name in ("rrr",):
        for stem in ("equations", "equations_numeric"):
            text = (ROOT / "generated" / name / f"{stem}.md").read_text(encoding="utf-8")
            r = rows(text)
            m11 = r.get("M_{11}", 0)
            g = sum(v for k, v in r.items() if k.startswith("G_{"))
            c = sum(v for k, v in r.items() if k.startswith("C_{"))
            print(f"  {name} {stem}.md: M_11 {m11} lines, G {g} lines (3 entries), C {c} lines (9 entries), "
                  f"{len(text.splitlines())} lines in all")
    exe = shutil.which("pdflatex")
    if exe is None:
        print("pdflatex is not installed: no page counts")
        return 0
    print()
    print("PDF pages (one pdflatex pass each):")
    for folder in sorted(p for p in (ROOT / "generated").iterdir() if p.is_dir()):
        for stem in ("equations", "equations_numeric"):
            with tempfile.TemporaryDirectory() as tmp:
                t = time.perf_counter()
                done = subprocess.run([exe, "-interaction=nonstopmode", "-halt-on-error", "-output-directory", tmp,
                                       str(folder / f"{stem}.tex")], capture_output=True, text=True, errors="replace")
                elapsed = time.perf_counter() - t
                pages = "failed"
                if done.returncode == 0:
                    log = pathlib.Path(tmp, f"{stem}.log").read_text(errors="replace")
                    found = [line for line in log.splitlines() if "Output written on" in line]
                    pages = found[0].split("(")[1].split(" page")[0] if found else "?"
                print(f"  {folder.name:<10} {stem + '.pdf':<24} {pages:>4} pages, {elapsed:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
