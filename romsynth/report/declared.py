"""Sections "the problem as declared" and "what was derived" (typesetting only)."""

from __future__ import annotations

import sympy as sp

from romsynth.certificate.subrecords import DisturbanceRecord, MatrixRecord, PolynomialRecord
from romsynth.report.doc import Block, Code, Details, Equation, Heading, Preformatted, Table, para
from romsynth.report.fmt import num
from romsynth.report.inputs import ReportInputs
from romsynth.report.mathtext import call, equation, matrix_from_exact, mi, to_mathml, to_plain

__all__ = ["declared_section", "derived_section"]

PARTIAL_PI = (
    "<mfrac><mrow><mo>&#x2202;</mo><mi>&#x3C0;</mi></mrow>"
    "<mrow><mo>&#x2202;</mo><mi>x</mi></mrow></mfrac>"
)
PI, PSI, KAPPA = "\u03c0", "\u03c8", "\u03ba"


def _names(symbols) -> Code:
    return Code("(" + ", ".join(str(s) for s in symbols) + ")")


def _column(symbols) -> sp.ImmutableMatrix:
    return sp.ImmutableMatrix(list(symbols))


# ------------------------------------------------------------------------------ declared
def _parameters(problem) -> list[Block]:
    if not problem.parameters:
        return [para("No parameters.")]
    rows = tuple((name, to_plain(value)) for name, value in problem.parameters)
    return [Table(("parameter", "exact value"), rows, frozenset({0, 1}))]


def _fom(problem) -> list[Block]:
    fom = problem.fom
    return [
        Heading(3, "Full-order model (FOM)"),
        para(
            "State x = ",
            _names(fom.states),
            f" (N = {len(fom.states)}), input u = ",
            _names(fom.inputs),
            f" (M = {len(fom.inputs)}); eq. (full-order-dyn):",
        ),
        equation(call("x", dot=True), "xdot = F(x, u)", fom.dynamics),
    ]


def _rom(problem) -> list[Block]:
    rom = problem.rom
    return [
        Heading(3, "Projections and the idealized ROM"),
        para(
            "ROM state y = ",
            _names(rom.states),
            ", ROM input v = ",
            _names(rom.inputs),
            "; the ROM is ydot = f(y) + g(y) v.",
        ),
        equation(call(PI, "x"), "pi(x)", rom.state_projection),
        equation(call(PSI, "x"), "psi(x)", rom.control_projection),
        equation(call("f", "y"), "f(y)", rom.drift),
        equation(call("g", "y"), "g(y)", rom.actuation),
    ]


def _safety(problem) -> list[Block]:
    s = problem.safety
    blocks: list[Block] = [Heading(3, "Safety")]
    for c in s.constraints:
        blocks.append(para("Constraint ", Code(c.name), ": h >= 0 with"))
        blocks.append(equation(call(f"h_{c.name}", "y"), f"h_{c.name}(y)", c.h))
    if s.combination.method != "single":
        blocks.append(
            para(
                f"Combined by {s.combination.method} with sharpness k = ",
                Code(to_plain(s.combination.sharpness)),
                ": h = -(1/k) log(sum_i exp(-k h_i)) <= min_i h_i.",
            )
        )
    blocks.append(equation(call(f"{KAPPA}_d", "y"), "kappa_d(y)", s.desired))
    tau = "" if s.filter.tau is None else f", tau = {to_plain(s.filter.tau)}"
    sigma = "omitted" if s.sigma is None else to_plain(s.sigma)
    blocks.append(
        para(
            f"Filter {s.filter.kind}{tau}; eq. (issf-rom) gains alpha = {to_plain(s.alpha)}, "
            f"epsilon = {to_plain(s.epsilon)}, sigma = {sigma}."
        )
    )
    return blocks


def _interface(inputs: ReportInputs, problem) -> list[Block]:
    i = problem.interface
    blocks: list[Block] = [Heading(3, "Interface (tracking controller)")]
    ff = _names(i.feedforward) if i.feedforward else Code("none")
    blocks.append(
        para(
            "Reference r = ",
            _names(i.reference),
            " (r = kappa(pi(x))), feed-forward ",
            ff,
            " (r_ff = J_kappa(y) (f(y) + g(y) psi(x))).",
        )
    )
    if i.control is not None:
        args = ("x", "r", "r_ff") if i.feedforward else ("x", "r")
        blocks.append(equation(call("k", *args), f"k({', '.join(args)})", i.control))
    elif i.black_box:
        blocks.append(para("A black box (numbers only): ", i.description or "no description"))
    else:
        blocks += _synthesized(inputs)
    return blocks


def _synthesized(inputs: ReportInputs) -> list[Block]:
    record = inputs.certificate.interface
    blocks: list[Block] = [para(f"Synthesized by romsynth ({record.method}):")]
    control = record.control or []
    if control:
        text = "\n".join(f"u[{j}] = {e}" for j, e in enumerate(control))
        blocks.append(Preformatted(text))
    for name, rows in (record.gains or {}).items():
        blocks.append(para(f"gain {name} = ", Code(str(rows))))
    blocks += [para(n, kind="note") for n in record.notes or []]
    return blocks


def _start_and_domain(problem) -> list[Block]:
    start, spec = problem.start, problem.certificate
    if start.point is not None:
        text = "x0 = (" + ", ".join(to_plain(v) for v in start.point) + ")"
    else:
        text = "x0 in " + " x ".join(f"[{to_plain(a)}, {to_plain(b)}]" for a, b in start.box)
    ws = spec.workspace
    rows = tuple(
        (str(s), to_plain(lo), to_plain(hi))
        for s, lo, hi in zip(ws.symbols, ws.lower, ws.upper, strict=True)
    )
    blocks: list[Block] = [
        Heading(3, "Start, route and domain"),
        para("Start: ", Code(text), "."),
        para(
            f"Route {spec.route}, mu = {'auto' if spec.mu is None else to_plain(spec.mu)}; "
            "the workspace box Y:"
        ),
        Table(("ROM state", "lower", "upper"), rows, frozenset({0})),
    ]
    if spec.options:
        opts = ", ".join(f"{k} = {v}" for k, v in spec.options)
        blocks.append(para("Route options: ", Code(opts), "."))
    return blocks


def declared_section(inputs: ReportInputs) -> list[Block]:
    """The problem file as declared: FOM, pi, psi, f, g, h, kappa_d, interface, start, Y."""
    blocks: list[Block] = [Heading(2, "The problem as declared", "declared")]
    view = inputs.problem
    if view.problem is None:
        return blocks + [para(view.refusal or "the problem is not available", kind="warning")]
    p = view.problem
    blocks.append(
        para(
            "Problem ",
            Code(p.name),
            ": ",
            p.description or "(no description)",
            " Read from ",
            Code(view.path),
            ", whose SHA-256 equals the certificate's problem_sha256. Parameters "
            "are substituted by their exact values below.",
        )
    )
    blocks += _parameters(p) + _fom(p) + _rom(p) + _safety(p) + _interface(inputs, p)
    blocks += _start_and_domain(p)
    blocks.append(
        Details(f"The problem file as read ({view.path})", (Preformatted(view.text, "yaml"),))
    )
    return blocks


# ------------------------------------------------------------------------------ derived
def _discrepancy(model) -> list[Block]:
    p, d = model.problem, model.discrepancy
    rom = p.rom
    on_y = dict(zip(rom.states, rom.state_projection, strict=True))
    ideal = rom.drift.subs(on_y) + rom.actuation.subs(on_y) * rom.control_projection
    blocks: list[Block] = [
        Heading(3, "The discrepancy d (eq. true-reduced-order-model)"),
        equation(PARTIAL_PI, "dpi/dx", model.projection_jacobian),
        equation(
            f"<mrow>{PARTIAL_PI}{call('F', 'x', 'u')}</mrow>",
            "(dpi/dx) F(x, u)",
            model.projected_dynamics,
        ),
        equation(
            f"<mrow>{call('f', PI + '(x)')}<mo>+</mo>"
            f"{call('g', PI + '(x)')}{call(PSI, 'x')}</mrow>",
            "f(pi(x)) + g(pi(x)) psi(x)",
            sp.ImmutableMatrix(ideal),
        ),
        equation(call("d", "x", "u"), "d(x, u) = (dpi/dx) F - f - g psi (simplified)", d.open_loop),
        para(f"Verdict ({d.verdict.label}): {d.verdict.reason}."),
    ]
    if d.verdict.exact:
        blocks.append(
            para(
                "Proof: the two lines above are the same expressions, so their difference "
                "simplifies to zero identically (exact symbolic arithmetic): the ROM is exact and "
                "delta = 0 is proved; sigma may be omitted."
            )
        )
    elif d.verdict.witness:
        point = ", ".join(f"{k} = {v:.6g}" for k, v in d.verdict.witness)
        blocks.append(para("Witness of d != 0: ", Code(point), "."))
    if d.closed_loop is not None and not d.verdict.exact:
        blocks.append(equation(call("d", "x"), "d(x) = d(x, k(x, r, r_ff))", d.closed_loop))
    return blocks


def _lie(model) -> list[Block]:
    blocks: list[Block] = [Heading(3, "Lie derivatives (eq. h-dot)")]
    items = list(model.constraints)
    if len(items) > 1:
        items.append(model.barrier)
    for lie in items:
        name = "h" if lie is model.barrier and len(model.constraints) > 1 else f"h_{lie.name}"
        blocks.append(para("For ", Code(name), ":"))
        if name == "h":
            blocks.append(equation(call("h", "y"), "h(y)", lie.h))
            blocks.append(
                para(
                    "The combination undercuts the minimum by at most ",
                    Code(to_plain(model.undercut)),
                    ".",
                )
            )
        blocks.append(
            equation(f"<mrow><mo>&#x2207;</mo>{mi(name)}</mrow>", f"grad {name}", lie.gradient)
        )
        blocks.append(equation(f"<mrow>{mi('L_f')}{mi(name)}</mrow>", f"L_f {name}", lie.drift))
        blocks.append(equation(f"<mrow>{mi('L_g')}{mi(name)}</mrow>", f"L_g {name}", lie.actuation))
    s = model.problem.safety
    sigma = "" if s.sigma is None else " + (1/sigma) ||grad h||^2"
    blocks.append(
        para(
            "The ISSf condition (eq. issf-rom) on the filter kappa reads a . kappa > b with ",
            Code(f"a = L_g h, b = -L_f h - alpha h + (1/eps) ||L_g h||^2{sigma}"),
            f" (alpha = {to_plain(s.alpha)}, eps = {to_plain(s.epsilon)}"
            + ("" if s.sigma is None else f", sigma = {to_plain(s.sigma)}")
            + ").",
        )
    )
    return blocks


def _matrix_equation(name: str, record: MatrixRecord) -> list[Block]:
    exact, rows = record.exact, record.rows
    if exact and max(len(v) for row in exact for v in row) <= 12:
        return [equation(mi(name), name, matrix_from_exact(exact))]
    blocks: list[Block] = []
    if rows:
        m = sp.ImmutableMatrix([[sp.Float(v, 17) for v in row] for row in rows])
        body = f"<mrow>{mi(name)}<mo>&#x2248;</mo>{to_mathml(m)}</mrow>"
        text = "[" + ", ".join("[" + ", ".join(num(v) for v in row) + "]" for row in rows) + "]"
        blocks.append(Equation(body, f"{name} ~= {text}"))
    if exact:
        text = "\n".join("[" + ", ".join(row) + "]" for row in exact)
        blocks.append(Details(f"{name}: exact rationals used by the checks", (Preformatted(text),)))
    return blocks


def _bound_text(bound: object) -> str:
    """A declared coordinate bound, or the plain word when none was declared."""
    return "none declared" if bound is None else str(bound)


def _error_dynamics(inputs: ReportInputs) -> list[Block]:
    cert = inputs.certificate
    blocks: list[Block] = [Heading(3, "Error coordinates and the error dynamics")]
    if cert.error_coordinates:
        rows = tuple((c.name, c.expr, _bound_text(c.bound)) for c in cert.error_coordinates)
        blocks.append(para("z = T(x, r, r_ff), each with its declared bound |z_i| <= bound:"))
        blocks.append(Table(("z_i", "T_i(x, r, r_ff)", "bound"), rows, frozenset({0, 1})))
    else:
        blocks.append(para("The certificate records no error coordinates."))
    polynomial = cert.matrices.V
    present = {name: getattr(cert.matrices, name) for name in ("A", "E", "C", "P")}
    if any(record is not None for record in present.values()) or polynomial is not None:
        route = {
            "local": "zdot = A z + E w + phi (phi sector-bounded on D) and psi(x) - r = C z",
            "sos": "zdot = A z + phi(z) + E w (polynomial) and psi(x) - r = C z",
        }.get(cert.route, "zdot = A z + E w and psi(x) - r = C z exactly")
        shape = (
            "V(z) is the polynomial below, with V >= z' P z (P = P_low)"
            if polynomial
            else "V = z' P z"
        )
        blocks.append(para(f"{route}; {shape}:"))
        for name, record in present.items():
            if record is not None:
                blocks += _matrix_equation(name, record)
    if polynomial:
        blocks += _polynomial_V(polynomial, [c.name for c in cert.error_coordinates])
    blocks += _disturbance(cert.disturbance)
    return blocks


def _polynomial_V(record: PolynomialRecord, names: list[str]) -> list[Block]:
    """The SOS route's V(z) as text (monomials in the coordinate names, exact coefficients)."""
    terms = []
    pairs = zip(record.monomials, record.exact, strict=False)
    for mono, coefficient in pairs:
        factors = [n if e == 1 else f"{n}^{e}" for n, e in zip(names, mono, strict=False) if e]
        terms.append(f"({coefficient}) " + " ".join(factors))
    text = " + ".join(terms) or "0"
    return [
        para(f"V(z) has {len(terms)} terms (exact coefficients):"),
        Preformatted(text),
    ]


def _disturbance(dist: DisturbanceRecord | None) -> list[Block]:
    if dist is None:
        return []
    meaning = {
        "jkd": "w = rdot - r_ff = J_kappa d (the feed-forward cancels the ideal part of rdot)",
        "rdot": "w = rdot (no feed-forward)",
        "rdot_and_rff": "w = (rdot, r_ff)",
    }.get(dist.kind, dist.kind)
    comps = ", ".join(str(c) for c in dist.components)
    vanish = (
        "w = 0 identically (d = 0 is proved and r_ff is fed forward), so iota = 0"
        if dist.vanishes
        else "w does not vanish identically"
    )
    return [para(f"Disturbance: {meaning}; components ", Code(f"({comps})"), f"; {vanish}.")]


def derived_section(inputs: ReportInputs) -> list[Block]:
    """d and its proof, the Lie derivatives, the error coordinates and A, E, C, P."""
    blocks: list[Block] = [Heading(2, "What was derived", "derived")]
    model = inputs.problem.model
    if model is None:
        blocks.append(
            para(
                "The problem file is not typeset (see the verdict): d and the Lie "
                "derivatives are not shown; the certificate's records follow.",
                kind="warning",
            )
        )
    else:
        blocks += _discrepancy(model) + _lie(model)
    return blocks + _error_dynamics(inputs)
