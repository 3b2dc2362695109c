"""Emit the equations of motion of a derived model as LaTeX and Markdown.

`emit_latex` writes two documents, each as ``.tex`` (a stand-alone
``article`` that compiles with one plain ``pdflatex`` pass, using only
``amsmath``, ``geometry`` and ``hyperref`` of texlive-latex-base) and as
``.md`` (GitHub-flavoured Markdown with ``$$`` math blocks and pipe tables):
``equations`` in symbols, every runtime parameter kept, and
``equations_numeric`` with the robot file's numbers substituted
(`derive.documents.numeric.numeric_model`), printed to `DIGITS` significant
digits.  Both hold the same sections:

1. the equation of motion, the Denavit–Hartenberg convention and a linked
   table of contents,
2. the DH table and the link transforms ``A_i``,
3. the tool position and the Jacobian,
4. (symbolic document) the barycentric parameters as expressions of the
   runtime parameters,
5. the rows of ``tau``, the entries of ``M`` (upper triangle), of ``C``
   (every entry up to 4 joints, ``C qd`` beyond; with the Christoffel
   formula), of ``G`` and of the friction ``F``,
6. the regressor: the order of the dynamic parameters ``pi`` (a table), the
   nonzero entries of ``Y`` (symbolic document, arms with the closed form
   and up to `derive.documents.sections.REGRESSOR_MAX_JOINTS` joints) and
   the regrouped base parameters,
7. the table of the runtime parameters.

Notation (the symbol names of the model on the left):

=============================  =============================================
``q1, qd1, qdd1, tau1``        ``q_{1}, \\dot{q}_{1}, \\ddot{q}_{1}, \\tau_{1}``
``M_1``                        ``\\bar{m}_{1}`` (mass including the payload)
``MX_1, MY_1, MZ_1``           ``h_{1,x}, h_{1,y}, h_{1,z}`` (first moment)
``LXX_1 .. LXZ_1``             ``L_{1,xx} .. L_{1,xz}`` (inertia about origin)
``IA_1``                       ``I_{a,1}`` (armature)
``FV_1, FCP_1, FCN_1``         ``F_{v,1}, F_{c+,1}, F_{c-,1}`` (friction in pi)
``LZZ_1R``                     ``L_{1,zz}^{R}`` (a regrouped base parameter)
``m1, c1x, I1xx, Jm1, G1``     ``m_{1}, c_{1,x}, I_{1,xx}, J_{m,1}, N_{1}``
``B1, Tcp1, Tcn1``             ``B_{1}, T_{c+,1}, T_{c-,1}``
``payload, g_x``               ``m_{p}, g_{x}``
=============================  =============================================

The gear ratio is printed ``N_i`` so that it cannot be confused with the
gravity vector ``G``.  Exact rationals with a terminating decimal expansion
(all the DH values of a robot file) print as that decimal, which is still
exact; others print as fractions.

In the symbolic document entries are printed grouped by barycentric
parameter, in the order of ``model.params`` (``C`` by ``qd`` inside, ``G``
by ``g``), each coefficient in the shortest trigonometric form of
`derive.documents.trig.shortest`; in the numeric document each entry (each
``qd`` monomial's coefficient, for ``C``) is in that form.  An entry with
more than `MAX_OPS` operations (symbolic) or
`derive.documents.context.NUMERIC_MAX_TERMS` terms (numeric) is not
printed, nor one `derive.documents.numeric` left `TOO_LONG`; a sentence
names it and refers to the generated C source instead.

The output is a function of the model and the banner only: no dates, no
paths, no iteration over unordered containers.

The parts are in `derive.documents`: the sections build one list of blocks
per document (`derive.documents.sections.content`), which
`derive.documents.render_tex` and `derive.documents.render_md` print.
"""
from __future__ import annotations

import pathlib

from .documents.context import MAX_OPS
from .documents.render_md import render_md
from .documents.render_tex import render_tex
from .documents.sections import content

__all__ = ["emit_latex", "MAX_OPS"]


def _banner_lines(banner) -> list[str]:
    lines = []
    for entry in banner:
        lines.extend(str(entry).splitlines() or [""])
    return lines


#: Significant digits of the numbers of the numeric document.
DIGITS = 5


def emit_latex(model, numeric, out_dir, banner, base=None) -> list[pathlib.Path]:
    """Write the symbolic and the numeric equations of ``model`` into ``out_dir``.

    Parameters
    ----------
    model : derive.lagrange.Dynamics
        The derived model.
    numeric : derive.documents.numeric.NumericModel
        The same model with the robot file's parameters substituted
        (`derive.documents.numeric.numeric_model`).
    out_dir : pathlib.Path
        An existing directory.
    banner : list of str
        Plain-text lines that open every file as comments (``% `` lines in
        the .tex files, one ``<!-- ... -->`` block in the .md files).
    base : derive.regressor.BaseParameters, optional
        The base parameters, whose regrouping the documents print.

    Returns
    -------
    list of pathlib.Path
        The paths of ``equations.tex``, ``equations.md``,
        ``equations_numeric.tex`` and ``equations_numeric.md``, in that order.
    """
    out_dir = pathlib.Path(out_dir)
    lines = _banner_lines(banner)
    files = []
    for stem, digits in (("equations", None), ("equations_numeric", DIGITS)):
        blocks = content(model, numeric, digits, base)
        files += [(out_dir / f"{stem}.tex", render_tex(blocks, lines, stem)), (out_dir / f"{stem}.md", render_md(blocks, lines))]
    for path, text in files:
        with open(path, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)
    return [path for path, _ in files]
