"""The reader of the printed equations (tests/references/latex_math.py): hand-made cases, the printer's output, the documents.

The reader is the reference the document tests use, so it is held to
hand-written expectations first; then random expressions built from the
project's symbols go through the project's printer (`derive.documents`) and
must come back equal.  The committed documents are read back in
tests/derive/documents/test_read_back.py.
"""
from __future__ import annotations

import random
import types

import pytest
import sympy

from derive.description import load_robot, parse_robot
from derive.documents import layout
from derive.documents.blocks import Equations
from derive.documents.render_md import render_md
from derive.documents.render_tex import render_tex
from derive.lagrange import derive_dynamics, joint_symbols, reduce_trig
from derive.parameters import parameter_set
from references.latex_math import close, equations, names_for, parse, trig_equal
from references import MODIFIED_RPR, ROBOTS



@pytest.fixture(scope="module")
def rrr():
    return derive_dynamics(load_robot(ROBOTS / "rrr.toml"))


@pytest.fixture(scope="module")
def names(rrr):
    return names_for(rrr)


# --------------------------------------------------------------------------
# the notation
# --------------------------------------------------------------------------
def test_names_follow_the_documented_notation(rrr, names):
    """The names of the brief's examples are the model's symbols, found by structure here."""
    p = rrr.params
    link = p.links
    expected = {
        "q_{2}": rrr.q[1],
        r"\dot{q}_{1}": rrr.qd[0],
        r"\ddot{q}_{1}": rrr.qdd[0],
        r"\tau_{3}": rrr.tau[2],
        r"\bar{m}_{2}": p.barycentric[1].mass,
        "h_{2,x}": p.barycentric[1].first[0],
        "L_{3,xy}": p.barycentric[2].inertia[3],
        "L_{1,yz}": p.barycentric[0].inertia[4],
        "I_{a,1}": p.barycentric[0].armature,
        "m_{3}": link[2].m,
        "c_{1,y}": link[0].c[1],
        "I_{2,xz}": link[1].inertia[5],
        "J_{m,2}": link[1].Jm,
        "N_{1}": link[0].G,
        "B_{1}": link[0].B,
        "T_{c+,1}": link[0].Tcp,
        "T_{c-,3}": link[2].Tcn,
        "m_{p}": p.payload,
        "g_{z}": p.gravity[2],
    }
    for latex, sym in expected.items():
        assert names[latex] == sym, latex
        assert parse(latex, names) == sym, latex


def test_names_cover_every_symbol_once(rrr, names):
    friction = [d.symbol for d in rrr.regressor.parameters if d.name.startswith("F")]
    symbols = [*rrr.q, *rrr.qd, *rrr.qdd, *rrr.tau, *(s for b in rrr.params.barycentric for s in b.symbols()),
               *friction, *rrr.params.symbols]
    assert sorted(names.values(), key=sympy.default_sort_key) == sorted(symbols, key=sympy.default_sort_key)
    assert len(names) == 12 + 3 * 11 + 3 * 3 + 3 * 15 + 4


def test_names_of_a_modified_dh_arm_with_a_prismatic_joint():
    robot = parse_robot(MODIFIED_RPR)
    q, qd, qdd, tau = joint_symbols(robot.n)
    model = types.SimpleNamespace(q=q, qd=qd, qdd=qdd, tau=tau, params=parameter_set(robot))
    names = names_for(model)
    assert names["q_{2}"] == q[1]
    assert parse(r"\dot{q}_{2} N_{2}^{2} B_{2} + h_{3,z}", names) == (
        qd[1] * model.params.links[1].G ** 2 * model.params.links[1].B + model.params.barycentric[2].first[2])


def test_names_for_rejects_a_symbol_outside_the_notation():
    q, qd, qdd, tau = joint_symbols(1)
    robot = parse_robot(MODIFIED_RPR)
    model = types.SimpleNamespace(q=(sympy.Symbol("zeta"),), qd=qd, qdd=qdd, tau=tau, params=parameter_set(robot))
    with pytest.raises(ValueError, match="'zeta' has no LaTeX name"):
        names_for(model)


# --------------------------------------------------------------------------
# hand-made cases
# --------------------------------------------------------------------------
R = sympy.Rational

NUMBERS = [
    ("0", 0),
    ("12", 12),
    ("0.09", R(9, 100)),
    ("-1.2345", R(-12345, 10000)),
    (r"\frac{3}{4}", R(3, 4)),
    (r"- \frac{1}{3}", R(-1, 3)),
    (r"1.2345 \times 10^{-5}", R(12345, 10**9)),
    (r"1.5 \cdot 10^{-7}", R(15, 10**8)),
    (r"10^{-5}", R(1, 10**5)),
    (r"2.5 \times 10^{3}", 2500),
    (r"\pi", sympy.pi),
    (r"\frac{\pi}{2}", sympy.pi / 2),
    (r"- \frac{\pi}{2}", -sympy.pi / 2),
    (r"\frac{2 \pi}{3}", 2 * sympy.pi / 3),
    (r"\sqrt{3}", sympy.sqrt(3)),
    (r"\frac{\sqrt{3}}{2}", sympy.sqrt(3) / 2),
    (r"\sqrt[3]{2}", sympy.root(2, 3)),
    ("2^{3}", 8),
    ("2^3", 8),
]


@pytest.mark.parametrize("latex, value", NUMBERS, ids=[n for n, _ in NUMBERS])
def test_numbers(latex, value, names):
    got = parse(latex, names)
    assert got == value and got.is_number


def test_forms_of_the_printer(rrr, names):
    q1, q2, q3 = rrr.q
    qd1 = rrr.qd[0]
    N1, Tcp1, Tcn1 = rrr.params.links[0].G, rrr.params.links[0].Tcp, rrr.params.links[0].Tcn
    m2 = rrr.params.barycentric[1].mass
    sin, cos = sympy.sin, sympy.cos
    cases = {
        r"\sin {q_{2}}": sin(q2),
        r"\sin{\left(q_{2} + q_{3} \right)}": sin(q2 + q3),
        r"\cos^{2} {q_{2}}": cos(q2) ** 2,
        r"\sin^{2}{\left(2 q_{2} \right)}": sin(2 * q2) ** 2,
        r"\sin{\left(2 q_{2} + 2 q_{3} \right)}": sin(2 * q2 + 2 * q3),
        r"\sin {2 q_{2}}": sin(2 * q2),
        r"\cos{\left(q_{1} + \frac{\pi}{6} \right)}": cos(q1 + sympy.pi / 6),
        r"\tan {q_{1}}": sympy.tan(q1),
        r"\operatorname{sign}\dot{q}_{1}": sympy.sign(qd1),
        r"\operatorname{sign}{\left(\dot{q}_{1} \right)}": sympy.sign(qd1),
        r"\left|{N_{1}}\right|": sympy.Abs(N1),
        r"|N_{1}| q_{1}": sympy.Abs(N1) * q1,
        # a function's argument ends with its group: what follows is the next factor
        r"\cos^{2} {q_{2}} \sin {q_{3}} q_{1}": cos(q2) ** 2 * sin(q3) * q1,
        r"\operatorname{sign}\dot{q}_{1} q_{2}": sympy.sign(qd1) * q2,
        # signs, products and powers
        r"- q_{1} + q_{2} - q_{3}": -q1 + q2 - q3,
        r"q_{1} - q_{2} - q_{3}": q1 - q2 - q3,
        r"2 q_{1}^{2}": 2 * q1**2,
        r"2 q_{1}^2 q_{2}": 2 * q1**2 * q2,
        r"\dot{q}_{1}^{2} \bar{m}_{2}": qd1**2 * m2,
        r"q_{1} \cdot q_{2} \times q_{3}": q1 * q2 * q3,
        r"q_{1}\, q_{2} \; q_{3} \quad + \qquad q_{1}": q1 * q2 * q3 + q1,
        r"\frac{q_{1}}{3} + \frac{1}{q_{2}^{2}}": q1 / 3 + 1 / q2**2,
        r"q_{1}^{\frac{3}{2}}": q1 ** R(3, 2),
        r"e^{q_{1}}": sympy.exp(q1),
        # groups of every kind
        r"q_{1} \left(q_{2} + q_{3}\right)^{2}": q1 * (q2 + q3) ** 2,
        r"\bar{m}_{2} \Bigl(- \cos^{2} {q_{2}} + 1\Bigr)": m2 * (1 - cos(q2) ** 2),
        r"\bigl(q_{1} - q_{2}\bigr) (q_{1} + q_{2}) [q_{3}] {q_{3}}": (q1 - q2) * (q1 + q2) * q3**2,
        r"\left[q_{1} + 1\right] \biggl(q_{2}\biggr)": (q1 + 1) * q2,
        # the Coulomb friction
        (r"\left|{N_{1}}\right| \begin{cases} T_{c+,1} & \text{for}\: \dot{q}_{1} > 0 \\T_{c-,1} & "
         r"\text{for}\: \dot{q}_{1} < 0 \\0 & \text{otherwise} \end{cases}"):
            sympy.Abs(N1) * sympy.Piecewise((Tcp1, qd1 > 0), (Tcn1, qd1 < 0), (0, True)),
        r"\begin{cases} q_{1} & \text{for}\: q_{1} \geq 0 \wedge q_{2} \leq 1 \\ - q_{1} & \text{otherwise} \end{cases}":
            sympy.Piecewise((q1, sympy.And(q1 >= 0, q2 <= 1)), (-q1, True)),
    }
    for latex, value in cases.items():
        got = parse(latex, names)
        assert got == value or sympy.expand(got - value) == 0, latex


def test_matrices(rrr, names):
    q1, q2 = rrr.q[:2]
    A = sympy.Matrix([[sympy.cos(q1), 0, sympy.sin(q1)], [sympy.sin(q1), 0, -sympy.cos(q1)], [0, 1, R(21, 100)]])
    printed = r"\begin{pmatrix} \cos {q_{1}} & 0 & \sin {q_{1}} \\ \sin {q_{1}} & 0 & - \cos {q_{1}} \\ 0 & 1 & 0.21 \end{pmatrix}"
    assert parse(printed, names) == A
    assert parse(r"\left[\begin{matrix}q_{1} & 2\\\sin {q_{2}} & 0\end{matrix}\right]", names) == sympy.Matrix(
        [[q1, 2], [sympy.sin(q2), 0]])
    assert parse(r"2 \begin{bmatrix} q_{1} \\ q_{2} \end{bmatrix}", names) == sympy.Matrix([2 * q1, 2 * q2])
    # the printer's own matrix form
    assert parse(layout.Terms(rrr).latex(A), names) == A


# --------------------------------------------------------------------------
# error paths: each says what and where
# --------------------------------------------------------------------------
ERRORS = [
    ("q_{1} + x_{9}", r"unknown symbol 'x_\{9\}'.*position 8"),
    (r"\dot{x}_{1}", r"unknown symbol '\\dot\{x\}_\{1\}'.*position 0"),
    ("e", r"unknown symbol 'e'"),
    ("", r"empty math"),
    ("q_{1} +", r"expected a term, found the end of the text.*position 7"),
    (r"\left(q_{1}", r"expected '\\right\)' to close the '\\left\(' at position 0"),
    (r"\left(q_{1} \right]", r"'\\left\(' closed by '\\right' with '\]'"),
    (r"\Bigl(q_{1}\bigr)", r"expected '\\Bigr\)'.*found '\\bigr'"),
    ("(q_{1}", r"expected '\)' to close the '\(' at position 0"),
    ("q_{1})", r"unexpected '\)'.*position 5"),
    ("{q_{1}", r"expected '\}' to close the group"),
    (r"\left< q_{1} \right>", r"unsupported delimiter '<' after '\\left'"),
    (r"\exp{q_{1}}", r"unsupported command '\\exp'"),
    (r"\sum_{j=1}^{3} q_{j}", r"unsupported command '\\sum'.*position 0"),
    (r"\operatorname{atan2}{\left(q_{1},q_{2} \right)}", r"unsupported operator '\\operatorname\{atan2\}'"),
    ("2 3", r"a number after a factor.*position 2"),
    ("q_{1} 2", r"a number after a factor.*position 6"),
    ("q_{1}^23", r"'\^23' is ambiguous"),
    ("q_12", r"'_12' is ambiguous"),
    ("q_{1}^{2}^{3}", r"a double superscript"),
    (r"\left(q_{1}\right)_{2}", r"a subscript on something that is not a symbol"),
    ("q_{1} @ q_{2}", r"unexpected character '@'.*position 6"),
    ("q_{1} \\", r"a lone backslash"),
    (r"q_{1} \{", r"unsupported control symbol '\\\{'"),
    (r"\sin + q_{1}", r"expected the argument of '\\sin'"),
    (r"\sin q_{1}^{2}", r"unbraced function argument with a power is ambiguous"),
    (r"\frac{1}", r"expected '\{' as the denominator of \\frac"),
    (r"\begin{array} 1 \end{array}", r"unsupported environment 'array'"),
    (r"\begin{pmatrix} 1 & 2 \\ 3 \end{pmatrix}", r"rows of the pmatrix have different lengths \[1, 2\]"),
    (r"\begin{pmatrix} 1 \end{bmatrix}", r"'\\begin\{pmatrix\}' ended by '\\end\{bmatrix\}'"),
    (r"\begin{pmatrix} 1 \\ 2 \end{pmatrix} + 1", r"cannot add these terms"),
    (r"\begin{cases} q_{1} & \text{when}\: q_{1} > 0 \end{cases}", r"unsupported condition text 'when'"),
    (r"\begin{cases} q_{1} & \text{for}\: q_{1} \end{cases}", r"expected a relation, found '\\end'"),
    (r"\begin{cases} q_{1} & \text{otherwise} & 1 \end{cases}", r"more than 2 cells in a row of the cases"),
    (r"\begin{cases} q_{1} \end{cases}", r"a case needs a value and a condition"),
]


@pytest.mark.parametrize("latex, message", ERRORS, ids=[e for e, _ in ERRORS])
def test_errors_name_what_and_where(latex, message, names):
    with pytest.raises(ValueError, match=message) as info:
        parse(latex, names)
    assert "position" in str(info.value)


DOCUMENT_ERRORS = [
    ("$$\n&\\quad q_{1}\n$$", r"a continuation line with no equation above it at position 3"),
    ("$$\nM_{11} = q_{1}\n$$", r"neither 'lhs &= rhs' nor a continuation"),
    ("$$\nM_{11} &= \n$$", r"an equation with an empty side"),
    ("$$\nM_{11} &= q_{1} \\\\\n&\\quad\n$$", r"an empty continuation line"),
    ("$$\nM_{11} &= {q_{1} \\\\ q_{2}\n$$", r"an unclosed '\{'"),
    ("$$\nM_{11} &= q_{1}} + 1\n$$", r"an unbalanced '\}'"),
    ("$$\nM_{11} &= q_{1} \\\\\n\\\\\nM_{12} &= 1\n$$", r"an empty line in a displayed equation"),
]


@pytest.mark.parametrize("document, message", DOCUMENT_ERRORS, ids=[m for _, m in DOCUMENT_ERRORS])
def test_document_errors_name_what_and_where(document, message):
    with pytest.raises(ValueError, match=message) as info:
        equations(document)
    assert "position" in str(info.value)


def test_equations_of_both_syntaxes():
    md = "\n".join([
        "Text with $x$ inline.", "", "$$", r"\begin{aligned}",
        r"M_{11} &= a \\", r"&\quad + b \Bigl(c \\", r"&\quad + d\Bigr) \\[0.5ex]",
        r"F_{1} &= \begin{cases} 1 & \text{for}\: x > 0 \\0 & \text{otherwise} \end{cases}",
        r"\end{aligned}", "$$", "", "$$", r"\begin{aligned}", r"G_{1} &= 0", r"\end{aligned}", "$$", "",
    ])
    expected = [
        ("M_{11}", r"a + b \Bigl(c + d\Bigr)"),
        ("F_{1}", r"\begin{cases} 1 & \text{for}\: x > 0 \\0 & \text{otherwise} \end{cases}"),
        ("G_{1}", "0"),
    ]
    assert equations(md) == expected
    tex = md.replace("$$\n\\begin{aligned}", "\\begin{align*}").replace("\\end{aligned}\n$$", "\\end{align*}")
    assert equations("% a comment\n" + tex) == expected


# --------------------------------------------------------------------------
# the printer's output, from random expressions
# --------------------------------------------------------------------------
def _pool(model):
    p = model.params
    bary = [s for b in p.barycentric for s in b.symbols()]
    return {
        "q": list(model.q),
        "other": [*model.qd, *model.qdd, *bary, *p.symbols],
        "bary": bary,
    }


def _number(rng, floats: bool):
    sign = rng.choice((1, -1))
    kind = rng.randrange(5 if floats else 4)
    if kind == 0:
        return sign * sympy.Integer(rng.choice((1, 2, 3, 4, 7, 12, 250)))
    if kind == 1:  # a terminating decimal, as the DH values are
        return sign * R(rng.randint(1, 9999), 10 ** rng.randint(1, 5))
    if kind == 2:  # one that does not terminate: printed as a fraction
        return sign * R(rng.choice((1, 2, 5, 7, 11)), rng.choice((3, 7, 9, 11, 12)))
    if kind == 3:
        return sign * R(rng.randint(1, 99), 2 ** rng.randint(1, 7))
    # a coefficient of five significant digits, of any magnitude
    return sympy.Float(f"{sign * rng.uniform(1, 10):.5g}e{rng.randint(-7, 4)}")


def _angle(rng, q):
    chosen = rng.sample(q, rng.randint(1, len(q)))
    angle = sympy.Add(*[rng.choice((1, 1, 2, -1, 3)) * qi for qi in chosen])
    if rng.random() < 0.15:
        angle += rng.choice((sympy.pi / 6, -sympy.pi / 3, sympy.pi / 4))
    return angle


def _factor(rng, pool, floats):
    kind = rng.random()
    if kind < 0.45:
        f = rng.choice(pool["other"] + pool["q"])
    elif kind < 0.85:
        f = rng.choice((sympy.sin, sympy.cos))(_angle(rng, pool["q"]))
    elif kind < 0.93:
        f = rng.choice(pool["other"]) + _number(rng, floats) * rng.choice(pool["other"])
    elif kind < 0.97:
        f = sympy.Abs(rng.choice(pool["other"]))
    else:
        x = rng.choice(pool["q"])
        f = sympy.Piecewise((rng.choice(pool["other"]), x > 0), (_number(rng, False), True))
    if rng.random() < 0.25 and not isinstance(f, sympy.Piecewise):
        f = f ** rng.choice((2, 2, 3))
    return f


def _expression(rng, pool, floats):
    while True:
        terms = []
        for _ in range(rng.randint(1, 6)):
            factors = [_factor(rng, pool, floats) for _ in range(rng.randint(0, 3))]
            terms.append(_number(rng, floats) * sympy.Mul(*factors))
        expr = sympy.Add(*terms)
        if expr != 0:
            return expr


def _same(parsed, expr, q) -> bool:
    if expr.atoms(sympy.Float):
        # the printer writes the shortest decimal that rounds to the float (or SymPy's 15 digits)
        return close(parsed, expr, (), rel=1e-13)  # the functions print as they are: no trigonometric form
    return sympy.expand(parsed - expr) == 0


def _through_a_document(lhs, lines):
    """The rows of the Markdown and the LaTeX document holding one printed equation, read back."""
    blocks = [Equations([(lhs, lines)])]
    return equations(render_md(blocks, ["banner"])), equations(render_tex(blocks, ["banner"], "equations"))


def test_printed_expressions_read_back(rrr, names):
    """``Terms.latex`` of random expressions, read back, is the expression."""
    rng = random.Random(11)
    terms = layout.Terms(rrr)
    pool = _pool(rrr)
    for k in range(250):
        expr = _expression(rng, pool, floats=k % 3 == 0)
        printed = terms.latex(expr)
        assert _same(parse(printed, names), expr, rrr.q), printed


def test_printed_lines_read_back(rrr, names):
    """The term-by-term, line-broken form of the documents (`Terms.sum`, `_break_lines`), read back."""
    rng = random.Random(12)
    terms = layout.Terms(rrr)
    pool = _pool(rrr)
    broken = 0
    for k in range(150):
        expr = _expression(rng, pool, floats=k % 3 == 0)
        for _ in range(rng.randint(0, 4)):  # longer sums, so that lines break
            expr += _expression(rng, pool, floats=k % 3 == 0)
        lines = layout._break_lines(layout.chunks_of_terms(terms.sum(expr)), layout.LINE_WIDTH - 10)
        broken += len(lines) > 1
        md, tex = _through_a_document("G_{1}", lines)
        assert md == tex and len(md) == 1 and md[0][0] == "G_{1}"
        assert _same(parse(md[0][1], names), expr, rrr.q), lines
    assert broken > 50, "too few expressions long enough to break"


@pytest.mark.slow
def test_grouped_entries_read_back(rrr, names):
    """Entries grouped by barycentric parameter (`grouped_chunks`, `_group_chunks`), reduced or not, read back."""
    rng = random.Random(13)
    terms = layout.Terms(rrr)
    pool = _pool(rrr)
    bary, q, qd, g = pool["bary"], list(rrr.q), list(rrr.qd), list(rrr.params.gravity)
    sin, cos = sympy.sin, sympy.cos
    for k in range(40):
        # linear in the barycentric parameters, as M, C qd and G are: coefficients polynomial in sin/cos of q
        inner = rng.choice(([], qd, g))
        expr = 0
        for sym in rng.sample(bary, rng.randint(1, 4)) + [1]:
            coeff = 0
            for _ in range(rng.randint(1, 4)):
                mono = _number(rng, False) * rng.choice((sin, cos))(_angle(rng, q))
                mono *= rng.choice((1, sin(rng.choice(q)), cos(rng.choice(q)) ** 2))
                if inner:
                    mono *= rng.choice(inner) * (rng.choice(inner) if inner is qd else 1)
                coeff += mono
            expr += sym * coeff
        reduce = inner is qd and k % 2 == 0  # as C qd is printed
        simplify = (lambda c: reduce_trig(c, q)) if reduce else (lambda c: c)
        chunks = layout.grouped_chunks(terms, expr, bary, inner, simplify)
        md, tex = _through_a_document("M_{11}", layout.equation("M_{11}", chunks)[1])
        assert md == tex
        parsed = parse(md[0][1], names)
        assert trig_equal(parsed, expr, q), md[0][1]
        assert not trig_equal(parsed, expr + sin(q[0]) * bary[0] / 1000, q)  # the comparison can fail


def test_comparisons_tell_terms_apart(rrr):
    q1, q2 = rrr.q[:2]
    sin, cos = sympy.sin, sympy.cos
    assert trig_equal(sin(q1 + q2), sin(q1) * cos(q2) + cos(q1) * sin(q2), rrr.q)
    assert trig_equal(1 - cos(q2) ** 2, sin(q2) ** 2, rrr.q)
    assert trig_equal(sin(2 * q1), 2 * sin(q1) * cos(q1), rrr.q)
    assert not trig_equal(sin(q1), cos(q1), rrr.q)
    assert close(1.00004 * sin(q1) + 2 * q2, sin(q1) + 2 * q2, rrr.q, rel=5e-5)
    assert not close(1.0001 * sin(q1) + 2 * q2, sin(q1) + 2 * q2, rrr.q, rel=5e-5)
    assert not close(sin(q1) + 1e-9 * q2, sin(q1), rrr.q, rel=5e-5)
    assert close(sin(q1) + 1e-9 * q2, sin(q1), rrr.q, rel=5e-5, abs_tol=1e-8)
