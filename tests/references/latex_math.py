"""Read the LaTeX math of the equations documents back into SymPy.

The tests hold every printed entry of ``equations.md`` / ``equations.tex``
equal to the model's, so they need a reader that does not share code with
the printer (`derive.emit_latex`): this one is written from the printed
forms alone.  It is not ``sympy.parsing.latex`` (that needs antlr4, which
the project does not depend on), and it is strict: whatever it does not
understand raises ``ValueError`` with the position and the text around it,
instead of guessing.

`equations` splits a document into its displayed equations, `parse` turns
one right-hand side into a SymPy expression (or matrix), `names_for` gives
the LaTeX name of every symbol of a model from the project's notation, and
`trig_equal` / `close` compare expressions up to ``sin^2 + cos^2 = 1``.

Notes
-----
The math understood by `parse`:

* numbers: integers, decimals (read as the exact rationals they print,
  ``0.09 = 9/100``), ``\\frac{a}{b}``, ``1.2345 \\times 10^{-5}``,
  ``1.2 \\cdot 10^{-5}``, ``10^{-5}``, ``\\pi``, ``e^{x}``, ``\\sqrt{x}``,
  ``\\sqrt[n]{x}``;
* ``+``, ``-`` (unary and binary), products by juxtaposition, ``\\cdot`` and
  ``\\times``; a number only opens a product or follows ``\\cdot`` /
  ``\\times`` (``2 3`` and ``x 2`` are errors, not guesses);
* powers ``^{k}`` and ``^k`` (one character); groups ``{...}``, ``(...)``,
  ``[...]``, ``\\left( \\right)``, ``\\left[ \\right]``, ``\\bigl( \\bigr)``,
  ``\\Bigl( \\Bigr)`` (and ``\\biggl``, ``\\Biggl``), each closed by its own
  kind; ``\\left| x \\right|`` and ``|x|`` for ``Abs``;
* spacing ``\\,`` ``\\;`` ``\\:`` ``\\!`` ``\\quad`` ``\\qquad`` ``~``;
* functions ``\\sin``, ``\\cos``, ``\\tan``, ``\\operatorname{sign}`` in
  SymPy's printed forms: ``\\sin {q_{2}}``, ``\\cos^{2} {q_{2}}``,
  ``\\sin{\\left(q_{2} + q_{3} \\right)}``, ``\\operatorname{sign}\\dot{q}_{1}``
  (an unbraced argument is one symbol or number: SymPy prints
  ``sign(q1 q2)`` as ``\\operatorname{sign}q_{1} q_{2}``, which reads as
  ``sign(q1) q2`` here);
* ``\\begin{cases} a & \\text{for}\\: x > 0 \\\\ b & \\text{otherwise}
  \\end{cases}`` as ``Piecewise`` (relations ``> < = \\geq \\leq \\neq``,
  joined by ``\\wedge`` and ``\\vee``);
* ``matrix``, ``pmatrix`` and ``bmatrix`` environments as ``sympy.Matrix``.

A symbol is a letter, a Greek letter (``\\tau``) or an accented or styled
letter (``\\dot{q}``, ``\\ddot{q}``, ``\\bar{m}``, ``\\mathrm{x}``), with an
optional subscript ``_{...}`` or ``_k``; its name, with the white space
removed, must be a key of ``names`` (also compared without white space, and
``_k`` read as ``_{k}``).  An unknown name is an error that names it.
"""
from __future__ import annotations

import dataclasses
import functools
import operator
import re

import sympy

__all__ = ["parse", "equations", "names_for", "trig_equal", "close"]

# commands that only space the math
_SPACING = {"quad", "qquad"}
_SPACING_SYMBOLS = {",", ";", ":", "!", " "}
# letters set as a symbol's base
_GREEK = {
    "alpha", "beta", "gamma", "delta", "epsilon", "varepsilon", "zeta", "eta", "theta", "vartheta", "iota",
    "kappa", "lambda", "mu", "nu", "xi", "rho", "varrho", "sigma", "varsigma", "tau", "upsilon", "phi",
    "varphi", "chi", "psi", "omega", "Gamma", "Delta", "Theta", "Lambda", "Xi", "Sigma", "Upsilon", "Phi",
    "Psi", "Omega", "ell", "pi",
}
# commands whose braced argument is a letter they decorate
_ACCENTS = {"dot", "ddot", "bar", "hat", "tilde", "vec", "check", "breve", "mathrm", "mathbf", "mathit",
            "boldsymbol", "overline"}
_FUNCTIONS = {"sin": sympy.sin, "cos": sympy.cos, "tan": sympy.tan}
_OPERATORS = {"sign": sympy.sign}
# opening delimiter -> the closing one, for the sized pairs
_SIZED = {"bigl": "bigr", "Bigl": "Bigr", "biggl": "biggr", "Biggl": "Biggr"}
_PAIRS = {"(": ")", "[": "]", "|": "|"}
_RELATIONS = {">": sympy.Gt, "<": sympy.Lt, "=": sympy.Eq}
_RELATION_COMMANDS = {"geq": sympy.Ge, "ge": sympy.Ge, "leq": sympy.Le, "le": sympy.Le, "neq": sympy.Ne, "ne": sympy.Ne}
_MATRICES = {"matrix", "pmatrix", "bmatrix"}
# every command the parser knows, to tell an unsupported one from a misplaced one
_KNOWN = ({"left", "right", "frac", "dfrac", "tfrac", "sqrt", "operatorname", "begin", "end", "cdot", "times", "text",
           "wedge", "land", "vee", "lor"}
          | _GREEK | _ACCENTS | set(_FUNCTIONS) | set(_SIZED) | set(_SIZED.values()) | set(_RELATION_COMMANDS))


def _where(text: str, pos: int, width: int = 30) -> str:
    """``position N: 'before' >>> 'after'``, to put in an error message."""
    before = text[max(0, pos - width):pos].replace("\n", " ")
    after = text[pos:pos + width].replace("\n", " ")
    return f"position {pos}: '{before}' >>> '{after}'"


# --------------------------------------------------------------------------
# tokens
# --------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class _Token:
    kind: str  # "cmd" (a control word), "num", "letter", "char", "rowsep" (\\), "end"
    value: str
    pos: int
    end: int


def _tokens(text: str) -> list[_Token]:
    """The tokens of ``text``; spacing is dropped."""
    out = []
    i, n = 0, len(text)
    while i < n:
        ch = text[i]
        if ch.isspace() or ch == "~":
            i += 1
        elif ch == "\\":
            if i + 1 >= n:
                raise ValueError(f"a lone backslash at {_where(text, i)}")
            nxt = text[i + 1]
            if nxt.isalpha():
                j = i + 1
                while j < n and text[j].isalpha():
                    j += 1
                name = text[i + 1:j]
                if name not in _SPACING:
                    out.append(_Token("cmd", name, i, j))
                i = j
            elif nxt == "\\":
                out.append(_Token("rowsep", "\\\\", i, i + 2))
                i += 2
            elif nxt in _SPACING_SYMBOLS:
                i += 2
            else:
                raise ValueError(f"unsupported control symbol '\\{nxt}' at {_where(text, i)}")
        elif ch.isdigit():
            m = re.compile(r"\d+(\.\d+)?").match(text, i)
            out.append(_Token("num", m.group(0), i, m.end()))
            i = m.end()
        elif ch.isalpha() and ch.isascii():
            out.append(_Token("letter", ch, i, i + 1))
            i += 1
        elif ch in "{}()[]|+-=<>&^_,":
            out.append(_Token("char", ch, i, i + 1))
            i += 1
        else:
            raise ValueError(f"unexpected character {ch!r} at {_where(text, i)}")
    out.append(_Token("end", "", n, n))
    return out


def _canonical(name: str) -> str:
    """``name`` without white space, with ``_k`` written ``_{k}``."""
    name = re.sub(r"\s+", "", name)
    return re.sub(r"_([^{\\])", r"_{\1}", name)


# --------------------------------------------------------------------------
# the parser
# --------------------------------------------------------------------------
class _Parser:
    """Recursive descent over the tokens of one piece of math."""

    def __init__(self, text: str, names: dict):
        self.text = text
        self.toks = _tokens(text)
        self.k = 0
        self.names = {}
        for key, sym in names.items():
            self.names[_canonical(key)] = sym
        self.bars = 0  # depth of |...| groups: there a bar closes, it does not open

    # -- helpers --------------------------------------------------------
    @property
    def tok(self) -> _Token:
        return self.toks[self.k]

    def fail(self, message: str, tok: _Token | None = None):
        tok = tok or self.tok
        raise ValueError(f"{message} at {_where(self.text, tok.pos)}")

    def is_char(self, ch: str) -> bool:
        return self.tok.kind == "char" and self.tok.value == ch

    def is_cmd(self, *names: str) -> bool:
        return self.tok.kind == "cmd" and self.tok.value in names

    def take(self) -> _Token:
        tok = self.tok
        self.k += 1
        return tok

    def expect_char(self, ch: str, what: str) -> _Token:
        if not self.is_char(ch):
            self.fail(f"expected '{ch}' {what}, found {self.describe()}")
        return self.take()

    def expect_cmd(self, name: str, what: str) -> _Token:
        if not self.is_cmd(name):
            self.fail(f"expected '\\{name}' {what}, found {self.describe()}")
        return self.take()

    def describe(self, tok: _Token | None = None) -> str:
        tok = tok or self.tok
        if tok.kind == "end":
            return "the end of the text"
        if tok.kind == "cmd" and tok.value not in _KNOWN:
            return f"the unsupported command '\\{tok.value}'"
        return f"'{self.text[tok.pos:tok.end]}'"

    def raw_group(self, what: str) -> str:
        """The text of a ``{...}`` group (braces balanced), consumed."""
        open_ = self.expect_char("{", what)
        depth = 1
        while depth:
            tok = self.take()
            if tok.kind == "end":
                self.fail(f"unclosed '{{' {what}", open_)
            if tok.kind == "char" and tok.value == "{":
                depth += 1
            elif tok.kind == "char" and tok.value == "}":
                depth -= 1
        return self.text[open_.end:self.toks[self.k - 1].pos]

    # -- the grammar ----------------------------------------------------
    def parse_all(self):
        if self.tok.kind == "end":
            self.fail("empty math")
        value = self.expression()
        if self.tok.kind != "end":
            self.fail(f"unexpected {self.describe()}")
        return value

    def expression(self):
        """``[+-] term ([+-] term)*``."""
        terms = []
        sign = 1
        if self.is_char("+") or self.is_char("-"):
            sign = -1 if self.take().value == "-" else 1
        terms.append(self.signed(sign, self.term()))
        while self.is_char("+") or self.is_char("-"):
            sign = -1 if self.take().value == "-" else 1
            terms.append(self.signed(sign, self.term()))
        if any(isinstance(t, sympy.MatrixBase) for t in terms):
            try:
                return functools.reduce(operator.add, terms)
            except (TypeError, sympy.ShapeError) as exc:
                self.fail(f"cannot add these terms ({exc})")
        return sympy.Add(*terms)

    @staticmethod
    def signed(sign, value):
        return -value if sign < 0 else value

    def starts_factor(self) -> bool:
        tok = self.tok
        if tok.kind in ("num", "letter"):
            return True
        if tok.kind == "char":
            return tok.value in "{([" or (tok.value == "|" and not self.bars)
        if tok.kind == "cmd":
            return (tok.value in ("left", "frac", "dfrac", "tfrac", "sqrt", "operatorname", "begin")
                    or tok.value in _SIZED or tok.value in _FUNCTIONS or tok.value in _GREEK
                    or tok.value in _ACCENTS)
        return False

    def term(self):
        """A product: ``factor ((\\cdot|\\times)? factor)*``."""
        if not self.starts_factor():
            self.fail(f"expected a term, found {self.describe()}")
        factors = [self.power()]
        while True:
            if self.is_cmd("cdot", "times"):
                self.take()
                if not self.starts_factor():
                    self.fail(f"expected a factor, found {self.describe()}")
                factors.append(self.power())
            elif self.starts_factor():
                if self.tok.kind == "num":
                    self.fail("a number after a factor (write \\cdot or put it first)")
                factors.append(self.power())
            else:
                break
        if any(isinstance(f, sympy.MatrixBase) for f in factors):
            return functools.reduce(operator.mul, factors)
        return sympy.Mul(*factors)

    def power(self):
        base = self.primary()
        if self.is_char("^"):
            self.take()
            base = base ** self.script("^")
            if self.is_char("^"):
                self.fail("a double superscript")
        if self.is_char("_"):
            self.fail("a subscript on something that is not a symbol")
        return base

    def script(self, mark: str):
        """The argument of ``^``: a braced expression or a single character."""
        tok = self.tok
        if self.is_char("{"):
            self.take()
            value = self.expression()
            self.expect_char("}", f"to close the group after '{mark}'")
            return value
        if tok.kind == "num":
            if len(tok.value) != 1:
                self.fail(f"'{mark}{tok.value}' is ambiguous (TeX reads '{mark}{tok.value[0]}'); write '{mark}{{{tok.value}}}'")
            self.take()
            return sympy.Integer(tok.value)
        if tok.kind == "letter":
            return self.symbol()
        self.fail(f"expected an exponent after '{mark}', found {self.describe()}")

    def primary(self):
        tok = self.tok
        if tok.kind == "num":
            self.take()
            return sympy.Rational(tok.value)
        if tok.kind == "char":
            if tok.value == "{":
                self.take()
                value = self.expression()
                self.expect_char("}", "to close the group")
                return value
            if tok.value in "([":
                self.take()
                value = self.expression()
                self.expect_char(_PAIRS[tok.value], f"to close the '{tok.value}' at position {tok.pos}")
                return value
            if tok.value == "|":
                self.take()
                self.bars += 1
                value = self.expression()
                self.bars -= 1
                self.expect_char("|", f"to close the '|' at position {tok.pos}")
                return self.absolute(value, tok)
        if tok.kind == "cmd":
            name = tok.value
            if name == "left":
                return self.delimited("left", "right")
            if name in _SIZED:
                return self.delimited(name, _SIZED[name])
            if name in ("frac", "dfrac", "tfrac"):
                self.take()
                num = self.braced("as the numerator of \\frac")
                den = self.braced("as the denominator of \\frac")
                return num / den
            if name == "sqrt":
                self.take()
                if self.is_char("["):
                    self.take()
                    index = self.expression()
                    self.expect_char("]", "to close the index of \\sqrt")
                    return sympy.root(self.braced("as the argument of \\sqrt"), index)
                return sympy.sqrt(self.braced("as the argument of \\sqrt"))
            if name in _FUNCTIONS:
                self.take()
                return self.function(_FUNCTIONS[name], tok)
            if name == "operatorname":
                self.take()
                op = re.sub(r"\s+", "", self.raw_group("after \\operatorname"))
                if op not in _OPERATORS:
                    self.fail(f"unsupported operator '\\operatorname{{{op}}}'", tok)
                return self.function(_OPERATORS[op], tok)
            if name == "begin":
                return self.environment()
            if name in _GREEK or name in _ACCENTS:
                return self.symbol()
            self.fail(f"unsupported command '\\{name}'")
        if tok.kind == "letter":
            return self.symbol()
        self.fail(f"expected a factor, found {self.describe()}")

    def braced(self, what: str):
        self.expect_char("{", what)
        value = self.expression()
        self.expect_char("}", f"to close the group {what}")
        return value

    def absolute(self, value, tok):
        if isinstance(value, sympy.MatrixBase):
            self.fail("the absolute value of a matrix", tok)
        return sympy.Abs(value)

    def delimited(self, opener: str, closer: str):
        """``\\left( ... \\right)`` and the sized pairs; the delimiters must match."""
        open_tok = self.take()
        delim = self.tok
        if delim.kind != "char" or delim.value not in _PAIRS:
            self.fail(f"unsupported delimiter {self.describe()} after '\\{opener}'")
        self.take()
        outer_bars, self.bars = self.bars, 0  # inside \left| ... \right| a bar is a new group again
        value = self.expression()
        self.bars = outer_bars
        want = _PAIRS[delim.value]
        if not self.is_cmd(closer):
            self.fail(f"expected '\\{closer}{want}' to close the '\\{opener}{delim.value}' at position {open_tok.pos}, "
                      f"found {self.describe()}")
        self.take()
        if not self.is_char(want):
            self.fail(f"'\\{opener}{delim.value}' closed by '\\{closer}' with {self.describe()}")
        self.take()
        return self.absolute(value, open_tok) if delim.value == "|" else value

    def function(self, func, name_tok: _Token):
        """After ``\\sin``: ``^{k}``, then the argument (a group, or one symbol or number)."""
        exponent = None
        if self.is_char("^"):
            self.take()
            exponent = self.script("^")
        if self.is_char("{"):
            arg = self.braced("as the argument")
        elif self.is_char("(") or self.is_char("[") or self.is_cmd("left") or self.tok.value in _SIZED:
            arg = self.primary()
        elif self.tok.kind == "num":
            arg = sympy.Rational(self.take().value)
        elif self.tok.kind == "letter" or self.is_cmd(*_GREEK, *_ACCENTS):
            arg = self.symbol()
            if self.is_char("^"):
                self.fail("an unbraced function argument with a power is ambiguous")
        else:
            self.fail(f"expected the argument of {self.describe(name_tok)}, found {self.describe()}")
        if isinstance(arg, sympy.MatrixBase):
            self.fail("a function of a matrix", name_tok)
        value = func(arg)
        return value if exponent is None else value**exponent

    def symbol(self):
        """A letter, Greek letter or accented letter with an optional subscript, looked up in the names."""
        start = self.tok
        if start.kind == "letter":
            self.take()
            base = start.value
        elif start.kind == "cmd" and start.value in _GREEK:
            self.take()
            base = "\\" + start.value
        elif start.kind == "cmd" and start.value in _ACCENTS:
            self.take()
            inner = self.raw_group("after \\" + start.value)
            base = f"\\{start.value}{{{inner}}}"
        else:
            self.fail(f"expected a symbol, found {self.describe()}")
        sub = None
        if self.is_char("_"):
            self.take()
            if self.is_char("{"):
                sub = self.raw_group("after '_'")
            elif self.tok.kind in ("letter", "num"):
                tok = self.take()
                if len(tok.value) != 1:
                    self.fail(f"'_{tok.value}' is ambiguous (TeX reads '_{tok.value[0]}'); write '_{{{tok.value}}}'", tok)
                sub = tok.value
            else:
                self.fail(f"expected a subscript after '_', found {self.describe()}")
        name = _canonical(base if sub is None else f"{base}_{{{sub}}}")
        if name in self.names:
            return self.names[name]
        if name == "\\pi":
            return sympy.pi
        if name == "e" and self.is_char("^"):
            return sympy.E
        self.fail(f"unknown symbol '{name}' (not in the names given)", start)

    # -- environments ---------------------------------------------------
    def environment(self):
        begin = self.take()
        env = re.sub(r"\s+", "", self.raw_group("after \\begin"))
        if env == "cases":
            rows = self.rows("cases", 2)
            value = self.piecewise(rows, begin)
        elif env in _MATRICES:
            rows = self.rows(env, None)
            widths = {len(r) for r in rows}
            if len(widths) != 1:
                self.fail(f"the rows of the {env} have different lengths {sorted(widths)}", begin)
            if any(isinstance(c, sympy.MatrixBase) for r in rows for c in r):
                self.fail(f"a matrix inside a {env}", begin)
            value = sympy.Matrix(rows)
        else:
            self.fail(f"unsupported environment '{env}'", begin)
        return value

    def rows(self, env: str, width):
        """The cells of an environment up to ``\\end{env}``: rows by ``\\\\``, cells by ``&``.

        ``width`` is the largest number of cells of a row, or None for any.
        """
        rows = []
        while True:
            cells = [self.cell(env, 0)]
            while self.is_char("&"):
                self.take()
                if width is not None and len(cells) >= width:
                    self.fail(f"more than {width} cells in a row of the {env}")
                cells.append(self.cell(env, len(cells)))
            rows.append(cells)
            if self.tok.kind == "rowsep":
                self.take()
                if self.is_cmd("end"):
                    break  # a trailing \\ before \end
                continue
            break
        end = self.expect_cmd("end", f"or '&' or '\\\\' in the {env}")
        name = re.sub(r"\s+", "", self.raw_group("after \\end"))
        if name != env:
            self.fail(f"'\\begin{{{env}}}' ended by '\\end{{{name}}}'", end)
        return rows

    def cell(self, env: str, index: int):
        if env == "cases" and index == 1:
            return self.condition()
        return self.expression()

    def condition(self):
        """``\\text{for}\\: relation`` or ``\\text{otherwise}``."""
        tok = self.expect_cmd("text", "to open the condition of a case")
        word = self.raw_group("after \\text").strip()
        if word == "otherwise":
            return sympy.true
        if word != "for":
            self.fail(f"unsupported condition text '{word}'", tok)
        return self.disjunction()

    def disjunction(self):
        parts = [self.conjunction()]
        while self.is_cmd("vee", "lor"):
            self.take()
            parts.append(self.conjunction())
        return sympy.Or(*parts) if len(parts) > 1 else parts[0]

    def conjunction(self):
        parts = [self.relation()]
        while self.is_cmd("wedge", "land"):
            self.take()
            parts.append(self.relation())
        return sympy.And(*parts) if len(parts) > 1 else parts[0]

    def relation(self):
        left = self.expression()
        tok = self.tok
        if tok.kind == "char" and tok.value in _RELATIONS:
            rel = _RELATIONS[tok.value]
        elif tok.kind == "cmd" and tok.value in _RELATION_COMMANDS:
            rel = _RELATION_COMMANDS[tok.value]
        else:
            self.fail(f"expected a relation, found {self.describe()}")
        self.take()
        return rel(left, self.expression())

    def piecewise(self, rows, begin):
        pieces = []
        for row in rows:
            if len(row) != 2:
                self.fail("a case needs a value and a condition", begin)
            if isinstance(row[0], sympy.MatrixBase):
                self.fail("a matrix as the value of a case", begin)
            pieces.append((row[0], row[1]))
        return sympy.Piecewise(*pieces)


def parse(latex: str, names: dict):
    """The SymPy expression (or matrix) of a piece of printed math.

    Parameters
    ----------
    latex : str
        Math-mode LaTeX as the equations documents print it (see the module
        Notes for what is understood), e.g. one right-hand side of
        `equations`.
    names : dict of str to sympy.Symbol
        The LaTeX name of every symbol that may occur, e.g. ``"q_{2}"``,
        ``r"\\dot{q}_{1}"``, ``"T_{c+,1}"`` (see `names_for`).

    Returns
    -------
    sympy.Expr or sympy.Matrix
        Decimals are the exact rationals they print (``0.09 -> 9/100``).

    Raises
    ------
    ValueError
        For anything not understood, an unknown symbol name or mismatched
        delimiters, with the position and the text around it.
    """
    return _Parser(latex, names).parse_all()


# --------------------------------------------------------------------------
# the documents
# --------------------------------------------------------------------------
_DISPLAY = re.compile(r"\$\$(.*?)\$\$|\\begin\{align\*\}(.*?)\\end\{align\*\}|(?<!\\)\\\[(.*?)\\\]", re.S)
_ALIGNED = re.compile(r"\A\s*\\begin\{aligned\}(.*)\\end\{aligned\}\s*\Z", re.S)


_ENV = re.compile(r"\\(begin|end)\{[^}]*\}")


def _top_level(text: str, offset: int, document: str):
    """The indices of ``text`` outside braces and environments where a ``\\\\`` or ``&`` stands."""
    depth = 0  # open braces and environments
    i = 0
    while i < len(text):
        m = _ENV.match(text, i)
        if m:
            depth += 1 if m.group(1) == "begin" else -1
            i = m.end()
        elif text.startswith("\\\\", i) or text[i] == "&":
            if depth == 0:
                yield i
            i += 2 if text[i] == "\\" else 1
        elif text[i] == "\\":
            i += 2  # a command or an escaped character: \{ is not a brace
        else:
            depth += {"{": 1, "}": -1}.get(text[i], 0)
            i += 1
        if depth < 0:
            raise ValueError(f"an unbalanced '}}' or '\\end' in a displayed equation at {_where(document, offset + i)}")
    if depth:
        raise ValueError(f"an unclosed '{{' or '\\begin' in a displayed equation at {_where(document, offset + i)}")


def _lines(body: str, offset: int, document: str) -> list[tuple[str, int]]:
    """``body`` split at its top-level ``\\\\`` (with an optional ``[...]``), with the offset of each piece."""
    out = []
    start = 0
    for i in _top_level(body, offset, document):
        if body[i] != "\\" or i < start:
            continue
        out.append((body[start:i], offset + start))
        m = re.compile(r"\\\\(\s*\[[^\]]*\])?").match(body, i)
        start = m.end()
    out.append((body[start:], offset + start))
    return out


def _split_row(line: str, at: int, document: str):
    """``(lhs, rhs)`` of ``lhs &= rhs``, or ``(None, rest)`` for a continuation line ``& rest``."""
    for i in _top_level(line, at, document):
        if line[i] != "&":
            continue
        if i == 0:
            return None, line[1:]
        if line.startswith("&=", i):
            return line[:i], line[i + 2:]
        break
    raise ValueError(f"a line that is neither 'lhs &= rhs' nor a continuation '& ...' at {_where(document, at)}")


def equations(document: str) -> list[tuple[str, str]]:
    """The displayed equations of an equations document, in document order.

    Parameters
    ----------
    document : str
        The text of ``equations.md`` (``$$`` blocks holding an ``aligned``
        environment) or ``equations.tex`` (``align*`` environments).  A row
        is ``lhs &= rhs``; a line starting with ``&`` (``&\\quad ...``)
        continues the row above it.

    Returns
    -------
    list of (str, str)
        ``(lhs, rhs)`` per row: the LaTeX left of ``&=`` and the right-hand
        side with its continuation lines joined by a space (``&`` and the
        spacing that opens a continuation line removed).

    Raises
    ------
    ValueError
        For a continuation line with no row above it, or a line that is
        neither a row nor a continuation, with its position in ``document``.
    """
    document = re.sub(r"<!--.*?-->", lambda m: " " * len(m.group(0)), document, flags=re.S)
    out = []
    for m in _DISPLAY.finditer(document):
        group = next(g for g in (1, 2, 3) if m.group(g) is not None)
        body, offset = m.group(group), m.start(group)
        inner = _ALIGNED.match(body)
        if inner:
            body, offset = inner.group(1), offset + inner.start(1)
        rows: list[list[str]] = []
        for line, at in _lines(body, offset, document):
            skip = len(line) - len(line.lstrip())
            line, at = line.strip(), at + skip
            if not line:
                raise ValueError(f"an empty line in a displayed equation at {_where(document, at)}")
            lhs, rhs = _split_row(line, at, document)
            if lhs is None:
                if not rows:
                    raise ValueError(f"a continuation line with no equation above it at {_where(document, at)}")
                rhs = re.sub(r"\A(\s*\\(quad|qquad|,|;|:)(?![a-zA-Z]))*", "", rhs).strip()
                if not rhs:
                    raise ValueError(f"an empty continuation line at {_where(document, at)}")
                rows[-1].append(rhs)
            else:
                lhs, rhs = lhs.strip(), rhs.strip()
                if not lhs or not rhs:
                    raise ValueError(f"an equation with an empty side at {_where(document, at)}")
                rows.append([lhs, rhs])
        out.extend((row[0], " ".join(row[1:])) for row in rows)
    return out


# --------------------------------------------------------------------------
# the project's notation
# --------------------------------------------------------------------------
# the model's symbol names -> their LaTeX names: the notation table of the documents
_NOTATION = [
    (r"q(\d+)", lambda i: f"q_{{{i}}}"),
    (r"qd(\d+)", lambda i: rf"\dot{{q}}_{{{i}}}"),
    (r"qdd(\d+)", lambda i: rf"\ddot{{q}}_{{{i}}}"),
    (r"tau(\d+)", lambda i: rf"\tau_{{{i}}}"),
    (r"M_(\d+)", lambda i: rf"\bar{{m}}_{{{i}}}"),
    (r"M([XYZ])_(\d+)", lambda ax, i: f"h_{{{i},{ax.lower()}}}"),
    (r"L(XX|YY|ZZ|XY|YZ|XZ)_(\d+)", lambda ax, i: f"L_{{{i},{ax.lower()}}}"),
    (r"IA_(\d+)", lambda i: f"I_{{a,{i}}}"),
    (r"FV_(\d+)", lambda i: f"F_{{v,{i}}}"),
    (r"FCP_(\d+)", lambda i: f"F_{{c+,{i}}}"),
    (r"FCN_(\d+)", lambda i: f"F_{{c-,{i}}}"),
    (r"m(\d+)", lambda i: f"m_{{{i}}}"),
    (r"c(\d+)([xyz])", lambda i, ax: f"c_{{{i},{ax}}}"),
    (r"I(\d+)(xx|yy|zz|xy|yz|xz)", lambda i, ax: f"I_{{{i},{ax}}}"),
    (r"Jm(\d+)", lambda i: f"J_{{m,{i}}}"),
    (r"G(\d+)", lambda i: f"N_{{{i}}}"),
    (r"B(\d+)", lambda i: f"B_{{{i}}}"),
    (r"Tcp(\d+)", lambda i: f"T_{{c+,{i}}}"),
    (r"Tcn(\d+)", lambda i: f"T_{{c-,{i}}}"),
    (r"payload", lambda: "m_{p}"),
    (r"g_([xyz])", lambda ax: f"g_{{{ax}}}"),
]


def _latex_name(symbol_name: str) -> str:
    for pattern, make in _NOTATION:
        m = re.fullmatch(pattern, symbol_name)
        if m:
            return make(*m.groups())
    raise ValueError(f"the symbol '{symbol_name}' has no LaTeX name in the project's notation")


def names_for(model) -> dict:
    """The LaTeX name of every symbol of a model, from the documented notation.

    Written from the notation table of the equations documents (the model's
    symbol names on the left, e.g. ``MX_2 -> h_{2,x}``, ``G1 -> N_{1}``),
    independently of the printer's own table.

    Parameters
    ----------
    model : derive.lagrange.Dynamics
        The derived model.

    Returns
    -------
    dict of str to sympy.Symbol
        LaTeX name -> symbol, for the joint symbols ``q, qd, qdd, tau``, the
        barycentric symbols and the runtime parameters.

    Raises
    ------
    ValueError
        If a symbol has no name in the notation, or two symbols the same name.
    """
    symbols = [*model.q, *model.qd, *model.qdd, *model.tau]
    symbols += [s for b in model.params.barycentric for s in b.symbols()]
    regressor = getattr(model, "regressor", None)  # the dynamic parameters' friction entries, FV_1 ...
    symbols += [d.symbol for d in regressor.parameters if d.symbol not in symbols] if regressor else []
    symbols += list(model.params.symbols)
    out: dict = {}
    for sym in symbols:
        name = _latex_name(sym.name)
        if name in out and out[name] != sym:
            raise ValueError(f"the symbols '{out[name]}' and '{sym}' would both print as '{name}'")
        out[name] = sym
    return out


# --------------------------------------------------------------------------
# comparisons
# --------------------------------------------------------------------------
def _sin_cos_polynomial(expr, q):
    """``expr`` as a polynomial in ``sin q_i`` and ``cos q_i``, every ``sin q_i`` of degree <= 1.

    Sines and cosines of sums and multiples are expanded; the form is unique
    (modulo ``s_i^2 + c_i^2 = 1``), so two expressions are equal as functions
    of ``q`` when the forms of their difference is zero.
    """
    s = [sympy.Dummy(f"s{k}") for k in range(len(q))]
    c = [sympy.Dummy(f"c{k}") for k in range(len(q))]
    swap = {}
    for qi, si, ci in zip(q, s, c):
        swap[sympy.sin(qi)] = si
        swap[sympy.cos(qi)] = ci
    expr = sympy.expand(sympy.expand_trig(sympy.sympify(expr))).xreplace(swap)
    q_set = set(q)
    for f in expr.atoms(sympy.sin, sympy.cos, sympy.tan):
        if f.free_symbols & q_set:
            raise ValueError(f"{f} is not a sine or cosine of one joint coordinate after expansion")
    square = {si: 1 - ci**2 for si, ci in zip(s, c)}
    terms = []
    for term in sympy.Add.make_args(expr):
        factors = []
        for base, k in term.as_powers_dict().items():
            if base in square and k.is_Integer and k >= 2:
                factors.append(base ** (k % 2) * square[base] ** (k // 2))
            else:
                factors.append(base**k)
        terms.append(sympy.Mul(*factors))
    back = {v: k for k, v in swap.items()}
    return sympy.expand(sympy.Add(*terms)).xreplace(back)


def trig_equal(a, b, q) -> bool:
    """Whether ``a == b`` identically, using ``sin^2 q_i + cos^2 q_i = 1`` and the angle-sum formulas.

    Parameters
    ----------
    a, b : sympy.Expr
        Polynomials in sines and cosines of (sums of multiples of) the joint
        coordinates, with any other symbols, ``Abs`` and ``Piecewise`` as
        coefficients.
    q : sequence of sympy.Symbol
        The joint coordinates.

    Returns
    -------
    bool
    """
    return _sin_cos_polynomial(sympy.sympify(a) - sympy.sympify(b), q) == 0


def _coefficients(expr, q) -> dict:
    """Monomial (the symbolic part of a term) -> its numeric coefficient, in the form of `trig_equal` if ``q``."""
    expr = sympy.sympify(expr)
    # the exact value of every float, so that expanding leaves no rounding residue as a spurious term
    expr = expr.xreplace({f: sympy.Rational(f) for f in expr.atoms(sympy.Float)})
    poly = _sin_cos_polynomial(expr, q) if q else sympy.expand(expr)
    out: dict = {}
    for term in sympy.Add.make_args(poly):
        if term == 0:
            continue
        coeff, mono = term.as_independent(*term.free_symbols, as_Add=False)
        out[mono] = out.get(mono, 0) + complex(coeff)
    return out


def close(a, b, q, rel: float, abs_tol: float = 0.0) -> bool:
    """Whether ``a`` and ``b`` have the same terms with coefficients equal to a tolerance.

    Both are expanded, to the form of `trig_equal` if ``q`` is not empty
    (without it sines and cosines are compared as printed); then every monomial (the
    symbolic part of a term) must have coefficients with
    ``|ca - cb| <= rel * max(|ca|, |cb|) + abs_tol``, a monomial missing on
    one side having coefficient 0.  This compares a coefficient printed to a
    given number of digits with its exact value, term by term, so that no
    cancellation at a sample point can hide a wrong term.

    Parameters
    ----------
    a, b : sympy.Expr
        The expressions (see `trig_equal`).
    q : sequence of sympy.Symbol
        The joint coordinates, or empty.
    rel : float
        Relative tolerance of each coefficient.
    abs_tol : float, optional
        Absolute tolerance of each coefficient.

    Returns
    -------
    bool
    """
    ca, cb = _coefficients(a, q), _coefficients(b, q)
    for mono in set(ca) | set(cb):
        x, y = ca.get(mono, 0), cb.get(mono, 0)
        if abs(x - y) > rel * max(abs(x), abs(y)) + abs_tol:
            return False
    return True
