"""Tracking-error coordinates and the exact split zdot = A z + E w (docs/method.md, sec. 3).

With the interface substituted, the error coordinates z = T(x, r) evolve as

    zdot = (dT/dx) F(x, k(x, r, r_ff)) + (dT/dr) rdot,

where r = kappa(pi(x)), r_ff = J_kappa(y)(f(y) + g(y) psi(x)) is the feed-forward the
interface may use, and rdot = r_ff + J_kappa(y) d(x) is the true derivative of r along
the FOM. The LMI route needs this to be *exactly* linear with constant coefficients:

    zdot = A z + E w,    psi(x) - r = C z,

with w collecting what the tracking loop cannot see:

- ``jkd``: w = rdot - r_ff = J_kappa d, when the interface feeds r_ff forward exactly
  (zero when d = 0 is proved);
- ``rdot``: w = rdot, when r_ff does not enter;
- ``rdot_and_rff``: w = (rdot, r_ff) otherwise.

Everything here is exact sympy linear algebra; a failure names the offending terms.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from romsynth.core import symbols
from romsynth.core.errors import RomsynthError
from romsynth.model.symbolic import SymbolicModel

__all__ = [
    "ErrorDynamics",
    "OpenLoopErrorDynamics",
    "RouteRefusal",
    "error_dynamics",
    "default_coordinates",
    "open_loop_error_dynamics",
]

Matrix = sp.ImmutableMatrix
_SIMPLIFY_LIMIT = 300


class RouteRefusal(RomsynthError):
    """The chosen certificate route does not apply to this problem (exit code 1)."""

    exit_code = 1


@dataclass(frozen=True)
class ErrorDynamics:
    """The exact linear error dynamics zdot = A z + E w and the output map psi - r = C z.

    Attributes
    ----------
    names
        Names of the error coordinates z.
    expressions
        T(x, r), one per coordinate.
    bounds
        Declared bounds |z_i| <= bound_i (None where the default coordinates have none).
    A, E, C
        Exact rational matrices.
    w_kind
        ``jkd``, ``rdot`` or ``rdot_and_rff`` (module docstring).
    w_names
        Names of the components of w.
    default
        True when the coordinates are the documented default.
    """

    names: tuple[str, ...]
    expressions: tuple[sp.Expr, ...]
    bounds: tuple[sp.Expr | None, ...]
    A: Matrix
    E: Matrix
    C: Matrix
    w_kind: str
    w_names: tuple[str, ...]
    default: bool

    @property
    def size(self) -> int:
        return len(self.names)


def default_coordinates(model: SymbolicModel) -> tuple[tuple[str, sp.Expr], ...]:
    """The documented default z: the FOM state without what pi reads, psi_i -> psi_i - r_i.

    Applies when pi and psi select FOM states; otherwise coordinates must be declared.
    """
    p = model.problem
    x = p.fom.states
    read = set().union(*(e.free_symbols for e in p.rom.state_projection))
    psi = list(p.rom.control_projection)
    if not all(e in x for e in psi):
        raise RouteRefusal(
            "psi(x) does not select FOM states, so there is no default error coordinate: "
            "declare certificate.error_coordinates"
        )
    replaced = {e: r for e, r in zip(psi, p.interface.reference, strict=True)}
    out = []
    for s in x:
        if s in read:
            continue
        expr = s - replaced[s] if s in replaced else s
        out.append((f"z_{s.name}", expr))
    return tuple(out)


def error_dynamics(model: SymbolicModel) -> ErrorDynamics:
    """Derive and check the exact split zdot = A z + E w (docs/method.md, section 3).

    Raises
    ------
    RouteRefusal
        When the interface is a black box, the coordinates depend on r_ff, or the
        error dynamics are not exactly linear in (z, w): the message names the terms.
    """
    p = model.problem
    if model.closed_loop is None:
        raise RouteRefusal("the LMI route needs the interface as expressions, not a black box")
    declared = p.certificate.error_coordinates
    if declared:
        coords = tuple((c.symbol.name, c.expr) for c in declared)
        bounds = tuple(c.bound for c in declared)
    else:
        coords = default_coordinates(model)
        bounds = (None,) * len(coords)
    x, r = p.fom.states, p.interface.reference
    r_ff = p.interface.feedforward or ()
    T = Matrix([e for _, e in coords])
    if any(T.free_symbols & set(r_ff)):
        raise RouteRefusal(
            "the error coordinates depend on the feed-forward r_ff, which would bring its "
            "derivative into w: not supported by this route yet"
        )
    rdot = symbols.rates(r)
    zdot = Matrix(T.jacobian(x) * model.closed_loop + T.jacobian(r) * Matrix(rdot))
    variables = tuple(x) + tuple(r) + tuple(r_ff) + rdot
    G, g0 = _affine(zdot, variables, "zdot", coords)
    Tm, t0 = _affine(T, variables, "T", coords)
    nx, nr, nff = len(x), len(r), len(r_ff)
    state_part = Matrix.hstack(G[:, : nx + nr], g0)
    coord_part = Matrix.hstack(Tm[:, : nx + nr], t0)
    A = _solve_left(state_part, coord_part, "the error dynamics zdot", coords)
    E_ff = G[:, nx + nr : nx + nr + nff]
    E_rdot = G[:, nx + nr + nff :]
    C = _output_map(model, variables, coord_part, coords, nx + nr)
    E, w_kind, w_names = _disturbance(E_rdot, E_ff, r, r_ff)
    return ErrorDynamics(
        names=tuple(n for n, _ in coords),
        expressions=tuple(T),
        bounds=bounds,
        A=A,
        E=E,
        C=C,
        w_kind=w_kind,
        w_names=w_names,
        default=not declared,
    )


def _affine(
    vector: Matrix, variables: tuple[sp.Symbol, ...], what: str, coords
) -> tuple[Matrix, Matrix]:
    """Write ``vector = G v + g0`` with constant G, g0, or refuse naming nonlinear terms."""
    G = vector.jacobian(variables)
    nonconstant = [(i, e) for i, e in enumerate(G) if not _is_constant(e)]
    if nonconstant:
        terms = _nonlinear_terms(vector, variables)
        raise RouteRefusal(
            f"{what} is not linear in (x, r, r_ff, rdot) with constant coefficients, so the "
            f"exact LMI route does not apply; nonlinear terms: {terms}. "
            "A local route with sector bounds (or the empirical route) is needed."
        )
    G = Matrix(G.applyfunc(sp.nsimplify))
    g0 = Matrix((vector - G * Matrix(variables)).applyfunc(sp.simplify))
    if g0.free_symbols:
        raise RouteRefusal(f"{what} has terms that are not affine: {list(g0)}")
    return G, g0


def _is_constant(expr: sp.Expr) -> bool:
    if not expr.free_symbols:
        return True
    if sp.count_ops(expr) > _SIMPLIFY_LIMIT:
        return False  # too large to simplify within reason: treated as non-constant
    return not sp.simplify(expr).free_symbols


def _nonlinear_terms(vector: Matrix, variables: tuple[sp.Symbol, ...], limit: int = 4) -> str:
    found: list[str] = []
    for entry in vector:
        small = sp.count_ops(entry) <= _SIMPLIFY_LIMIT
        for term in sp.Add.make_args(sp.expand(entry) if small else entry):
            poly_ok = term.is_polynomial(*variables)
            degree = sp.Poly(term, *variables).total_degree() if poly_ok else None
            if degree is None or degree > 1:
                text = sp.sstr(term)
                found.append(text if len(text) < 80 else text[:77] + "...")
            if len(found) >= limit:
                return "; ".join(found) + "; ..."
    return "; ".join(found) or "(none found after expansion)"


def _solve_left(rhs: Matrix, basis: Matrix, what: str, coords) -> Matrix:
    """Solve ``X basis = rhs`` exactly (X p x p), or refuse: rhs is not a function of z."""
    p = basis.shape[0]
    X = sp.Matrix(sp.symarray("a", (rhs.shape[0], p)))
    equations = list(X * basis - rhs)
    unknowns = list(X)
    solution = sp.solve(equations, unknowns, dict=True)
    if not solution:
        names = ", ".join(n for n, _ in coords)
        raise RouteRefusal(
            f"{what} is not a function of the error coordinates ({names}) alone: it depends on "
            "states they do not capture. Declare coordinates that include them."
        )
    X = X.subs(solution[0]).subs({u: 0 for u in unknowns})
    return Matrix(X)


def _output_map(model: SymbolicModel, variables, coord_part: Matrix, coords, width: int) -> Matrix:
    p = model.problem
    out = Matrix(p.rom.control_projection - Matrix(p.interface.reference))
    G, g0 = _affine(out, variables, "psi(x) - r", coords)
    return _solve_left(Matrix.hstack(G[:, :width], g0), coord_part, "psi(x) - r", coords)


def _disturbance(E_rdot: Matrix, E_ff: Matrix, r, r_ff) -> tuple[Matrix, str, tuple[str, ...]]:
    if E_ff.shape[1] and (E_rdot + E_ff).is_zero_matrix:
        names = tuple(f"{symbols.rate_name(s)} - {f.name}" for s, f in zip(r, r_ff, strict=True))
        return Matrix(E_rdot), "jkd", names
    if not E_ff.shape[1] or E_ff.is_zero_matrix:
        return Matrix(E_rdot), "rdot", tuple(symbols.rate_name(s) for s in r)
    names = tuple(symbols.rate_name(s) for s in r) + tuple(f.name for f in r_ff)
    return Matrix(Matrix.hstack(E_rdot, E_ff)), "rdot_and_rff", names


@dataclass(frozen=True)
class OpenLoopErrorDynamics:
    """zdot = A z + B u + E_rdot rdot before an interface is chosen (for synthesis)."""

    names: tuple[str, ...]
    expressions: tuple[sp.Expr, ...]
    bounds: tuple[sp.Expr | None, ...]
    A: Matrix
    B: Matrix
    E_rdot: Matrix
    C: Matrix


def open_loop_error_dynamics(model: SymbolicModel) -> OpenLoopErrorDynamics:
    """The error dynamics with the FOM input u free: exact, or refused naming the terms."""
    p = model.problem
    declared = p.certificate.error_coordinates
    if declared:
        coords = tuple((c.symbol.name, c.expr) for c in declared)
        bounds = tuple(c.bound for c in declared)
    else:
        coords = default_coordinates(model)
        bounds = (None,) * len(coords)
    x, r, u = p.fom.states, p.interface.reference, p.fom.inputs
    T = Matrix([e for _, e in coords])
    rdot = symbols.rates(r)
    zdot = Matrix(T.jacobian(x) * p.fom.dynamics + T.jacobian(r) * Matrix(rdot))
    variables = tuple(x) + tuple(r) + tuple(u) + rdot
    G, g0 = _affine(zdot, variables, "zdot (open loop)", coords)
    Tm, t0 = _affine(T, variables, "T", coords)
    nxr, nu = len(x) + len(r), len(u)
    coord_part = Matrix.hstack(Tm[:, :nxr], t0)
    A = _solve_left(Matrix.hstack(G[:, :nxr], g0), coord_part, "the error dynamics", coords)
    C = _output_map(model, variables, coord_part, coords, nxr)
    return OpenLoopErrorDynamics(
        names=tuple(n for n, _ in coords),
        expressions=tuple(T),
        bounds=bounds,
        A=A,
        B=Matrix(G[:, nxr : nxr + nu]),
        E_rdot=Matrix(G[:, nxr + nu :]),
        C=C,
    )
