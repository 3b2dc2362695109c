"""What every section of an equations document shares, and how one entry is printed (or named as too long).

`Context` holds the model, its numbers, the printer and the list of blocks;
`Context.entry` prints ``name = expr``, grouped by parameter and each
coefficient in its shortest trigonometric form, unless the entry has more
than `MAX_OPS` operations (symbolic document) or `NUMERIC_MAX_TERMS` terms
(numeric document), or `derive.documents.numeric` left it `TOO_LONG`: then a
sentence (`too_large`) names it and refers to the generated C source.
"""
from __future__ import annotations

import sympy

from .angles import absolute_angles
from .blocks import Equations, Para, Text, code, math, prose
from .layout import Terms, equation, expr_chunks, grouped_chunks
from .numeric import MAX_TERMS, TOO_LONG
from .trig import shortest

__all__ = ["MAX_OPS", "NUMERIC_MAX_TERMS", "Context", "subscript", "too_large"]


#: Entries with more operations than this (``sympy.count_ops``) are not printed in symbols.
MAX_OPS = 3000

#: Entries of the numeric document with more terms than this are not printed (the Coriolis terms of a
#: 7-joint arm with full inertia tensors have thousands: pages of numbers no one reads).
NUMERIC_MAX_TERMS = 1000


def subscript(n: int, *idx: int) -> str:
    """The subscript of a matrix entry, ``12`` for row 1 and column 2; ``1,2`` for arms of more than 9 joints."""
    return ("," if n > 9 else "").join(str(i) for i in idx)


def too_large(name: str, size: int | None, robot: str, functions: tuple[str, ...], numeric: bool = False) -> Para:
    """The sentence that stands for an entry too long to print: it names the entry and the C functions to read.

    Parameters
    ----------
    name : str
        The entry's LaTeX name (``M_{11}``).
    size : int or None
        Its operations (symbolic document) or terms (numeric document); None for an entry
        `derive.documents.numeric` left `TOO_LONG`.
    robot : str
        The robot's name, the prefix of the C functions.
    functions : tuple of str
        The generated functions that compute the entry (``("mass_matrix",)``).
    numeric : bool, optional
        Whether the sentence is for the numeric document.
    """
    if size is None:  # TOO_LONG
        what = (f" has more than {MAX_TERMS} terms with the robot file's numbers (or needs more work than the "
                "derivation spends on the numeric document), too many to compute; see ")
    elif numeric:
        what = (f" has {size} terms with the robot file's numbers, too many to read (the limit is "
                f"{NUMERIC_MAX_TERMS}); see ")
    else:
        what = f" has {size} operations, too many to print (the limit is {MAX_OPS}); see "
    pieces = [prose("The entry "), math(name), prose(what)]
    for k, fn in enumerate(functions):
        if k:
            pieces.append(prose(" and "))
        pieces.append(code(f"{robot}_{fn}"))
    pieces += [prose(" in the generated C source "), code(f"{robot}.c")]
    if not numeric:
        pieces += [prose(", or the entry with the robot file's numbers in "), code("equations_numeric.md")]
    pieces.append(prose("."))
    return Para(Text(*pieces))


class Context:
    """What every section needs: the model, its numbers, the printer and the block list."""

    def __init__(self, model, numeric, digits: int | None):
        self.model = model
        self.numeric = numeric
        self.is_numeric = digits is not None
        self.terms = Terms(model, digits)
        self.robot = model.robot
        self.params = model.params
        self.n = model.n
        self.bary = [s for b in model.params.barycentric for s in b.symbols()]
        angles = absolute_angles(model.robot, model.q)
        # fu is left out: it is slow, and the tests hold every printed coefficient to be no longer than its form
        self.short = lambda expr: shortest(expr, model.q, angles, fu=False)
        self.blocks: list = []

    def add(self, block):
        """Append ``block`` to the document; an `Equations` right after another joins it."""
        # consecutive equations share one aligned block, as a hand-written derivation does
        if isinstance(block, Equations) and self.blocks and isinstance(self.blocks[-1], Equations):
            self.blocks[-1] = Equations(self.blocks[-1].rows + block.rows)
        else:
            self.blocks.append(block)

    def entry(self, name: str, expr, *, outer=(), inner=(), functions=()):
        """Print ``name = expr``: grouped by ``outer`` with ``inner`` inside (see `grouped_chunks`), or whole."""
        if expr == TOO_LONG:
            self.add(too_large(name, None, self.robot.name, functions, numeric=True))
            return
        if self.is_numeric:
            count = len(sympy.Add.make_args(expr))
            if count > NUMERIC_MAX_TERMS:
                self.add(too_large(name, count, self.robot.name, functions, numeric=True))
                return
        else:
            ops = sympy.count_ops(expr)
            if ops > MAX_OPS:
                self.add(too_large(name, ops, self.robot.name, functions))
                return
        if outer or inner:
            chunks = grouped_chunks(self.terms, expr, list(outer), list(inner), self.short)
        else:
            chunks = expr_chunks(self.terms, self.short(expr))
        self.add(Equations([equation(name, chunks)]))
