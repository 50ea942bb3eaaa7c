"""The paper's run-time functions, one definition each, assembled in one branch-aware DAG.

Every function is built from the problem's sympy expressions (translated object by object
by :func:`romsynth.filters.rom._to_casadi`, never through strings) and from the filter's own
guarded casadi graph ``RomFilter.function`` (the graph the simulation runs), read into
:class:`romsynth.emit.graph.Builder`, so the code printed from it is the filter that was
analysed:

============  ===========================================================================
``h``         h(y), the barrier (the log-sum-exp combination, shifted by min_i h_i)
``kappa``     kappa(y) = kappa_d(y) + phi(u) a(y)^T, the safe ROM command (+inf where the
              filter is undefined: a = 0 and b >= 0)
``jacobian``  J_kappa(y), by forward-mode AD of the guarded DAG (``Builder.derivative``)
``command``   r = kappa(pi(x)) and r_ff = J_kappa(y) (f(y) + g(y) psi(x)) at y = pi(x)
``interface`` u = k(x, r, r_ff), the declared (or synthesized) tracking controller
``V``         V(x) = z'Pz, z = T(x, r, r_ff) (the certificate's P and coordinates)
``B``         B(x) = h(pi(x)) - V(x)/mu
``step``      what the robot calls each tick: u = k(x, kappa(pi(x)), r_ff) and a status
============  ===========================================================================
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from fractions import Fraction

import casadi as ca
import sympy as sp

from romsynth.certificate.digest import certificate_digest
from romsynth.certificate.records import Certificate
from romsynth.core.errors import EXIT_BAD_INPUT, ExpressionError, RomsynthError
from romsynth.emit.graph import Builder, GraphError, Program
from romsynth.filters.rom import RomFilter, _matrix_to_casadi
from romsynth.spec.problem import Problem

__all__ = [
    "EmitError",
    "EmitInputError",
    "FunctionSpec",
    "CertificateData",
    "certificate_data",
    "interface_control",
    "build_functions",
]


class EmitError(RomsynthError):
    """Code emission failed (an operation without a printer, an internal error): exit 3."""


class EmitInputError(EmitError, ValueError):
    """The certificate does not belong to the problem or does not parse: exit 2."""

    exit_code = EXIT_BAD_INPUT


@dataclass(frozen=True)
class FunctionSpec:
    """One emitted function: its key, argument, outputs and C/Python conventions.

    Attributes
    ----------
    key
        ``h``, ``kappa``, ``jacobian``, ``command``, ``interface``, ``V``, ``B`` or ``step``.
    summary
        One line saying what it computes.
    argument
        ``y`` (ROM state) or ``x`` (FOM state).
    n_in
        Length of the argument.
    outputs
        ``(array name, length)`` of each output array, in order; a scalar function has one
        output of length 1 and returns it.
    scalar
        Returns a double (``h``, ``V``, ``B``) instead of writing an array.
    status
        ``step``: the last output element is the ok flag, returned as an int status.
    rows
        For ``jacobian``: the output is ``rows x (n_out / rows)``, row-major.
    """

    key: str
    summary: str
    argument: str
    n_in: int
    outputs: tuple[tuple[str, int], ...]
    scalar: bool = False
    status: bool = False
    rows: int = 0

    @property
    def n_out(self) -> int:
        """Flattened output length (step: u then the ok flag)."""
        return sum(k for _, k in self.outputs) + (1 if self.status else 0)


@dataclass(frozen=True)
class CertificateData:
    """What the emitted V and B need from a certificate, exact (``digest``: the
    certificate's :func:`romsynth.certificate.digest.certificate_digest`)."""

    digest: str
    problem_sha256: str
    status: str
    P: tuple[tuple[Fraction, ...], ...] | None
    coordinates: tuple[tuple[str, sp.Expr], ...]
    mu: Fraction | None
    constants: dict[str, float]
    V_terms: tuple[tuple[tuple[int, ...], Fraction], ...] | None = None  # SOS route: V(z)

    @property
    def has_V(self) -> bool:
        return (
            self.P is not None and bool(self.coordinates) and len(self.P) == len(self.coordinates)
        )


def _fraction(text: object, what: str) -> Fraction:
    try:
        return Fraction(str(text))
    except (ValueError, ZeroDivisionError):
        raise EmitInputError(f"certificate: {what} is not an exact rational: {text!r}") from None


def _names(problem: Problem) -> dict[str, sp.Symbol]:
    names = {s.name: s for s in problem.fom.states}
    names.update({s.name: s for s in problem.interface.reference})
    names.update({s.name: s for s in problem.interface.feedforward or ()})
    return names


def certificate_data(
    problem: Problem, cert: Certificate, digest: str | None = None
) -> CertificateData:
    """Read P, T, mu from a certificate (the safe expression parser; no ``sympify``).

    ``digest`` is the certificate's digest when the caller has the file's JSON (``romsynth
    emit``); by default it is computed from ``cert.to_json()``, the bytes certify writes.

    Raises
    ------
    EmitInputError
        When the certificate was made for another problem file or does not parse.
    """
    from romsynth.spec.expressions import parse_expression

    if cert.problem_sha256 != problem.source.sha256:
        raise EmitInputError(
            "the certificate belongs to another problem file (problem_sha256 "
            f"{cert.problem_sha256[:16]}... != {problem.source.sha256[:16]}...)"
        )
    P = None
    rows = cert.matrices.P.exact if cert.matrices.P is not None else None
    if rows:
        P = tuple(tuple(_fraction(v, "P") for v in row) for row in rows)
    names = _names(problem)
    coords = []
    for entry in cert.error_coordinates:
        try:
            expr = parse_expression(str(entry.expr), names)
        except ExpressionError as exc:
            raise EmitInputError(f"certificate: error coordinate does not parse: {exc}") from None
        if not isinstance(expr, sp.Expr):
            raise EmitInputError("certificate: an error coordinate is not a scalar")
        coords.append((entry.name, expr))
    q = cert.constant("mu")
    mu = None
    if q is not None:
        mu = (
            _fraction(q.exact, "mu")
            if q.exact
            else (Fraction(q.value) if q.value is not None else None)
        )
    constants = {c.name: c.value for c in cert.constants if c.value is not None}
    if digest is None:
        digest = certificate_digest(json.loads(cert.to_json()))
    return CertificateData(
        digest, cert.problem_sha256, cert.status, P, tuple(coords), mu, constants,
        _V_terms(cert, len(coords)),
    )  # fmt: skip


def _V_terms(cert: Certificate, p: int):
    """The SOS route's polynomial V: (exponents, exact coefficient) per term, or None."""
    record = cert.matrices.V
    if record is None:
        return None
    monomials, coefficients = record.monomials, record.exact
    if len(monomials) != len(coefficients) or any(
        len(m) != p or any(not isinstance(e, int) or e < 0 or e > 64 for e in m) for m in monomials
    ):
        raise EmitInputError("certificate: V's monomials do not fit the error coordinates")
    return tuple(
        (tuple(m), _fraction(c, "V")) for m, c in zip(monomials, coefficients, strict=True)
    )


def interface_control(problem: Problem, cert: Certificate | None) -> sp.ImmutableMatrix | None:
    """k(x, r, r_ff): declared, synthesized (the certificate's, else synthesized now) or None."""
    itf = problem.interface
    if itf.control is not None:
        return itf.control
    if itf.synthesis is None:
        return None  # black box: the user's own code
    texts = cert.interface.control if cert is not None else None
    if isinstance(texts, list) and len(texts) == len(problem.fom.inputs):
        from romsynth.spec.expressions import parse_expression

        try:
            return sp.ImmutableMatrix([parse_expression(str(t), _names(problem)) for t in texts])
        except ExpressionError as exc:
            raise EmitInputError(f"certificate: the interface does not parse: {exc}") from None
    from romsynth.interface.synthesis import synthesize_interface

    return synthesize_interface(problem).control  # a problem as declared: synthesized once here


def _sx_function(name: str, inputs: list[ca.SX], outputs: list[ca.SX]) -> ca.Function:
    """A casadi SX function with dense column outputs (row-major for matrices)."""
    cols = [ca.densify(ca.vertcat(*_elements(o))) if o.numel() else ca.SX(0, 1) for o in outputs]
    return ca.Function(name, inputs, cols, {"live_variables": False})


def _elements(m: ca.SX) -> list[ca.SX]:
    """Row-major scalar elements of an SX matrix."""
    m = ca.densify(m)
    return [m[i, j] for i in range(m.shape[0]) for j in range(m.shape[1])]


class _Assembly:
    """The DAG of every emitted function, built once and shared (one definition each)."""

    def __init__(self, problem: Problem, rom_filter: RomFilter) -> None:
        self.problem = problem
        self.n, self.m = rom_filter.n, rom_filter.m
        self.N = len(problem.fom.states)
        ysx = ca.SX.sym("y", self.n)
        self.h_fun = _sx_function("h", [ysx], [rom_filter.aux_function(ysx)[0]])
        self.kappa_fun = _sx_function("kappa", [ysx], [rom_filter.function(ysx)])
        xsx = ca.SX.sym("x", self.N)
        xs = {s: xsx[i] for i, s in enumerate(problem.fom.states)}
        rom = problem.rom
        self.proj_fun = _sx_function(
            "proj",
            [xsx],
            [
                _matrix_to_casadi(rom.state_projection, xs, {}),
                _matrix_to_casadi(rom.control_projection, xs, {}),
            ],
        )
        ys = {s: ysx[i] for i, s in enumerate(rom.states)}
        self.fg_fun = _sx_function(
            "fg",
            [ysx],
            [_matrix_to_casadi(rom.drift, ys, {}), _matrix_to_casadi(rom.actuation, ys, {})],
        )
        self.b = Builder()

    def y_level(self, y: list[int]) -> tuple[int, list[int], list[list[int]]]:
        """h, kappa and J_kappa (rows) at ROM nodes ``y`` (J by forward AD through y)."""
        b = self.b
        (h,) = b.from_casadi(self.h_fun, [y])
        (kappa,) = b.from_casadi(self.kappa_fun, [y])
        cols = [b.derivative(kappa, yj) for yj in y]
        J = [[cols[j][i] for j in range(self.n)] for i in range(self.m)]
        return h[0], kappa, J

    def x_level(self, x: list[int]) -> dict[str, object]:
        """y = pi(x), r = kappa(y), r_ff = J (f + g psi) and h(y) at FOM nodes ``x``."""
        b = self.b
        y, psi = b.from_casadi(self.proj_fun, [x])
        h, r, J = self.y_level(y)
        f, g = b.from_casadi(self.fg_fun, [y])
        ydot = [f[i] for i in range(self.n)]
        for i in range(self.n):
            for k in range(self.m):
                ydot[i] = b.op("add", ydot[i], b.op("mul", g[i * self.m + k], psi[k]))
        r_ff = []
        for i in range(self.m):
            acc = b.op("mul", J[i][0], ydot[0])
            for j in range(1, self.n):
                acc = b.op("add", acc, b.op("mul", J[i][j], ydot[j]))
            r_ff.append(acc)
        return {"y": y, "h": h, "r": r, "r_ff": r_ff}

    def with_references(self, exprs: sp.MatrixBase, x: list[int], xl: dict) -> list[int]:
        """Nodes of expressions in (x, r, r_ff) with r, r_ff from :meth:`x_level`."""
        p = self.problem
        xsx = ca.SX.sym("x", self.N)
        rsx = ca.SX.sym("r", self.m)
        fsx = ca.SX.sym("rff", self.m)
        sub = {s: xsx[i] for i, s in enumerate(p.fom.states)}
        sub.update({s: rsx[i] for i, s in enumerate(p.interface.reference)})
        sub.update({s: fsx[i] for i, s in enumerate(p.interface.feedforward or ())})
        fun = _sx_function("k", [xsx, rsx, fsx], [_matrix_to_casadi(exprs, sub, {})])
        (out,) = self.b.from_casadi(fun, [x, xl["r"], xl["r_ff"]])
        return out


def _finite_flag(b: Builder, values: list[int]) -> int:
    """1 when every value is finite (|v| < inf; NaN compares false), else 0."""
    inf = b.const(float("inf"))
    flags = [b.op("lt", b.op("fabs", v), inf) for v in values]
    ok = flags[0]
    for f in flags[1:]:
        ok = b.op("and", ok, f)
    return ok


def build_functions(
    problem: Problem,
    rom_filter: RomFilter,
    control: sp.ImmutableMatrix | None,
    cert: CertificateData | None,
) -> list[tuple[FunctionSpec, Program]]:
    """Every emitted function with its scheduled program (module docstring)."""
    try:
        return _build(problem, rom_filter, control, cert)
    except GraphError as exc:
        raise EmitError(f"cannot emit the code: {exc}") from None


def _spec(key: str, summary: str, arg: str, n_in: int, outputs, **kw) -> FunctionSpec:
    return FunctionSpec(key, summary, arg, n_in, tuple(outputs), **kw)


def _polynomial(b: Builder, z: list[int], terms) -> int:
    """sum_k c_k prod_i z_i^(e_ki) by repeated products (coefficients as nearest doubles)."""
    V = None
    for exponents, coefficient in terms:
        term = b.const(float(coefficient))
        for zi, e in zip(z, exponents, strict=True):
            for _ in range(e):
                term = b.op("mul", term, zi)
        V = term if V is None else b.op("add", V, term)
    return b.const(0.0) if V is None else V


def _quadratic_form(b: Builder, z: list[int], P) -> int:
    """z' P z with P's entries as the nearest doubles (zero entries skipped)."""
    V = None
    for i, zi in enumerate(z):
        for j, zj in enumerate(z):
            pij = float(P[i][j])
            if pij != 0.0:
                term = b.op("mul", b.const(pij), b.op("mul", zi, zj))
                V = term if V is None else b.op("add", V, term)
    return b.const(0.0) if V is None else V


def _build(problem, rom_filter, control, cert) -> list[tuple[FunctionSpec, Program]]:
    asm = _Assembly(problem, rom_filter)
    b = asm.b
    n, m, N, M = asm.n, asm.m, asm.N, len(problem.fom.inputs)
    y = b.inputs(n)
    h, kappa, J = asm.y_level(y)
    x = b.inputs(N)
    xl = asm.x_level(x)
    out: list[tuple[FunctionSpec, Program]] = []

    def add(spec: FunctionSpec, nodes: list[int]) -> None:
        if len(nodes) != spec.n_out:
            raise EmitError(f"internal: {spec.key} has {len(nodes)} outputs, not {spec.n_out}")
        out.append((spec, b.program(nodes, spec.n_in)))

    add(_spec("h", "the barrier h(y) (combined constraints)", "y", n, [("h", 1)], scalar=True),
        [h])  # fmt: skip
    add(_spec("kappa", "the safe ROM command kappa(y), +inf where undefined", "y", n,
              [("kappa", m)]), kappa)  # fmt: skip
    add(_spec("jacobian", "J_kappa(y), row-major m x n", "y", n, [("jac", m * n)], rows=m),
        [v for row in J for v in row])  # fmt: skip
    add(_spec("command", "r = kappa(pi(x)) and r_ff = J_kappa (f + g psi(x))", "x", N,
              [("r", m), ("r_ff", m)]), xl["r"] + xl["r_ff"])  # fmt: skip
    if control is not None:
        u = asm.with_references(sp.ImmutableMatrix(control), x, xl)
        add(_spec("interface", "the interface u = k(x) with r, r_ff computed", "x", N,
                  [("u", M)]), u)  # fmt: skip
        add(_spec("step", "one control tick: u = k(x); status 0 ok, 1 filter undefined", "x",
                  N, [("u_out", M)], status=True), u + [_finite_flag(b, xl["r"])])  # fmt: skip
    if cert is not None and cert.has_V:
        z = asm.with_references(sp.ImmutableMatrix([e for _, e in cert.coordinates]), x, xl)
        if cert.V_terms is None:
            V, what = _quadratic_form(b, z, cert.P), "V(x) = z'Pz, z = T(x, r, r_ff)"
        else:
            V, what = _polynomial(b, z, cert.V_terms), "V(x) = V(z), z = T(x, r, r_ff) (SOS)"
        add(_spec("V", what, "x", N, [("V", 1)], scalar=True), [V])
        if cert.mu is not None:
            B = b.op("sub", xl["h"], b.op("div", V, b.const(float(cert.mu))))
            add(_spec("B", "B(x) = h(pi(x)) - V(x)/mu", "x", N, [("B", 1)], scalar=True), [B])
    return out
