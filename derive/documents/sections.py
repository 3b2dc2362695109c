"""The sections of the equations documents, from the title to the table of runtime parameters.

Title, DH table, kinematics, barycentric parameters, equations of motion,
regressor and base parameters, runtime parameters: `content` builds the
blocks of the symbolic document (every runtime parameter a symbol) or of the
numeric one (the robot file's numbers), in the order `derive.emit_latex`
describes.
"""
from __future__ import annotations

import sympy

from ..lagrange import LAGRANGE_MAX_JOINTS
from .blocks import Contents, Equations, Heading, Para, Table, Text, code, math, prose
from .context import Context, subscript, too_large
from .format import float_latex
from .layout import Terms, chunks_of_terms, equation, expr_chunks
from .numeric import TOO_LONG

__all__ = ["content", "base_name", "REGRESSOR_MAX_JOINTS"]


def _title(ctx: Context):
    robot, n = ctx.robot, ctx.n
    if ctx.is_numeric:
        add_title = Text(prose("Equations of motion of "), code(robot.name), prose(", with the robot file's numbers"))
    else:
        add_title = Text(prose("Equations of motion of "), code(robot.name))
    ctx.add(Heading(0, add_title))
    if robot.description:
        # one paragraph: a line break in the description must not start a heading or a list in Markdown
        ctx.add(Para(Text(prose(" ".join(robot.description.split()).rstrip(".") + "."))))
    if ctx.is_numeric:
        ctx.add(
            Para(
                Text(
                    prose("Every runtime parameter (masses, centres of mass, inertias, motor and friction terms, "
                         "payload, gravity) has the value of the robot file, listed in the last section; numbers "
                         f"are printed to {ctx.terms.digits} significant digits and terms that vanish exactly are "
                         "left out. The same equations in symbols, as functions of the parameters, are in "),
                    code("equations.md"),
                    prose(" ("),
                    code("equations.tex"),
                    prose(")."),
                )
            )
        )
    else:
        ctx.add(
            Para(
                Text(
                    prose("The equations below keep every inertial, motor and friction parameter and gravity as a "
                         "symbol, as the generated functions take them at run time; the same equations with the "
                         "robot file's numbers substituted are in "),
                    code("equations_numeric.md"),
                    prose(" ("),
                    code("equations_numeric.tex"),
                    prose(")."),
                )
            )
        )
    ctx.add(Para(Text(prose(f"The {n} joint torques (forces, for prismatic joints) of the robot satisfy"))))
    ctx.add(Equations([(r"\tau", [r"M(q)\,\ddot{q} + C(q, \dot{q})\,\dot{q} + G(q) + F(\dot{q})"])]))
    standard = robot.convention == "standard"
    if standard:
        conv = (
            r"A_{i} = R_{z}(\theta_{i})\, T_{z}(d_{i})\, T_{x}(a_{i})\, R_{x}(\alpha_{i})",
            "standard (distal) Denavit-Hartenberg convention",
            ("joint ", "i", " moves about the z axis of frame ", "i-1"),
        )
    else:
        conv = (
            r"A_{i} = R_{x}(\alpha_{i-1})\, T_{x}(a_{i-1})\, R_{z}(\theta_{i})\, T_{z}(d_{i})",
            "modified (proximal, Craig) Denavit-Hartenberg convention",
            ("joint ", "i", " moves about the z axis of frame ", "i"),
        )
    gravity = r"g = (g_{x}, g_{y}, g_{z})" if not ctx.is_numeric else "g"
    ctx.add(
        Para(
            Text(
                prose("with "),
                math("q = (" + ", ".join(f"q_{{{i}}}" for i in range(1, n + 1)) + ")" if n <= 3 else rf"q = (q_{{1}}, \dots, q_{{{n}}})"),
                prose(" the joint coordinates, "),
                math(r"M(q)"),
                prose(" the (symmetric) inertia matrix, "),
                math(r"C(q, \dot{q})\,\dot{q}"),
                prose(" the Coriolis and centrifugal terms, "),
                math("G(q)"),
                prose(" the gravity terms and "),
                math(r"F(\dot{q})"),
                prose(" the joint friction. The frames follow the " + conv[1] + ": the transform from frame "),
                math("i-1"),
                prose(" to frame "),
                math("i"),
                prose(" is "),
                math(conv[0]),
                prose(", where " + conv[2][0]),
                math(conv[2][1]),
                prose(conv[2][2]),
                math(conv[2][3]),
                prose("; a revolute joint adds "),
                math("q_{i}"),
                prose(" to "),
                math(r"\theta_{i}"),
                prose(", a prismatic one to "),
                math("d_{i}"),
                prose(". Frame 0 is the base frame; the inertial parameters of link "),
                math("i"),
                prose(" are given in frame "),
                math("i"),
                prose(", gravity "),
                math(gravity),
                prose(" in frame 0. Lengths are in m and angles in rad; the units of the parameters are listed in the table of runtime parameters at the end."),
            )
        )
    )
    ctx.add(Contents())


def _dh(ctx: Context):
    robot, model, terms = ctx.robot, ctx.model, ctx.terms
    n = ctx.n
    standard = robot.convention == "standard"
    ctx.add(Heading(1, Text(prose("Denavit-Hartenberg parameters"))))
    sub = "i" if standard else "i-1"
    headers = [
        Text(math("i")),
        Text(prose("joint")),
        Text(math(f"a_{{{sub}}}"), prose(" (m)")),
        Text(math(rf"\alpha_{{{sub}}}"), prose(" (rad)")),
        Text(math("d_{i}"), prose(" (m)")),
        Text(math(r"\theta_{i}"), prose(" (rad)")),
    ]
    rows = []
    for i, (link, qi) in enumerate(zip(robot.links, model.q), start=1):
        revolute = link.joint == "revolute"
        theta = link.theta + qi if revolute else link.theta
        d = link.d if revolute else link.d + qi
        rows.append(
            [
                Text(math(str(i))),
                Text(prose(link.joint)),
                Text(math(terms.latex(link.a))),
                Text(math(terms.latex(link.alpha))),
                Text(math(terms.latex(d))),
                Text(math(terms.latex(theta))),
            ]
        )
    ctx.add(Table("rlcccc", headers, rows))
    tool = robot.tool
    xyz = ", ".join(terms.latex(v) for v in tool.xyz)
    rpy = ", ".join(terms.latex(v) for v in tool.rpy)
    ctx.add(
        Para(
            Text(
                prose("The tool point is "),
                math(rf"t = ({xyz})"),
                prose(f" m in frame {n}, the tool frame turned by roll, pitch, yaw "),
                math(f"({rpy})"),
                prose(" rad from it (about x, y, z of frame "),
                math(str(n)),
                prose(", applied as "),
                math(r"R_{z}\,R_{y}\,R_{x}"),
                prose(")."),
            )
        )
    )
    ctx.add(Heading(2, Text(prose("Link transforms"))))
    ctx.add(
        Para(
            Text(
                prose("The homogeneous transform from frame "),
                math("i-1"),
                prose(" to frame "),
                math("i"),
                prose(", from the table:"),
            )
        )
    )
    for i, A in enumerate(ctx.numeric.transforms, start=1):
        if A.has(TOO_LONG):
            ctx.add(too_large(f"A_{{{i}}}", None, ctx.robot.name, ("tool_pose",), numeric=True))
        else:
            ctx.add(Equations([(f"A_{{{i}}}", [_matrix(terms, A)])]))


def _matrix(terms: Terms, A) -> str:
    rows = [" & ".join(" ".join(expr_chunks(terms, A[r, c])) for c in range(A.cols)) for r in range(A.rows)]
    return r"\begin{pmatrix} " + r" \\ ".join(rows) + r" \end{pmatrix}"


def _kinematics(ctx: Context):
    num, n = ctx.numeric, ctx.n
    ctx.add(Heading(1, Text(prose("Kinematics"))))
    ctx.add(Heading(2, Text(prose("Tool position"))))
    ctx.add(
        Para(
            Text(
                prose("The tool point "),
                math("t"),
                prose(" in the base frame, "),
                math(rf"A_{{1}} \cdots A_{{{n}}}\, (t, 1)^{{T}}"),
                prose(":"),
            )
        )
    )
    for axis, value in zip("xyz", num.tool_position):
        ctx.entry(axis, value, functions=("tool_pose",))
    ctx.add(Heading(2, Text(prose("Jacobian"))))
    ctx.add(
        Para(
            Text(
                prose("The geometric Jacobian "),
                math("J"),
                prose(f" (6 by {n}) of the tool point, in the base frame: rows 1 to 3 give its linear velocity "),
                math(r"\dot{x} = J_{1:3}\, \dot{q}"),
                prose(", rows 4 to 6 the angular velocity of the tool frame. The entries not listed are 0."),
            )
        )
    )
    J = num.jacobian
    for r in range(J.rows):
        for c in range(J.cols):
            if J[r, c] != 0:
                ctx.entry(f"J_{{{subscript(max(6, n), r + 1, c + 1)}}}", J[r, c], functions=("jacobian",))


def _barycentric(ctx: Context):
    params, terms, n = ctx.params, ctx.terms, ctx.n
    tool = ctx.robot.tool
    ctx.add(Heading(1, Text(prose("Barycentric parameters"))))
    ctx.add(
        Para(
            Text(
                prose("The dynamics are linear in the barycentric parameters of each link "),
                math("i"),
                prose(": the mass "),
                math(r"\bar{m}_{i}"),
                prose(", the first moment of mass "),
                math(r"h_{i} = (h_{i,x}, h_{i,y}, h_{i,z})"),
                prose(" and the inertia tensor "),
                math(r"L_{i}"),
                prose(" about the origin of frame "),
                math("i"),
                prose(" (elements "),
                math(r"L_{i,xx}, L_{i,yy}, L_{i,zz}, L_{i,xy}, L_{i,yz}, L_{i,xz}"),
                prose("), all in frame "),
                math("i"),
                prose(", and the armature "),
                math(r"I_{a,i}"),
                prose(" (the motor inertia reflected through the gear). From the runtime parameters (mass "),
                math("m_{i}"),
                prose(", centre of mass "),
                math(r"c_{i} = (c_{i,x}, c_{i,y}, c_{i,z})"),
                prose(", inertia tensor "),
                math("I_{i}"),
                prose(" about the centre of mass with elements "),
                math(r"I_{i,xx}, \dots, I_{i,xz}"),
                prose(" (tensor elements: "),
                math(r"I_{i,xy} = -\int x y \, dm"),
                prose("), motor inertia "),
                math("J_{m,i}"),
                prose(" and gear ratio "),
                math("N_{i}"),
                prose(") they are, by the parallel-axis theorem,"),
            )
        )
    )
    ctx.add(
        Equations(
            [
                (r"\bar{m}_{i}", ["m_{i}"]),
                (r"h_{i}", [r"m_{i}\, c_{i}"]),
                (r"L_{i}", [r"I_{i} + m_{i} \bigl(c_{i}^{T} c_{i}\, \mathbf{1} - c_{i}\, c_{i}^{T}\bigr)"]),
                (r"I_{a,i}", [r"J_{m,i}\, N_{i}^{2}"]),
            ]
        )
    )
    ctx.add(
        Para(
            Text(
                prose("The payload, a point mass "),
                math("m_{p}"),
                prose(" at the tool point "),
                math("t"),
                prose(", is added to the last link: "),
                math(rf"\bar{{m}}_{{{n}}} \mathrel{{+}}= m_{{p}}"),
                prose(", "),
                math(rf"h_{{{n}}} \mathrel{{+}}= m_{{p}}\, t"),
                prose(", "),
                math(rf"L_{{{n}}} \mathrel{{+}}= m_{{p}} \bigl(t^{{T}} t\, \mathbf{{1}} - t\, t^{{T}}\bigr)"),
                prose(". Link by link:"),
            )
        )
    )
    values = params.barycentric_values(tool.xyz)
    per_link = len(params.barycentric[0].symbols()) if params.barycentric else 0
    for i in range(n):
        rows = []
        for sym, value in values[i * per_link : (i + 1) * per_link]:
            rows.append(equation(terms.latex(sym), chunks_of_terms(terms.sum(value)) or ["0"]))
        ctx.add(Equations(rows))


def _dynamics(ctx: Context):
    model, num, n = ctx.model, ctx.numeric, ctx.n
    params = ctx.params
    ctx.add(Heading(1, Text(prose("Equations of motion"))))
    if ctx.is_numeric:
        intro = Text(
            prose("Each entry is a sum of trigonometric terms of the joint angles, each with its number, in the "
                 "shortest form found. The joint torques are"),
        )
    else:
        intro = Text(
            prose("Every entry of "),
            math("M"),
            prose(", "),
            math("C"),
            prose(" and "),
            math("G"),
            prose(" is linear in the barycentric parameters"
                 + (" and is printed grouped by them, each coefficient in the shortest trigonometric form found."
                    if model.M is not None else ".")
                 + " The joint torques are"),
        )
    ctx.add(Para(intro))
    tau_rows = []
    for i in range(1, n + 1):
        parts = [f"M_{{{subscript(n, i, j)}}}\\, \\ddot{{q}}_{{{j}}}" for j in range(1, n + 1)]
        if n <= 4:
            parts += [f"C_{{{subscript(n, i, j)}}}\\, \\dot{{q}}_{{{j}}}" for j in range(1, n + 1)]
        else:
            parts.append(rf"\bigl(C\,\dot{{q}}\bigr)_{{{i}}}")
        parts += [f"G_{{{i}}}", f"F_{{{i}}}"]
        tau_rows.append(equation(f"\\tau_{{{i}}}", chunks_of_terms([(False, part) for part in parts])))
    ctx.add(Equations(tau_rows))
    ctx.add(Para(Text(prose("with "), math(r"M_{kj} = M_{jk}"), prose("."))))

    symbolic_closed = not ctx.is_numeric and model.M is not None
    if not ctx.is_numeric and model.M is None:
        ctx.add(
            Para(
                Text(
                    prose("The closed form in symbols is built for arms of up to "
                         f"{LAGRANGE_MAX_JOINTS} joints whose twists are multiples of a right angle and whose "
                         "inertia matrix is short enough to read; it is not built for this arm. The entries "
                         "with the robot file's numbers are in "),
                    code("equations_numeric.md"),
                    prose(". The generated functions compute "),
                    math("M"),
                    prose(" by the composite-rigid-body algorithm, "),
                    math("C"),
                    prose(" in Christoffel form as half the velocity Jacobian of the Newton-Euler velocity terms, "
                         "and "),
                    math("G"),
                    prose(" and the joint torques by the recursive Newton-Euler algorithm, each as straight-line "
                         "code over the barycentric parameters; manifest.json gives the size of each."),
                )
            )
        )
    else:
        M = model.M if symbolic_closed else num.M
        C = model.C if symbolic_closed else num.C
        G = model.G if symbolic_closed else num.G
        outer = ctx.bary if symbolic_closed else ()
        ctx.add(Heading(2, Text(prose("Inertia matrix"))))
        ctx.add(Para(Text(prose("The upper triangle; "), math("M"), prose(" is symmetric."))))
        for j in range(n):
            for k in range(j, n):
                ctx.entry(f"M_{{{subscript(n, j + 1, k + 1)}}}", M[j, k], outer=outer, functions=("mass_matrix",))

        ctx.add(Heading(2, Text(prose("Coriolis and centrifugal terms"))))
        ctx.add(
            Para(
                Text(
                    math("C"),
                    prose(" is formed from the Christoffel symbols of "),
                    math("M"),
                    prose(", so that "),
                    math(r"\dot{M} - 2C"),
                    prose(" is skew-symmetric:"),
                )
            )
        )
        ctx.add(
            Equations(
                [
                    (r"C_{kj}", [r"\sum_{i=1}^{%d} c_{ijk}\, \dot{q}_{i}" % n]),
                    (
                        r"c_{ijk}",
                        [
                            r"\frac{1}{2} \left(\frac{\partial M_{kj}}{\partial q_{i}} + \frac{\partial M_{ki}}{\partial q_{j}}"
                            r" - \frac{\partial M_{ij}}{\partial q_{k}}\right)"
                        ],
                    ),
                ]
            )
        )
        if C is not None:
            ctx.add(Para(Text(prose("The entries of "), math("C"), prose(", every one:"))))
            for k in range(n):
                for j in range(n):
                    ctx.entry(f"C_{{{subscript(n, k + 1, j + 1)}}}", C[k, j], outer=outer, inner=model.qd,
                              functions=("coriolis_matrix",))
        else:
            ctx.add(Para(Text(prose(f"For {n} joints the {n * n} entries of "), math("C"),
                                prose(" are not printed; the entries of the vector "), math(r"C(q, \dot{q})\,\dot{q}"),
                                prose(" are"))))
            for i in range(n):
                ctx.entry(rf"\bigl(C\,\dot{{q}}\bigr)_{{{i + 1}}}", num.Cqd[i], inner=model.qd,
                          functions=("coriolis_matrix", "nonlinear_effects"))

        ctx.add(Heading(2, Text(prose("Gravity"))))
        for i in range(n):
            ctx.entry(f"G_{{{i + 1}}}", G[i], outer=outer, inner=params.gravity if symbolic_closed else (),
                      functions=("gravity",))

    ctx.add(Heading(2, Text(prose("Friction"))))
    ctx.add(
        Para(
            Text(
                prose("Viscous and Coulomb friction, given motor side and reflected through the gear ratio "),
                math("N_{i}"),
                prose(" ("),
                math(r"T_{c+,i}"),
                prose(" acts for "),
                math(r"\dot{q}_{i} > 0"),
                prose(", "),
                math(r"T_{c-,i}"),
                prose(" for "),
                math(r"\dot{q}_{i} < 0"),
                prose("):"),
            )
        )
    )
    F = num.friction if ctx.is_numeric else model.friction
    for i in range(n):
        ctx.add(Equations([equation(f"F_{{{i + 1}}}", chunks_of_terms(ctx.terms.sum(F[i])) or ["0"])]))


def _parameters(ctx: Context):
    params, terms = ctx.params, ctx.terms
    ctx.add(Heading(1, Text(prose("Runtime parameters"))))
    if ctx.is_numeric:
        lead = prose(f"The values substituted above: the defaults of the robot file, in the order of the parameter "
                    f"vector p of the generated functions ({len(params.parameters)} entries):")
    else:
        lead = prose(f"The entries of the parameter vector p of the generated functions, in order "
                    f"({len(params.parameters)} entries), with the defaults of the robot file:")
    ctx.add(Para(Text(lead)))
    headers = [Text(prose("name")), Text(prose("symbol")), Text(prose("unit")), Text(prose("default")), Text(prose("description"))]
    rows = []
    for prm in params.parameters:
        rows.append(
            [
                Text(code(prm.name)),
                Text(math(terms.latex(prm.symbol))),
                Text(("u", prm.unit)),
                Text(math(float_latex(prm.default))),
                Text(prose(prm.description)),
            ]
        )
    ctx.add(Table(r"lllrp{0.45\textwidth}", headers, rows))


#: The regressor's entries are printed for arms with the closed form and at most this many joints.
REGRESSOR_MAX_JOINTS = 3


def base_name(ctx: Context, base, r: int) -> str:
    """The LaTeX name of base parameter r: its kept parameter's, with a superscript R if regrouped."""
    symbol = ctx.model.regressor.parameters[base.columns[r]].symbol
    return ctx.terms.latex(symbol) + ("^{R}" if base.names[r].endswith("R") else "")


def _regressor(ctx: Context, base):
    model, terms, n = ctx.model, ctx.terms, ctx.n
    reg = model.regressor
    ctx.add(Heading(1, Text(prose("Regressor and base parameters"))))
    ctx.add(Para(Text(
        prose("Every term of the dynamics is linear in the "), math(f"{len(reg.parameters)}"),
        prose(" dynamic parameters "), math(r"\pi"), prose(", so that "),
        math(r"\tau = Y(q, \dot{q}, \ddot{q})\, \pi"),
        prose(" exactly (generated as "), code(f"{ctx.robot.name}_regressor"), prose("; the Slotine–Li form "),
        math(r"Y_{sl}(q, \dot{q}, \dot{q}_{r}, \ddot{q}_{r})\, \pi = M \ddot{q}_{r} + C \dot{q}_{r} + G + F"),
        prose(" as "), code(f"{ctx.robot.name}_regressor_sl"), prose("). The entries of "), math(r"\pi"),
        prose(", in order (the payload is part of the last link's):"))))
    headers = [Text(prose("index")), Text(prose("name")), Text(prose("symbol")), Text(prose("unit")),
               Text(prose("meaning"))]
    rows = [[Text(math(str(k + 1))), Text(code(d.name)), Text(math(terms.latex(d.symbol))), Text(("u", d.unit)),
             Text(prose(d.description))] for k, d in enumerate(reg.parameters)]
    ctx.add(Table(r"rllll", headers, rows))
    if model.M is not None and n <= REGRESSOR_MAX_JOINTS and not ctx.is_numeric:
        ctx.add(Heading(2, Text(prose("The regressor"))))
        ctx.add(Para(Text(
            prose("The entries of "), math("Y"), prose(" that are not zero, "), math("Y_{i,k}"),
            prose(" the coefficient of the k-th entry of "), math(r"\pi"), prose(" in "), math(r"\tau_{i}"),
            prose("; the friction columns of joint i are "), math(r"\dot{q}_{i}"), prose(", "),
            math(r"[\dot{q}_{i} > 0]"), prose(" and "), math(r"[\dot{q}_{i} < 0]"), prose(" in row i:"))))
        symbols = [d.symbol for d in reg.parameters]
        for i in range(n):
            tau = sympy.expand(sympy.Add(*[model.M[i, j] * model.qdd[j] + model.C[i, j] * model.qd[j]
                                           for j in range(n)]) + model.G[i])
            for k, sym in enumerate(symbols):
                if k % 14 < 11:
                    coefficient = tau.coeff(sym)
                    if coefficient != 0:
                        ctx.entry(f"Y_{{{i + 1},{k + 1}}}", coefficient, functions=("regressor",))
    if base is None:
        return
    ctx.add(Heading(2, Text(prose("Base parameters"))))
    regrouped = [r for r, name in enumerate(base.names) if name.endswith("R")]
    ctx.add(Para(Text(
        prose(f"The torques determine {len(base.names)} combinations of "), math(r"\pi"),
        prose(", the base parameters "), math(r"\pi_{b} = K \pi"),
        prose(" with "), math(r"\tau = Y_{b}\, \pi_{b}"), prose(" ("), code(f"{ctx.robot.name}_regressor_base"),
        prose(f"; Gautier's method: the numerical rank of Y stacked over {base.states} random states, relative "
             f"tolerance {base.rank_tolerance:g}, the columns kept link by link in Khalil's order, inertia before "
             f"first moments, mass, armature and friction). {len(regrouped)} of them are regrouped, marked R:"))))
    symbols = [d.symbol for d in model.regressor.parameters]
    for r in regrouped:
        ordered = [base.K[r][base.columns[r]] * symbols[base.columns[r]]]
        ordered += [c * sym for k, (c, sym) in enumerate(zip(base.K[r], symbols)) if c != 0 and k != base.columns[r]]
        chunks = chunks_of_terms([terms.term(t) for t in ordered])
        ctx.add(Equations([equation(base_name(ctx, base, r), chunks)]))
    plain = [r for r in range(len(base.names)) if r not in regrouped]
    if plain:
        pieces = [prose("The others are dynamic parameters as they are: ")]
        for k, r in enumerate(plain):
            pieces += ([prose(", ")] if k else []) + [math(base_name(ctx, base, r))]
        pieces.append(prose(". A dynamic parameter in none of them does not act on the torques."))
        ctx.add(Para(Text(*pieces)))


def content(model, numeric, digits: int | None = None, base=None) -> list:
    """The blocks of the symbolic document (``digits`` None) or of the numeric one.

    Parameters
    ----------
    model : derive.lagrange.Dynamics
        The derived model.
    numeric : derive.documents.numeric.NumericModel
        The same model with the robot file's numbers.
    digits : int, optional
        Significant digits of the numeric document's numbers; None for the symbolic document.
    base : derive.regressor.BaseParameters, optional
        The base parameters, whose regrouping the regressor section prints.
    """
    ctx = Context(model, numeric, digits)
    _title(ctx)
    _dh(ctx)
    _kinematics(ctx)
    if not ctx.is_numeric:
        _barycentric(ctx)
    _dynamics(ctx)
    _regressor(ctx, base)
    _parameters(ctx)
    return ctx.blocks
